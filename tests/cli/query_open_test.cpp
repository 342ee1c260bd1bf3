// `voxdag query` opens a file lazily (issue 16 §3, docs/format.md "Opening in place"): the DAG is
// checked at open, the color payload is not read; `--verify` (query, info) checks its checksum.
// Proven with a payload byte changed after writing, far from the DAG: a query of a voxel whose
// color lies elsewhere answers right, the changed voxel answers the changed bytes, and --verify
// refuses the file. Not a timing (bench/query_open.sh measures the open).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <tuple>
#include <vector>

#include <fmt/format.h>

#include <gtest/gtest.h>

#include "test_util.hpp"
#include "voxdag/format.hpp"
#include "voxdag/io.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {
namespace {

namespace fs = std::filesystem;

using test::CliRun;

// Runs the CLI with `args` in `dir`, capturing stdout and stderr.
CliRun cli(const fs::path& dir, const std::string& args) {
  return test::run_cli(VOXDAG_CLI, dir, args);
}

// The CLI's line for a color: "r g b  #rrggbb  (slot s)".
std::string color_line(Rgb8 c, std::uint64_t slot) {
  return fmt::format("{} {} {}  #{:02x}{:02x}{:02x}  (slot {})\n", c.r, c.g, c.b, c.r, c.g, c.b,
                     slot);
}

TEST(QueryOpen, PayloadIsReadOnlyWhereQueriedAndCheckedOnVerify) {
  test::TempDir dir;
  // Raw colors of 2^18 voxels at Morton codes 0..n-1 of a 256^3 grid: a DAG of a few nodes
  // before a 768 KiB payload.
  constexpr std::uint64_t n = std::uint64_t{1} << 18;
  VoxelSet v;
  v.levels = 8;
  for (std::uint64_t i = 0; i < n; ++i) {
    v.codes.push_back(i);
    v.colors.push_back({static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8),
                        static_cast<std::uint8_t>(i >> 16)});
  }
  auto contents = build_contents(v, BuildSettings{}, "query_open");
  ASSERT_TRUE(contents.has_value()) << contents.error().to_string();
  const fs::path path = dir / "c.vdag";
  ASSERT_TRUE(write_vdag(path, *contents).has_value());

  // Change the red byte of the last voxel's color: the last 3 bytes of COLR (raw: 3 per color).
  auto bytes = read_file_bytes(path);
  ASSERT_TRUE(bytes.has_value());
  auto layout = read_vdag_layout(*bytes, path.string());
  ASSERT_TRUE(layout.has_value()) << layout.error().to_string();
  std::uint64_t colr_end = 0, nodes_end = 0;
  for (const VdagSection& s : layout->sections) {
    if (s.tag_view() == "COLR") colr_end = s.offset + s.size;
    if (s.tag_view() == "NODE") nodes_end = s.offset + s.size;
  }
  ASSERT_GT(colr_end, nodes_end + 3 * n - 3);  // far from the DAG
  (*bytes)[colr_end - 3] ^= 0x80;
  ASSERT_TRUE(write_file_atomic(path, *bytes).has_value());

  const Coord3 first = morton_decode3(0), last = morton_decode3(n - 1);
  const std::string first_q = fmt::format("c.vdag {} {} {}", first.x, first.y, first.z);
  const std::string last_q = fmt::format("c.vdag {} {} {}", last.x, last.y, last.z);
  CliRun r = cli(dir.path, "query " + first_q);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, color_line(v.colors[0], 0));
  r = cli(dir.path, "query " + last_q);
  EXPECT_EQ(r.code, 0) << r.err;
  Rgb8 changed = v.colors[n - 1];
  changed.r ^= 0x80;
  EXPECT_EQ(r.out, color_line(changed, n - 1));  // the changed bytes: nothing checked them
  EXPECT_EQ(cli(dir.path, "info c.vdag").code, 0);

  for (const std::string& args :
       std::vector<std::string>{"query --verify " + first_q, "info --verify c.vdag"}) {
    SCOPED_TRACE(args);
    r = cli(dir.path, args);
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.out, "");
    EXPECT_NE(r.err.find("section 'COLR' checksum mismatch"), std::string::npos) << r.err;
  }
}

// `voxdag` holds the core codecs only: a file whose codec (image) lives in voxdag-full is handed
// over whole, and answers as the raw file does (image:png is lossless); commands other than info
// and query always run in voxdag-full.
TEST(QueryOpen, OtherCodecsAndCommandsRunInVoxdagFull) {
  test::TempDir dir;
  ASSERT_EQ(cli(dir.path, "demo -q --resolution 16 -o d.vdag").code, 0);
  ASSERT_EQ(cli(dir.path, "recode d.vdag -o p.vdag --codec image:png").code, 0);
  const CliRun raw = cli(dir.path, "query d.vdag 8 8 1");
  const CliRun png = cli(dir.path, "query p.vdag 8 8 1");
  EXPECT_EQ(raw.code, 0) << raw.err;
  EXPECT_EQ(png.code, 0) << png.err;
  EXPECT_EQ(png.out, raw.out);
  EXPECT_NE(png.out, "empty\n");
  const CliRun info = cli(dir.path, "info --verify p.vdag");
  EXPECT_EQ(info.code, 0) << info.err;
  EXPECT_NE(info.out.find("codec image"), std::string::npos) << info.out;
}

// A lone copy of `voxdag` (without voxdag-full beside it or in ../libexec/voxdag) still runs
// query and info on core files, and for other commands names what it is missing.
TEST(QueryOpen, LoneVoxdagNamesTheMissingVoxdagFull) {
  test::TempDir dir;
  ASSERT_EQ(cli(dir.path, "demo -q --resolution 16 -o d.vdag").code, 0);
  const auto lone = dir / "lone" / "bin" / "voxdag";
  std::filesystem::create_directories(lone.parent_path());
  std::filesystem::copy_file(VOXDAG_CLI, lone);
  const CliRun query = test::run_cli(lone.string(), dir.path, "query d.vdag 8 8 1");
  EXPECT_EQ(query.code, 0) << query.err;
  EXPECT_EQ(query.out, cli(dir.path, "query d.vdag 8 8 1").out);
  const CliRun merge = test::run_cli(lone.string(), dir.path, "recode d.vdag -o r.vdag");
  EXPECT_EQ(merge.code, 1);
  EXPECT_NE(merge.err.find("needs voxdag-full"), std::string::npos) << merge.err;
  EXPECT_NE(merge.err.find((dir / "lone" / "bin" / "voxdag-full").string()), std::string::npos)
      << merge.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "r.vdag"));
}

}  // namespace
}  // namespace voxdag
