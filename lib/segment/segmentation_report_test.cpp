#include "segment/segmentation_report.h"

#include <gtest/gtest.h>
#include <time.h>

#include <chrono>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

namespace ve {
namespace {

TEST(SegmentationReport, StatisticsPerLabel) {
  Grid g;
  g.size = {5, 4, 3};
  g.spacing = {2, 2, 2.5};
  std::vector<uint16_t> l(60, 0);
  l[g.linear_index(1, 2, 0)] = 4;
  l[g.linear_index(3, 1, 2)] = 4;
  l[g.linear_index(0, 0, 1)] = 1;
  const auto s = label_statistics(l, g);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].label, 1u);
  EXPECT_EQ(s[1].label, 4u);
  EXPECT_EQ(s[1].voxels, 2);
  EXPECT_DOUBLE_EQ(s[1].volume_ml, 2 * 10.0 / 1000.0);
  EXPECT_EQ(s[1].box_min, (std::array<int64_t, 3>{1, 1, 0}));
  EXPECT_EQ(s[1].box_max, (std::array<int64_t, 3>{3, 2, 2}));
  const auto j = label_json(s[1], g);
  EXPECT_EQ(j["voxels"], 2);
  EXPECT_EQ(j["bounding_box"]["index_max"][2], 2);
  EXPECT_DOUBLE_EQ(j["bounding_box"]["world_max"][2].get<double>(), 5.0);
  const Volume v = label_volume(l, g);
  EXPECT_EQ(v.type(), ScalarType::UInt8);
  EXPECT_EQ(label_statistics(v).size(), 2u);
  l[0] = 300;
  EXPECT_EQ(label_volume(l, g).type(), ScalarType::UInt16);
}

TEST(SegmentationReport, Dice) {
  std::vector<uint16_t> a{1, 1, 0, 2};
  std::vector<uint8_t> m{1, 0, 0, 1};
  EXPECT_DOUBLE_EQ(dice(a, 1, m), 0.5);
}

double process_cpu_seconds() {
  timespec ts{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// The kernel's own account of this process's peak resident memory, VmHWM in /proc/self/status, in MiB.
double vm_hwm_mib() {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;  // "VmHWM:   123456 kB"
  return -1;
}

// What a report's "resources" say, against clocks and counters read here independently around the work: 0.1 s of
// sleep, 0.1 s of CPU, 64 MiB touched.
TEST(SegmentationReport, ResourcesAreTheRunsOwnTimesAndPeakMemory) {
  using clock = std::chrono::steady_clock;
  const auto before = clock::now();
  const double cpu_before = process_cpu_seconds();
  RunClock run;
  const auto after_start = clock::now();
  const double cpu_after_start = process_cpu_seconds();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  volatile double sink = 0;
  while (process_cpu_seconds() - cpu_after_start < 0.1) sink = sink + 1;
  std::vector<char> block(64u << 20);
  volatile char* touch = block.data();  // volatile: the pages are really written, whatever the optimiser sees
  for (std::size_t i = 0; i < block.size(); i += 4096) touch[i] = 1;
  const double hwm_before = vm_hwm_mib();
  const auto before_json = clock::now();
  const double cpu_before_json = process_cpu_seconds();
  const auto j = run.json();
  const auto after = clock::now();
  const double cpu_after = process_cpu_seconds();
  const double hwm_after = vm_hwm_mib();
  const auto seconds = [](clock::duration d) { return std::chrono::duration<double>(d).count(); };
  // The run started between `before` and `after_start` and was read between `before_json` and `after`.
  const double wall = j["wall_seconds"].get<double>();
  EXPECT_GE(wall, seconds(before_json - after_start));
  EXPECT_LE(wall, seconds(after - before));
  EXPECT_GE(wall, 0.2);  // the sleep and the busy loop, one after the other
  // getrusage counts CPU in microseconds from the same per-thread run times as the CPU clock.
  const double cpu = j["cpu_seconds"].get<double>();
  EXPECT_GE(cpu, cpu_before_json - cpu_after_start - 1e-3);
  EXPECT_LE(cpu, cpu_after - cpu_before + 1e-3);
  EXPECT_GE(cpu, 0.1);
  EXPECT_LT(cpu, wall);  // the sleep costs no CPU
  // getrusage's ru_maxrss is the kernel's high-water mark, as VmHWM is: between the two reads around it, and above
  // the 64 MiB touched. The kernel folds each thread's page counts into the process's in batches, so the two may
  // differ by a few dozen pages (measured here: ru_maxrss up to 0.03 MiB below VmHWM read just before it).
  constexpr double kRssBatchMib = 0.5;
  const double peak = j["peak_memory_mib"].get<double>();
  ASSERT_GT(hwm_before, 0) << "no VmHWM in /proc/self/status";
  EXPECT_GE(peak, hwm_before - kRssBatchMib);
  EXPECT_LE(peak, hwm_after + kRssBatchMib);
  EXPECT_GE(peak, 64.0);
}

}  // namespace
}  // namespace ve
