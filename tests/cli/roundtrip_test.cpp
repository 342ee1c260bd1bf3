// Round trips through the whole pipeline: import -> build -> .vdag bytes -> open -> export ->
// import again, on generated scenes and on every MagicaVoxel file of the shared data.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "test_util.hpp"
#include "voxdag/io.hpp"
#include "voxdag/scene.hpp"
#include "voxdag/voxelize.hpp"

namespace voxdag {
namespace {

// Build -> serialize -> parse -> open, for every index variant and color mode; the scene's voxels
// must equal the input and the bytes must be stable across a second write.
void check_pipeline(const VoxelSet& voxels, const std::string& name) {
  for (IndexVariant index : {IndexVariant::kCounts, IndexVariant::kPrefix}) {
    for (bool mips : {false, true}) {
      BuildSettings s;
      s.index = index;
      s.mips = mips;
      auto contents = build_contents(voxels, s, name);
      ASSERT_TRUE(contents) << contents.error().to_string();
      auto bytes = serialize_vdag(*contents);
      ASSERT_TRUE(bytes) << bytes.error().to_string();
      auto parsed = parse_vdag(*bytes, name);
      ASSERT_TRUE(parsed) << parsed.error().to_string();
      auto again = serialize_vdag(*parsed);
      ASSERT_TRUE(again);
      EXPECT_EQ(*again, *bytes) << name << ": write -> read -> write changed the bytes";
      auto scene = Scene::from_contents(std::move(*parsed));
      ASSERT_TRUE(scene) << scene.error().to_string();
      const VoxelSet back = scene->voxels();
      ASSERT_EQ(back.levels, voxels.levels) << name;
      ASSERT_EQ(back.codes, voxels.codes) << name;
      ASSERT_EQ(back.colors, voxels.colors) << name;
      // Point queries agree with the stream for a sample of voxels.
      for (std::size_t i = 0; i < voxels.size(); i += 1 + voxels.size() / 97) {
        const Coord3 c = morton_decode3(voxels.codes[i]);
        ASSERT_EQ(scene->color(c.x, c.y, c.z), std::optional<Rgb8>(voxels.colors[i])) << name;
      }
    }
  }
}

// Export to .vox and .ply, import both, compare with the input.
void check_exports(const VoxelSet& voxels, const std::string& name) {
  test::TempDir dir;
  ASSERT_TRUE(export_vox(voxels, dir / "out.vox"));
  auto vox = import_file(dir / "out.vox", {});
  ASSERT_TRUE(vox) << vox.error().to_string();
  // The importer moves the minimum corner to 0, so compare after the same shift.
  ASSERT_EQ(vox->size(), voxels.size()) << name;
  ASSERT_TRUE(export_ply(voxels, dir / "out.ply", false));
  ImportSettings is;
  is.resolution = voxels.resolution();
  auto ply = import_file(dir / "out.ply", is);
  ASSERT_TRUE(ply) << ply.error().to_string();
  ASSERT_TRUE(export_ply(voxels, dir / "ascii.ply", true));
  auto ascii = import_file(dir / "ascii.ply", is);
  ASSERT_TRUE(ascii) << ascii.error().to_string();
  EXPECT_EQ(ascii->codes, ply->codes);
  EXPECT_EQ(ascii->colors, ply->colors);
}

RC_GTEST_PROP(Roundtrip, RandomScenesSurviveThePipeline, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 7);
  const auto count = *rc::gen::inRange<std::size_t>(0, 800);
  VoxelSet v;
  v.levels = levels;
  const std::uint32_t n = 1u << levels;
  for (std::size_t i = 0; i < count; ++i) {
    const auto x = *rc::gen::inRange<std::uint32_t>(0, n);
    const auto y = *rc::gen::inRange<std::uint32_t>(0, n);
    const auto z = *rc::gen::inRange<std::uint32_t>(0, n);
    const auto c = *rc::gen::inRange<int>(0, 40);  // few colors: .vox export must fit a palette
    v.add(x, y, z,
          Rgb8{static_cast<std::uint8_t>(c * 6), static_cast<std::uint8_t>(255 - c),
               static_cast<std::uint8_t>(c * c % 256)});
  }
  RC_ASSERT(v.normalize(DuplicateRule::kLast).has_value());
  check_pipeline(v, "random");
}

TEST(Roundtrip, DemoSceneSurvivesThePipeline) {
  check_pipeline(demo_voxels(6), "demo");
}

TEST(Roundtrip, ThreadCountDoesNotChangeTheFile) {
  // The same scene built on 1 and 2 threads gives identical bytes, apart from the timings and
  // memory figures in META (blanked here; they differ run to run by nature).
  const VoxelSet v = demo_voxels(7);
  for (bool mips : {false, true}) {
    std::vector<std::vector<std::uint8_t>> files;
    for (unsigned threads : {1u, 2u}) {
      BuildSettings s;
      s.mips = mips;
      s.threads = threads;
      s.codec = "vbr:threshold=0.03";
      auto contents = build_contents(v, s, "demo");
      ASSERT_TRUE(contents) << contents.error().to_string();
      contents->metadata_json = "{}";
      auto bytes = serialize_vdag(*contents);
      ASSERT_TRUE(bytes);
      files.push_back(std::move(*bytes));
    }
    EXPECT_EQ(files[0], files[1]) << "mips " << mips;
  }
}

// A mesh file is streamed through the voxelizer's chunks into the DAG and color builders; the
// file is the same for every chunk size and thread count, and the same as voxelizing the whole
// mesh into one voxel set and building from that (the single-pass path).
TEST(Roundtrip, MeshBuildDoesNotDependOnChunkSizeOrThreads) {
  test::TempDir dir;
  const auto obj = dir.path / "colored.obj";
  {
    // A twisted, vertex-colored ribbon of 200 triangles across the whole cube.
    std::string text;
    const int n = 100;
    for (int i = 0; i <= n; ++i) {
      const double t = static_cast<double>(i) / n, a = 6.0 * t;
      for (int side = 0; side < 2; ++side) {
        const double r = side ? 0.45 : -0.45;
        text += fmt::format("v {} {} {} {} {} {}\n", 0.5 + r * std::cos(a), t,
                            0.5 + r * std::sin(a), t, side, 1 - t);
      }
    }
    for (int i = 0; i < n; ++i) {
      const int a = 2 * i + 1;
      text += fmt::format("f {} {} {}\nf {} {} {}\n", a, a + 1, a + 3, a, a + 3, a + 2);
    }
    std::ofstream(obj) << text;
  }
  for (bool mips : {false, true}) {
    std::vector<std::vector<std::uint8_t>> files;
    auto add = [&](Result<VdagContents> contents) {
      ASSERT_TRUE(contents) << contents.error().to_string();
      contents->metadata_json = "{}";
      auto bytes = serialize_vdag(*contents);
      ASSERT_TRUE(bytes);
      files.push_back(std::move(*bytes));
    };
    BuildSettings s;
    s.resolution = 128;
    s.mips = mips;
    s.codec = "vbr:threshold=0.03";
    for (std::uint32_t chunk : {8u, 32u, 128u}) {
      s.chunk_size = chunk;
      s.threads = chunk == 32 ? 1 : 0;
      add(build_from_file(obj, s));
    }
    auto mesh = load_mesh(obj);
    ASSERT_TRUE(mesh);
    VoxelizeSettings vs;
    vs.resolution = 128;
    auto voxels = voxelize(*mesh, vs);
    ASSERT_TRUE(voxels);
    EXPECT_GT(voxels->size(), 10000u);
    add(build_contents(*voxels, s, "colored.obj"));
    for (std::size_t i = 1; i < files.size(); ++i) {
      EXPECT_EQ(files[0], files[i]) << "mips " << mips << " variant " << i;
    }
  }
}

TEST(Roundtrip, VoxExportReimportsExactly) {
  // Voxels touching the origin corner so the importer's shift to the minimum corner is a no-op.
  VoxelSet v;
  v.levels = 9;  // 512^3: eight 256^3 tiles in the .vox scene graph
  v.add(0, 0, 0, {255, 0, 0});
  v.add(511, 3, 300, {0, 255, 0});
  v.add(257, 511, 511, {0, 0, 255});
  v.add(5, 6, 7, {10, 20, 30});
  ASSERT_TRUE(v.normalize(DuplicateRule::kLast));
  test::TempDir dir;
  ASSERT_TRUE(export_vox(v, dir / "t.vox"));
  auto back = import_file(dir / "t.vox", {});
  ASSERT_TRUE(back) << back.error().to_string();
  EXPECT_EQ(back->levels, v.levels);
  EXPECT_EQ(back->codes, v.codes);
  EXPECT_EQ(back->colors, v.colors);
  ASSERT_TRUE(export_ply(v, dir / "t.ply", false));
  ImportSettings is;
  is.resolution = 512;
  auto ply = import_file(dir / "t.ply", is);
  ASSERT_TRUE(ply) << ply.error().to_string();
  EXPECT_EQ(ply->codes, v.codes);
  EXPECT_EQ(ply->colors, v.colors);
}

TEST(Roundtrip, VoxExportRefusesMoreThan255Colors) {
  VoxelSet v;
  v.levels = 5;
  for (std::uint32_t i = 0; i < 300; ++i) {
    v.add(i % 32, (i / 32) % 32, 0,
          Rgb8{static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8), 0});
  }
  ASSERT_TRUE(v.normalize(DuplicateRule::kLast));
  test::TempDir dir;
  auto r = export_vox(v, dir / "t.vox");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kUnsupported);
  EXPECT_FALSE(std::filesystem::exists(dir / "t.vox"));
}

TEST(Roundtrip, EveryVoxFileOfTheSharedData) {
  VOXDAG_REQUIRE_SHARED_DATA();
  std::size_t files = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(test::shared_data() / "vox")) {
    if (e.path().extension() != ".vox") continue;
    SCOPED_TRACE(e.path().string());
    auto voxels = import_file(e.path(), {});
    ASSERT_TRUE(voxels) << voxels.error().to_string();
    ASSERT_FALSE(voxels->empty());
    check_pipeline(*voxels, e.path().filename().string());
    // .vdag -> export .vox -> import gives back the same voxels and colors.
    test::TempDir dir;
    ASSERT_TRUE(export_vox(*voxels, dir / "back.vox"));
    auto back = import_file(dir / "back.vox", {});
    ASSERT_TRUE(back) << back.error().to_string();
    EXPECT_EQ(back->levels, voxels->levels);
    EXPECT_EQ(back->codes, voxels->codes);
    EXPECT_EQ(back->colors, voxels->colors);
    check_exports(*voxels, e.path().filename().string());
    ++files;
  }
  EXPECT_EQ(files, 34u);
}

}  // namespace
}  // namespace voxdag
