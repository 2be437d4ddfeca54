// Interrupting a long verender run: SIGINT or SIGTERM part way through a 100-frame sequence must end it with exit
// code 130, leaving only complete frames, each of them listed in the stats file (and nothing listed that is not on
// disk), and no temporary file behind, so that a user can resume with --frames from what is there.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "path/camera.h"
#include "io/image_io.h"
#include "core/phantom.h"
#include "io/volume_io.h"

extern char** environ;

namespace fs = std::filesystem;

namespace {

const std::string kTools = VE_TOOLS_DIR;
constexpr int kFrames = 100;
constexpr int kSize = 256;
// Frames that must exist before the signal goes out: enough to be "part way", few enough that the run is still
// going on a fast machine.
constexpr int kFramesBeforeSignal = 3;

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// Runs a tool to completion; returns its exit code (-1 when it did not exit normally).
int run(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// frame_NNNN.png, parsed by hand: std::regex trips GCC 12's -Wmaybe-uninitialized under the sanitizers.
std::set<int> frames_on_disk(const fs::path& dir) {
  std::set<int> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string f = e.path().filename().string();
    if (f.size() != 14 || f.compare(0, 6, "frame_") != 0 || f.compare(10, 4, ".png") != 0) continue;
    if (!std::all_of(f.begin() + 6, f.begin() + 10, [](unsigned char c) { return std::isdigit(c); })) continue;
    out.insert(std::stoi(f.substr(6, 4)));
  }
  return out;
}

std::vector<std::string> temporaries(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string f = e.path().filename().string();
    if (!f.empty() && f[0] == '.' && f.find(".tmp") != std::string::npos) out.push_back(f);
  }
  return out;
}

class Interrupt : public ::testing::TestWithParam<int> {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("ve-interrupt-" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    // A trachea splitting into two bronchi; the camera flies down the trachea looking ahead, so every frame shows
    // the lumen's wall and takes a realistic share of local rays.
    ve::Grid g;
    g.size = {48, 48, 64};
    g.spacing = {1.0, 1.0, 1.0};
    const auto line = ve::bifurcation_centre_line({0, 0, 0}, {47, 47, 63});
    const ve::Volume ct = ve::sample_phantom(ve::airway_phantom(line, 6.0, 2.5), g, ve::ScalarType::Int16);
    ve::write_volume(ct, (*dir_ / "ct.nrrd").string());
    ASSERT_EQ(run("cd '" + dir_->string() + "' && " + kTools +
                  "/vebuild-octree --volume ct.nrrd --macro-cell 4 --output ct.veoct >/dev/null 2>&1"),
              0);
    std::ofstream(*dir_ / "scene.json")
        << R"({"surfaces": [{"name": "wall", "object": 0, "threshold": -500, "color": [1, 0.8, 0.7]}]})";
    // Down the trachea (the first segment of the centre line), from near its top to near the carina.
    const ve::Vec3 a = line.front().from, b = line.front().to;
    std::vector<ve::CameraFrame> path(kFrames);
    for (int i = 0; i < kFrames; ++i) {
      const double t = 0.05 + 0.8 * i / (kFrames - 1.0);
      for (int k = 0; k < 3; ++k) {
        path[i].eye[k] = a[k] + t * (b[k] - a[k]);
        path[i].look_at[k] = a[k] + (t + 0.1) * (b[k] - a[k]);
      }
      path[i].up = {0, 1, 0};
      path[i].fov_deg = 80;
    }
    ve::write_camera_path((*dir_ / "camera.json").string(), path);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    if (!::testing::Test::HasFailure()) fs::remove_all(*dir_, ec);
    delete dir_;
    dir_ = nullptr;
  }

  static fs::path* dir_;
};

fs::path* Interrupt::dir_ = nullptr;

TEST_P(Interrupt, LeavesCompleteListedFramesAndNoTemporaries) {
  const int sig = GetParam();
  const fs::path run_dir = *dir_ / ("run-" + std::to_string(sig));
  const fs::path frames = run_dir / "frames";
  fs::remove_all(run_dir);
  fs::create_directories(frames);
  const fs::path stats = run_dir / "stats.json", err = run_dir / "stderr.txt";

  const std::string tool = kTools + "/verender";
  const std::string size = std::to_string(kSize) + "x" + std::to_string(kSize);
  const std::string output = (frames / "frame_%04d.png").string();
  const std::string volume = (*dir_ / "ct.nrrd").string(), octree = (*dir_ / "ct.veoct").string();
  const std::string scene = (*dir_ / "scene.json").string(), camera = (*dir_ / "camera.json").string();
  const std::string stats_s = stats.string();
  std::vector<const char*> argv{tool.c_str(), "--volume", volume.c_str(), "--octree", octree.c_str(),
                                "--scene",    scene.c_str(), "--camera", camera.c_str(), "--size", size.c_str(),
                                "--output",   output.c_str(), "--stats", stats_s.c_str(), nullptr};
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, tool.c_str(), &actions, nullptr, const_cast<char* const*>(argv.data()), environ), 0);
  posix_spawn_file_actions_destroy(&actions);

  // Wait for the first few frames, then interrupt; the frame being rendered at that moment is the interesting one.
  int status = 0;
  bool exited_early = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  while (true) {
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      exited_early = true;
      break;
    }
    if (frames_on_disk(frames).size() >= static_cast<std::size_t>(kFramesBeforeSignal)) break;
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "no frames after 5 minutes";
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_FALSE(exited_early) << "verender ended before it could be interrupted:\n" << slurp(err);
  ASSERT_EQ(::kill(pid, sig), 0);
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);

  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  EXPECT_EQ(WEXITSTATUS(status), 130) << slurp(err);
  EXPECT_NE(slurp(err).find("interrupted"), std::string::npos) << slurp(err);

  const std::set<int> on_disk = frames_on_disk(frames);
  std::printf("%s after %zu of %d frames\n", sig == SIGINT ? "SIGINT" : "SIGTERM", on_disk.size(), kFrames);
  EXPECT_GE(on_disk.size(), static_cast<std::size_t>(kFramesBeforeSignal));
  EXPECT_LT(on_disk.size(), static_cast<std::size_t>(kFrames)) << "the signal came after the last frame";
  for (int f : on_disk) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.png", f);
    SCOPED_TRACE(name);
    const ve::Image img = ve::read_image((frames / name).string());
    EXPECT_EQ(img.width, kSize);
    EXPECT_EQ(img.height, kSize);
    EXPECT_EQ(img.channels, 3);
  }
  // Frames are rendered in order, so what exists is a prefix of the sequence.
  if (!on_disk.empty()) {
    EXPECT_EQ(*on_disk.begin(), 0);
    EXPECT_EQ(*on_disk.rbegin(), static_cast<int>(on_disk.size()) - 1);
  }

  ASSERT_TRUE(fs::exists(stats)) << "no stats file";
  const nlohmann::json doc = nlohmann::json::parse(slurp(stats));
  EXPECT_EQ(doc.at("interrupted"), true);
  std::set<int> listed;
  for (const auto& f : doc.at("frames")) listed.insert(f.at("index").get<int>());
  EXPECT_EQ(listed, on_disk) << "the stats file and the folder disagree";
  EXPECT_EQ(doc.at("summary").at("frames").get<std::size_t>(), on_disk.size());

  EXPECT_TRUE(temporaries(frames).empty()) << "left behind: " << temporaries(frames).front();
  EXPECT_TRUE(temporaries(run_dir).empty()) << "left behind: " << temporaries(run_dir).front();
}

INSTANTIATE_TEST_SUITE_P(Signals, Interrupt, ::testing::Values(SIGINT, SIGTERM),
                         [](const ::testing::TestParamInfo<int>& info) {
                           return info.param == SIGINT ? std::string("SIGINT") : std::string("SIGTERM");
                         });

}  // namespace
