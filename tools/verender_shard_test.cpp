// Sharded rendering end to end: a path of the chest CT rendered once, and as 4 shards through GNU parallel (locally
// and through --sshlogin ':', parallel's name for this machine) and through scripts/flythrough.sbatch's array tasks
// run by hand. Frames, depth EXRs and id images must be byte-identical to the single run, and the shards' --stats
// files merged by `verender merge-stats` equal to its stats except for the time keys. Also the merge's refusals.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "render/render_stats.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kBin = std::string(VE_TOOLS_DIR);
const std::string kScripts = std::string(VE_SOURCE_DIR) + "/scripts";
const std::string kChest = std::string(VE_TESTDATA_DIR) + "/chest-cta";
constexpr int kShards = 4;
// 12 frames where the trachea path looks down the airway at 48 x 48: the whole test takes a few seconds.
const std::string kFrames = "40-51";
const std::string kSize = "48x48";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

struct Outcome {
  int code = -1;
  std::string err;
};

Outcome shell(const std::string& command, const fs::path& err_file) {
  const int status = std::system((command + " 2> " + err_file.string()).c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(err_file)};
}

// The files of one kind, by name, in a folder.
std::vector<std::string> names_in(const fs::path& dir) {
  std::vector<std::string> names;
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

class ShardedRender : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("verender_shard_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "scene");
    // The layout scripts/prepare-scene.sh leaves, which flythrough.sbatch renders from: an airway wall clear where it
    // faces the eye over the opaque vessels and bone behind it, so that the stats' behind-the-wall entries and
    // per-surface totals are exercised too.
    fs::create_symlink(kChest + "/ct.nii.gz", scene() / "ct.nii.gz");
    fs::copy_file(kChest + "/trachea-lumen-path.json", scene() / "path.json");
    std::ofstream(scene() / "both.json")
        << R"({"surfaces": [{"name": "airway wall", "object": 0, "threshold": -500, "color": [1, 0.85, 0.75],
                             "opacity": {"facing": 0.2, "edge": 0.9, "exponent": 1.5}},
                            {"name": "vessels and bone", "object": 0, "threshold": 200, "color": [0.85, 0.12, 0.1]}],
              "background": [0, 0, 0], "behind_wall_tint": {"color": [1, 0.9, 0.2], "near_mm": 3, "far_mm": 8}})";
    const Outcome octree = shell(kBin + "/vebuild-octree --volume " + (scene() / "ct.nii.gz").string() +
                                     " --macro-cell 4 --output " + (scene() / "scene.veoct").string(),
                                 dir_ / "octree.err");
    ASSERT_EQ(octree.code, 0) << octree.err;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static fs::path scene() { return dir_ / "scene"; }

  // ctest runs each test in its own process, so the single run is made only by the tests that compare with it.
  static void render_single() {
    const Outcome single = shell(render_command(dir_ / "single", ""), dir_ / "single.err");
    ASSERT_EQ(single.code, 0) << single.err;
  }

  // verender over kFrames into `out`, with `shard` ("" or e.g. "{}/4", parallel's argument) and its stats beside.
  static std::string render_command(const fs::path& out, const std::string& shard) {
    const fs::path s = scene();
    std::string c = kBin + "/verender --volume " + (s / "ct.nii.gz").string() + " --octree " +
                    (s / "scene.veoct").string() + " --scene " + (s / "both.json").string() + " --camera " +
                    (s / "path.json").string() + " --size " + kSize + " --threads 1 --frames " + kFrames +
                    " --output " + (out / "frames/frame_%04d.png").string() + " --depth " +
                    (out / "depth/depth_%04d.exr").string() + " --ids " + (out / "ids/ids_%04d.png").string();
    if (shard.empty()) return c + " --stats " + (out / "stats.json").string();
    return c + " --shard " + shard + " --stats " + (out / "shards/stats_{}.json").string();
  }

  // Every frame, depth and id image of `out` byte-identical to the single run's, and the same set of them.
  static void expect_same_images(const fs::path& out) {
    ASSERT_TRUE(fs::exists(dir_ / "single/stats.json"));
    for (const char* kind : {"frames", "depth", "ids"}) {
      const auto single = names_in(dir_ / "single" / kind), sharded = names_in(out / kind);
      EXPECT_EQ(single.size(), 12u) << kind;
      EXPECT_EQ(sharded, single) << out / kind;
      for (const std::string& name : single)
        EXPECT_TRUE(slurp(dir_ / "single" / kind / name) == slurp(out / kind / name))
            << (out / kind / name) << " differs from the single run's";
    }
  }

  static json read(const fs::path& p) { return json::parse(slurp(p)); }

  static Outcome merge(const fs::path& output, const std::vector<fs::path>& inputs, const std::string& tag) {
    std::string c = kBin + "/verender merge-stats --output " + output.string();
    for (const auto& p : inputs) c += " " + p.string();
    return shell(c, dir_ / (tag + ".err"));
  }

  static std::vector<fs::path> shard_stats(const fs::path& out) {
    std::vector<fs::path> v;
    for (int i = 0; i < kShards; ++i) v.push_back(out / "shards" / ("stats_" + std::to_string(i) + ".json"));
    return v;
  }

  static void expect_stats_merge_to_single(const fs::path& out) {
    const Outcome m = merge(out / "stats.json", shard_stats(out), "merge");
    ASSERT_EQ(m.code, 0) << m.err;
    const json single = read(dir_ / "single/stats.json"), merged = read(out / "stats.json");
    ASSERT_EQ(merged["frames"].size(), 12u);
    for (std::size_t i = 0; i < 12; ++i) EXPECT_EQ(merged["frames"][i]["index"], 40 + static_cast<int>(i));
    EXPECT_EQ(ve::without_time_keys(merged), ve::without_time_keys(single));
    // The time keys are there, only not compared.
    EXPECT_TRUE(merged["summary"].contains("time_ms"));
    EXPECT_TRUE(merged["frames"][0].contains("cpu_ms"));
  }

  static fs::path dir_;
};

fs::path ShardedRender::dir_;

TEST_F(ShardedRender, SingleRunSeesTheWallAndWhatLiesBehindIt) {
  ASSERT_NO_FATAL_FAILURE(render_single());
  const json single = read(dir_ / "single/stats.json");
  EXPECT_EQ(single["summary"]["frames"], 12);
  EXPECT_GT(single["summary"]["surfaces"][0]["pixels"].get<int64_t>(), 0);
  EXPECT_GT(single["summary"]["surfaces"][1]["pixels"].get<int64_t>(), 0);
  EXPECT_FALSE(single["summary"]["nearest_behind_wall"].is_null());
}

TEST_F(ShardedRender, FourShardsThroughGnuParallelEqualOneRun) {
  ASSERT_NO_FATAL_FAILURE(render_single());
  const fs::path out = dir_ / "parallel";
  const Outcome r = shell("parallel --will-cite --halt now,fail=1 -j " + std::to_string(kShards) + " " +
                              render_command(out, "{}/" + std::to_string(kShards)) + " ::: 0 1 2 3",
                          dir_ / "parallel.err");
  ASSERT_EQ(r.code, 0) << r.err;
  expect_same_images(out);
  expect_stats_merge_to_single(out);
}

// ':' is GNU parallel's name for the local machine in --sshlogin lists: the same command line as for remote hosts
// (parallel --sshlogin host1,host2,: --workdir . ...), without needing an ssh server in the test.
TEST_F(ShardedRender, FourShardsThroughParallelSshloginEqualOneRun) {
  ASSERT_NO_FATAL_FAILURE(render_single());
  const fs::path out = dir_ / "sshlogin";
  const Outcome r = shell("parallel --will-cite --halt now,fail=1 --sshlogin 2/: " +
                              render_command(out, "{}/" + std::to_string(kShards)) + " ::: 0 1 2 3",
                          dir_ / "sshlogin.err");
  ASSERT_EQ(r.code, 0) << r.err;
  expect_same_images(out);
  expect_stats_merge_to_single(out);
}

// Slurm is not needed to check the job array script: its body runs once per task with the variables sbatch sets.
TEST_F(ShardedRender, SlurmArrayTasksAndMergeStepEqualOneRun) {
  ASSERT_NO_FATAL_FAILURE(render_single());
  const fs::path out = dir_ / "slurm";
  fs::create_directories(out);
  for (const auto& name : {"ct.nii.gz", "scene.veoct", "both.json", "path.json"})
    fs::create_symlink(scene() / name, out / name);
  const std::string syntax = shell("bash -n " + kScripts + "/flythrough.sbatch", dir_ / "bash-n.err").err;
  EXPECT_EQ(syntax, "");
  const std::string options = " --build " + fs::path(kBin).parent_path().string() + " --size " + kSize +
                              " --samples 1 --threads 1 --frames " + kFrames + " " + out.string() + " -- --depth " +
                              (out / "depth/depth_%04d.exr").string() + " --ids " +
                              (out / "ids/ids_%04d.png").string();
  for (int i = 0; i < kShards; ++i) {
    // As `sbatch --array=1-4` numbers them: task ids need not start at 0.
    const std::string env = "SLURM_ARRAY_TASK_ID=" + std::to_string(i + 1) + " SLURM_ARRAY_TASK_MIN=1 " +
                            "SLURM_ARRAY_TASK_COUNT=" + std::to_string(kShards) + " ";
    const Outcome r = shell(env + "bash " + kScripts + "/flythrough.sbatch" + options, dir_ / "task.err");
    ASSERT_EQ(r.code, 0) << "task " << i << ": " << r.err;
  }
  const Outcome m = shell("bash " + kScripts + "/flythrough.sbatch --merge" + options, dir_ / "merge-step.err");
  ASSERT_EQ(m.code, 0) << m.err;
  expect_same_images(out);
  const json single = read(dir_ / "single/stats.json"), merged = read(out / "stats.json");
  EXPECT_EQ(ve::without_time_keys(merged), ve::without_time_keys(single));
  EXPECT_TRUE(fs::exists(out / "contact-sheet.png"));
}

class MergeRefusal : public ShardedRender {
 protected:
  void SetUp() override {
    out_ = dir_ / ("refusal_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    const Outcome r = shell("parallel --will-cite --halt now,fail=1 -j 2 " +
                                render_command(out_, "{}/" + std::to_string(kShards)) + " ::: 0 1 2 3",
                            out_.string() + ".err");
    ASSERT_EQ(r.code, 0) << r.err;
  }
  // A copy of shard `i`'s stats, changed by `edit`.
  fs::path edited(int i, const std::function<void(json&)>& edit) const {
    json j = read(shard_stats(out_)[static_cast<std::size_t>(i)]);
    edit(j);
    const fs::path p = out_ / ("edited_" + std::to_string(i) + ".json");
    std::ofstream(p) << j.dump();
    return p;
  }
  // Exit 1 and one line naming `file` and containing `problem`; no output left behind.
  void expect_refused(const std::vector<fs::path>& inputs, const fs::path& file, const std::string& problem) const {
    const Outcome m = merge(out_ / "merged.json", inputs, "refusal");
    EXPECT_EQ(m.code, 1) << m.err;
    EXPECT_EQ(std::count(m.err.begin(), m.err.end(), '\n'), 1) << m.err;
    EXPECT_NE(m.err.find(file.string() + ": "), std::string::npos) << m.err;
    EXPECT_NE(m.err.find(problem), std::string::npos) << m.err;
    EXPECT_FALSE(fs::exists(out_ / "merged.json"));
  }
  fs::path out_;
};

TEST_F(MergeRefusal, OverlappingShards) {
  auto inputs = shard_stats(out_);
  inputs.push_back(inputs[2]);
  expect_refused(inputs, inputs[2], "overlapping shards");
}

TEST_F(MergeRefusal, ShardsOfAnotherRun) {
  auto inputs = shard_stats(out_);
  inputs[3] = edited(3, [](json& j) { j["size"] = {64, 64}; });
  expect_refused(inputs, inputs[3], "\"size\" [64,64] differs from");
  inputs[3] = edited(3, [](json& j) { j["summary"]["surfaces"][1]["name"] = "bone"; });
  expect_refused(inputs, inputs[3], "surfaces differ");
}

TEST_F(MergeRefusal, SummaryKeysItCannotRecompute) {
  auto inputs = shard_stats(out_);
  inputs[1] = edited(1, [](json& j) { j["summary"]["coverage"] = 0.5; });
  expect_refused(inputs, inputs[1], "summary key \"coverage\" is unknown to this merge");
}

TEST_F(MergeRefusal, NotAStatsFile) {
  auto inputs = shard_stats(out_);
  inputs[0] = edited(0, [](json& j) { j["frames"][0]["surfaces"] = "none"; });
  expect_refused(inputs, inputs[0], "is not a well-formed verender --stats file");
  inputs[0] = dir_ / "scene/both.json";
  expect_refused(inputs, inputs[0], "no \"frames\" list");
}

// The extension point: a per-frame key the merge does not know (a coverage figure, say) is carried through with its
// frame, in index order; a shard whose frames lack it does not belong to the same run.
TEST_F(MergeRefusal, UnknownPerFrameKeysTravelWithTheirFrames) {
  std::vector<fs::path> inputs;
  for (int i = 0; i < kShards; ++i)
    inputs.push_back(edited(i, [](json& j) {
      for (json& f : j["frames"]) f["coverage"] = {{"seen", f["index"].get<int>() * 10}};
    }));
  const Outcome m = merge(out_ / "merged.json", inputs, "extension");
  ASSERT_EQ(m.code, 0) << m.err;
  const json merged = read(out_ / "merged.json");
  ASSERT_EQ(merged["frames"].size(), 12u);
  for (std::size_t i = 0; i < 12; ++i) EXPECT_EQ(merged["frames"][i]["coverage"]["seen"], (40 + static_cast<int>(i)) * 10);
  fs::remove(out_ / "merged.json");
  inputs[2] = shard_stats(out_)[2];
  expect_refused(inputs, inputs[2], "other keys than frame");
}

}  // namespace
