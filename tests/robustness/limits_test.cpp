// Resource limits: declared sizes are checked before allocating, ImportSettings::max_memory (the
// CLI's --max-memory) fails fast with kTooLarge naming the estimate, and deep or huge inputs are
// rejected quickly.
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "import/vox_writer.hpp"
#include "robustness/cli_child.hpp"
#include "test_util.hpp"
#include "voxdag/format.hpp"
#include "voxdag/import.hpp"

namespace voxdag {
namespace {

using Bytes = std::vector<std::uint8_t>;
using Clock = std::chrono::steady_clock;

Bytes as_bytes(const std::string& s) {
  return {s.begin(), s.end()};
}

// An ascii PLY point cloud of n points on a line.
std::string ply_points(int n) {
  std::string s = fmt::format(
      "ply\nformat ascii 1.0\nelement vertex {}\nproperty int x\nproperty int y\nproperty int z\n"
      "end_header\n",
      n);
  for (int i = 0; i < n; ++i) s += fmt::format("{} 0 0\n", i);
  return s;
}

// A binvox file of dim^3 cells, all filled.
Bytes binvox_full(int dim) {
  std::string head =
      fmt::format("#binvox 1\ndim {} {} {}\ntranslate 0 0 0\nscale 1\ndata\n", dim, dim, dim);
  Bytes b = as_bytes(head);
  for (std::uint64_t left = std::uint64_t(dim) * dim * dim; left > 0;) {
    const auto run = static_cast<std::uint8_t>(std::min<std::uint64_t>(left, 255));
    b.push_back(1);
    b.push_back(run);
    left -= run;
  }
  return b;
}

// A .vox scene: one 16^3 model of 4096 voxels placed `instances` times by the scene graph.
Bytes vox_instanced(int instances) {
  test::VoxModel m;
  m.size[0] = m.size[1] = m.size[2] = 16;
  for (int i = 0; i < 4096; ++i) {
    m.voxels.push_back({static_cast<std::uint8_t>(i % 16), static_cast<std::uint8_t>(i / 16 % 16),
                        static_cast<std::uint8_t>(i / 256), 1});
  }
  test::Bytes children = test::model_chunks(m);
  std::vector<std::int32_t> group;
  for (int k = 0; k < instances; ++k) group.push_back(2 + 2 * k);
  test::append(children, test::ntrn(0, 1, -1, {}));
  test::append(children, test::ngrp(1, group));
  for (int k = 0; k < instances; ++k) {
    test::append(children, test::ntrn(2 + 2 * k, 3 + 2 * k, -1, {}));
    test::append(children, test::nshp(3 + 2 * k, 0));
  }
  return test::vox_file(children, 200);
}

void expect_memory_error(const Result<VoxelSet>& r) {
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge) << r.error().to_string();
  EXPECT_NE(r.error().message.find("max memory"), std::string::npos) << r.error().to_string();
}

TEST(MaxMemory, EachReaderChecksTheEstimateBeforeAllocating) {
  ImportSettings s;
  const Bytes ply = as_bytes(ply_points(1000));
  s.max_memory = 1000 * kImportBytesPerVoxel;
  EXPECT_TRUE(parse_ply(ply, "p.ply", s)) << "the estimate fits exactly";
  s.max_memory -= 1;
  expect_memory_error(parse_ply(ply, "p.ply", s));

  const Bytes binvox = binvox_full(32);  // 32768 voxels, 1.25 MiB estimated
  s.max_memory = 1 << 20;
  expect_memory_error(parse_binvox(binvox, "b.binvox", s));
  s.max_memory = 2 << 20;
  EXPECT_TRUE(parse_binvox(binvox, "b.binvox", s));

  const Bytes vox = vox_instanced(8);  // 8 x 4096 voxels placed, all at the same cells
  s.max_memory = 8 * 4096 * kImportBytesPerVoxel - 1;
  expect_memory_error(parse_vox(vox, "v.vox", s));
  s.max_memory = 0;  // no limit
  auto ok = parse_vox(vox, "v.vox", s);
  ASSERT_TRUE(ok) << ok.error().to_string();
  EXPECT_EQ(ok->size(), 4096u);
}

// Small files declaring huge contents are rejected before allocating, in time proportional to
// the file (not to what it declares).
TEST(HugeInputs, FailFast) {
  // A .vox of 4 MiB placing 4096 x 70000 = 2.9e8 voxels (> max_voxels), the same idea under a
  // memory limit, a PLY declaring 10^12 vertices in 120 bytes, a binvox of 1024^3 filled cells
  // (2^30 voxels from 8 MiB).
  const Bytes vox = vox_instanced(70000), vox_small = vox_instanced(500);
  const Bytes ply = as_bytes(
      "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n");
  const Bytes binvox = binvox_full(1024);
  const auto t0 = Clock::now();
  auto r = parse_vox(vox, "v.vox", {});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge) << r.error().to_string();
  ImportSettings limited;
  limited.max_memory = 64 << 20;
  expect_memory_error(parse_vox(vox_small, "v.vox", limited));
  auto p = parse_ply(ply, "p.ply", {});
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, ErrorCode::kTooLarge) << p.error().to_string();
  auto b = parse_binvox(binvox, "b.binvox", {});
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().code, ErrorCode::kTooLarge) << b.error().to_string();
  // 1.7 s measured under ASan on a loaded 2-core machine; the bound leaves room for that.
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_LT(seconds, 10.0);
  RecordProperty("parse_seconds", std::to_string(seconds));
}

TEST(MaxMemory, CliFailsFastOnBuildAndOpen) {
  test::TempDir dir;
  const auto ply = dir / "points.ply";
  test::write_all(ply, ply_points(2000));
  const auto out = dir / "points.vdag";
  std::string err;
  EXPECT_EQ(test::run_cli_child({"build", "-q", "--codec", "raw", ply.string(), "-o", out.string(),
                                 "--max-memory", "64K"},
                                dir.path, &err),
            1);
  EXPECT_NE(err.find("max memory"), std::string::npos) << err;
  EXPECT_NE(err.find("[too-large]"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(out));
  ASSERT_EQ(test::run_cli_child({"build", "-q", "--codec", "raw", ply.string(), "-o", out.string(),
                                 "--max-memory", "1G"},
                                dir.path, &err),
            0)
      << err;
  EXPECT_EQ(test::run_cli_child({"info", out.string(), "--max-memory", "16"}, dir.path, &err), 1);
  EXPECT_NE(err.find("--max-memory"), std::string::npos) << err;
  EXPECT_EQ(test::run_cli_child({"info", out.string(), "--max-memory", "1G"}, dir.path, &err), 0)
      << err;
  EXPECT_EQ(test::run_cli_child({"info", out.string(), "--max-memory", "lots"}, dir.path, &err), 2);
}

// --max-memory on a .vdag checks what opening it holds (vdag_open_memory): the DAG and the
// checks' scratch, not the payload, which stays in the mapping. The estimate covers the DAG's
// arrays and is far below the file when the payload dominates; the CLI refuses one byte below
// it and opens at it.
TEST(MaxMemory, OpenEstimateIsTheDagNotThePayload) {
  test::TempDir dir;
  const auto file = dir / "demo.vdag";
  std::string err;
  const auto demo = dir / "demo-vbr.vdag";
  ASSERT_EQ(
      test::run_cli_child({"demo", "-q", "--resolution", "128", "--mips", "-o", demo.string()},
                          dir.path, &err),
      0)
      << err;
  ASSERT_EQ(
      test::run_cli_child({"recode", "-q", demo.string(), "-o", file.string(), "--codec", "raw"},
                          dir.path, &err),
      0)
      << err;
  const auto need = vdag_open_memory(file);
  ASSERT_TRUE(need) << need.error().to_string();
  auto opened = open_vdag(file);
  ASSERT_TRUE(opened) << opened.error().to_string();
  const std::uint64_t dag = opened->dag.byte_size();
  EXPECT_GE(*need, dag);  // raw needs no tables
  // The scratch is a fraction of the DAG here (every array under 256 KiB: no rounding).
  EXPECT_LE(*need, 4 * dag);
  EXPECT_LT(*need, std::filesystem::file_size(file));
  EXPECT_EQ(test::run_cli_child({"info", file.string(), "--max-memory", std::to_string(*need - 1)},
                                dir.path, &err),
            1);
  EXPECT_NE(err.find("--max-memory"), std::string::npos) << err;
  EXPECT_EQ(test::run_cli_child(
                {"query", file.string(), "1", "2", "3", "--max-memory", std::to_string(*need)},
                dir.path, &err),
            0)
      << err;
  EXPECT_FALSE(vdag_open_memory(dir / "missing.vdag"));
}

}  // namespace
}  // namespace voxdag
