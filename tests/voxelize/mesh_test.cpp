// load_mesh / voxelize_file on the hand-made files of tests/data/voxelize and, when present, the
// real models of ../shared/data/mesh.
#include <chrono>
#include <fstream>
#include <set>

#include <gtest/gtest.h>

#include "test_util.hpp"
#include "voxdag/voxelize.hpp"

namespace {

using voxdag::ErrorCode;
using voxdag::Rgb8;
namespace fs = std::filesystem;

fs::path data(const std::string& name) {
  return voxdag::test::test_data() / "voxelize" / name;
}
fs::path shared_mesh(const std::string& name) {
  return voxdag::test::shared_data() / "mesh" / name;
}

voxdag::VoxelizeSettings res(std::uint32_t n) {
  voxdag::VoxelizeSettings s;
  s.resolution = n;
  return s;
}

std::size_t distinct_colors(const voxdag::VoxelSet& v) {
  std::set<std::uint32_t> s;
  for (Rgb8 c : v.colors) s.insert(c.r | c.g << 8 | c.b << 16);
  return s.size();
}

}  // namespace

TEST(MeshLoad, CheckerQuadGivesTheCheckerColors) {
  auto mesh = voxdag::load_mesh(data("checker_quad.gltf"));
  ASSERT_TRUE(mesh) << mesh.error().to_string();
  ASSERT_EQ(mesh->triangles.size(), 2u);
  ASSERT_EQ(mesh->images.size(), 1u);
  EXPECT_EQ(mesh->images[0].width, 64u);
  EXPECT_EQ(mesh->materials[mesh->triangles[0].material].texture, 0);
  EXPECT_EQ(mesh->materials[mesh->triangles[0].material].wrap_u, voxdag::WrapMode::kClamp);
  auto r = voxdag::voxelize(*mesh, res(4));
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_EQ(r->size(), 16u);
  for (std::size_t i = 0; i < r->size(); ++i) {
    const auto c = voxdag::morton_decode3(r->codes[i]);
    EXPECT_EQ(c.z, 0u);
    // Voxel (x, y) shows texture block (x, 3 - y): the image's top row is at y = 1.
    const bool red = (c.x + 3 - c.y) % 2 == 0;
    const Rgb8 col = r->colors[i];
    EXPECT_EQ(col.g, 0);
    if (red) {
      EXPECT_GE(col.r, 200) << c.x << " " << c.y;
      EXPECT_LE(col.b, 150) << c.x << " " << c.y;
    } else {
      EXPECT_GE(col.b, 200) << c.x << " " << c.y;
      EXPECT_LE(col.r, 150) << c.x << " " << c.y;
    }
  }
  // At 64³ each texture block covers 16² voxels; away from the block edges colors are pure.
  r = voxdag::voxelize(*mesh, res(64));
  ASSERT_TRUE(r);
  for (std::size_t i = 0; i < r->size(); ++i) {
    const auto c = voxdag::morton_decode3(r->codes[i]);
    if (c.x % 16 < 2 || c.x % 16 > 13 || c.y % 16 < 2 || c.y % 16 > 13) continue;
    const bool red = (c.x / 16 + 3 - c.y / 16) % 2 == 0;
    EXPECT_EQ(r->colors[i], red ? (Rgb8{255, 0, 0}) : (Rgb8{0, 0, 255})) << c.x << " " << c.y;
  }
}

TEST(MeshLoad, TextureTransformOffsetAndScale) {
  auto r = voxdag::voxelize_file(data("transform_quad.gltf"), res(8));
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_EQ(r->size(), 64u);
  for (std::size_t i = 0; i < r->size(); ++i) {
    const auto c = voxdag::morton_decode3(r->codes[i]);
    // Only the right (yellow) half of the image is shown; the very left column touches the
    // green/yellow texel boundary.
    EXPECT_GE(r->colors[i].r, c.x == 0 ? 180 : 250) << c.x << " " << c.y;
    EXPECT_EQ(r->colors[i].g, 255);
  }
}

TEST(MeshLoad, TextureTransformRotation) {
  auto r = voxdag::voxelize_file(data("rotate_quad.gltf"), res(8));
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_EQ(r->size(), 64u);
  for (std::size_t i = 0; i < r->size(); ++i) {
    const auto c = voxdag::morton_decode3(r->codes[i]);
    if (c.y == 3 || c.y == 4) continue;  // the boundary
    // u' = 1 - y: green (left half of the image) for y > 0.5, yellow below.
    if (c.y >= 5) EXPECT_EQ(r->colors[i], (Rgb8{0, 255, 0})) << c.x << " " << c.y;
    if (c.y <= 2) EXPECT_EQ(r->colors[i], (Rgb8{255, 255, 0})) << c.x << " " << c.y;
  }
}

TEST(MeshLoad, MissingTextureWarnsAndUsesTheFactor) {
  auto mesh = voxdag::load_mesh(data("missing_texture.gltf"));
  ASSERT_TRUE(mesh) << mesh.error().to_string();
  ASSERT_FALSE(mesh->warnings.empty());
  EXPECT_NE(mesh->warnings[0].find("no such file.png"), std::string::npos) << mesh->warnings[0];
  auto r = voxdag::voxelize(*mesh, res(8));
  ASSERT_TRUE(r);
  const std::uint8_t half = voxdag::linear_to_srgb(0.5f);
  for (Rgb8 c : r->colors) EXPECT_EQ(c, (Rgb8{half, half, half}));
}

TEST(MeshLoad, ExternalBuffer) {
  auto mesh = voxdag::load_mesh(data("external_bin.gltf"));
  ASSERT_TRUE(mesh) << mesh.error().to_string();
  EXPECT_EQ(mesh->triangles.size(), 2u);
  const auto b = mesh->bounds();
  EXPECT_EQ(b[1][0], 1.0f);
  EXPECT_EQ(b[1][1], 1.0f);
}

TEST(MeshLoad, BrokenInputsAreErrors) {
  struct Case {
    const char* file;
    ErrorCode code;
    const char* words;
  } cases[] = {
      {"missing_bin.gltf", ErrorCode::kCorrupt, "missing_bin.bin"},
      {"truncated_bin.gltf", ErrorCode::kCorrupt, "byteLength"},
      {"nan_vertex.gltf", ErrorCode::kCorrupt, "not finite"},
      {"index_out_of_range.gltf", ErrorCode::kCorrupt, "out of range"},
      {"does_not_exist.gltf", ErrorCode::kIo, "cannot open"},
  };
  for (const Case& c : cases) {
    auto r = voxdag::load_mesh(data(c.file));
    ASSERT_FALSE(r) << c.file;
    EXPECT_EQ(r.error().code, c.code) << c.file << ": " << r.error().to_string();
    EXPECT_NE(r.error().to_string().find(c.words), std::string::npos) << r.error().to_string();
    EXPECT_EQ(r.error().to_string().find('\n'), std::string::npos);
    EXPECT_FALSE(voxdag::voxelize_file(data(c.file), res(8)));
  }
}

TEST(MeshLoad, GarbageFilesAreErrorsNotCrashes) {
  voxdag::test::TempDir dir;
  const std::string junk[] = {"",
                              "glTF",
                              std::string("glTF\x02\0\0\0\xff\xff\xff\x7f", 12),
                              "{\"asset\":{\"version\":\"2.0\"},\"meshes\":[{}]}",
                              "{\"asset\":{\"version\":\"2.0\"}}",
                              "v 1 2 3\nf 1 2 9\n",
                              std::string(1000, '\xab')};
  int i = 0;
  for (const std::string& bytes : junk) {
    for (const char* ext : {".glb", ".gltf", ".obj"}) {
      const fs::path path = dir / ("junk" + std::to_string(i++) + ext);
      std::ofstream(path, std::ios::binary) << bytes;
      auto r = voxdag::load_mesh(path);
      EXPECT_FALSE(r) << path << " " << bytes.size();
      if (!r) {
        EXPECT_NE(r.error().code, ErrorCode::kOk);
        EXPECT_EQ(r.error().to_string().find('\n'), std::string::npos);
      }
    }
  }
}

TEST(MeshLoad, IsMeshFile) {
  EXPECT_TRUE(voxdag::is_mesh_file("a/b/Model.GLB"));
  EXPECT_TRUE(voxdag::is_mesh_file("x.gltf"));
  EXPECT_TRUE(voxdag::is_mesh_file("x.obj"));
  EXPECT_TRUE(voxdag::is_mesh_file("x.fbx"));
  EXPECT_TRUE(voxdag::is_mesh_file("x.dae"));
  EXPECT_FALSE(voxdag::is_mesh_file("x.vox"));
  EXPECT_FALSE(voxdag::is_mesh_file("x.binvox"));
  EXPECT_FALSE(voxdag::is_mesh_file("missing.ply"));
  voxdag::test::TempDir dir;
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name, std::ios::binary) << text;
    return dir / name;
  };
  EXPECT_TRUE(voxdag::is_mesh_file(
      write("faces.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n")));
  EXPECT_FALSE(voxdag::is_mesh_file(write(
      "points.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n")));
  EXPECT_FALSE(voxdag::is_mesh_file(write(
      "nofaces.ply", "ply\nformat ascii 1.0\nelement vertex 3\nelement face 0\nend_header\n")));
}

// ---------------------------------------------------------------- real models (shared data)

TEST(MeshReal, SmallGlbModels) {
  VOXDAG_REQUIRE_SHARED_DATA();
  for (const char* name : {"BoxTextured.glb", "CesiumMilkTruck.glb", "Duck.glb"}) {
    auto mesh = voxdag::load_mesh(shared_mesh(std::string("small/") + name));
    ASSERT_TRUE(mesh) << mesh.error().to_string();
    EXPECT_GE(mesh->images.size(), 1u) << name;
    EXPECT_TRUE(mesh->warnings.empty()) << name;
    auto r = voxdag::voxelize(*mesh, res(64));
    ASSERT_TRUE(r) << name << ": " << r.error().to_string();
    EXPECT_GT(r->size(), 3000u) << name;
    EXPECT_LT(r->size(), 64u * 64 * 64 / 4) << name;
    EXPECT_GT(distinct_colors(*r), 20u) << name;
  }
}

TEST(MeshReal, FuzeObjWithSpaceInTextureName) {
  VOXDAG_REQUIRE_SHARED_DATA();
  auto mesh = voxdag::load_mesh(shared_mesh("small/fuze.obj"));
  ASSERT_TRUE(mesh) << mesh.error().to_string();
  // MeshLab's "Tr 1" (opaque to MeshLab, opacity 0 to assimp) is taken as opaque, with a note;
  // nothing else is worked around.
  ASSERT_EQ(mesh->warnings.size(), 1u);
  EXPECT_NE(mesh->warnings[0].find("opacity 0"), std::string::npos) << mesh->warnings[0];
  EXPECT_EQ(mesh->materials[0].alpha_mode, voxdag::AlphaMode::kOpaque);
  ASSERT_EQ(mesh->images.size(), 1u);
  EXPECT_NE(mesh->images[0].name.find("fuze uv.jpg"), std::string::npos);
  auto r = voxdag::voxelize(*mesh, res(64));
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_GT(r->size(), 3000u);
  EXPECT_GT(distinct_colors(*r), 100u);
}

TEST(MeshReal, FuzePlyWithVertexColors) {
  VOXDAG_REQUIRE_SHARED_DATA();
  EXPECT_TRUE(voxdag::is_mesh_file(shared_mesh("small/fuze.ply")));
  auto r = voxdag::voxelize_file(shared_mesh("small/fuze.ply"), res(64));
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_GT(r->size(), 2000u);
  EXPECT_GT(distinct_colors(*r), 20u);
  // cycloidal.ply: white vertex colors, the pattern is in face colors, which assimp does not
  // read (docs/voxelize.md, "Not done"): every voxel white.
  EXPECT_TRUE(voxdag::is_mesh_file(shared_mesh("small/cycloidal.ply")));
  auto mesh = voxdag::load_mesh(shared_mesh("small/cycloidal.ply"));
  ASSERT_TRUE(mesh) << mesh.error().to_string();
  EXPECT_TRUE(mesh->images.empty());
  r = voxdag::voxelize(*mesh, res(64));
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_GT(r->size(), 2000u);
  for (Rgb8 c : r->colors) ASSERT_EQ(c, (Rgb8{255, 255, 255}));
}

TEST(MeshReal, JungleScene) {
  VOXDAG_REQUIRE_SHARED_DATA();
  auto mesh = voxdag::load_mesh(shared_mesh("jungle/scene.gltf"));
  ASSERT_TRUE(mesh) << mesh.error().to_string();
  EXPECT_GT(mesh->triangles.size(), 15000u);
  EXPECT_GE(mesh->images.size(), 14u);
  auto r = voxdag::voxelize(*mesh, res(128));
  ASSERT_TRUE(r) << r.error().to_string();
  // Surface voxel counts grow with the square of the resolution: 3.8 M at 1024³ (measured
  // independently), so about 3.8 M / 64 = 59 k at 128³ (a bit more: thin parts stay one voxel
  // thick).
  EXPECT_GT(r->size(), 50000u);
  EXPECT_LT(r->size(), 90000u);
  EXPECT_GT(distinct_colors(*r), 1000u);
}

TEST(MeshReal, SteampunkRobotMissingMapsWarns) {
  VOXDAG_REQUIRE_SHARED_DATA();
  auto mesh = voxdag::load_mesh(shared_mesh("steampunk-robot/scene.gltf"));
  ASSERT_TRUE(mesh) << mesh.error().to_string();
  EXPECT_FALSE(mesh->warnings.empty());
  EXPECT_GE(mesh->images.size(), 1u);  // Body_baseColor.png is there
  auto r = voxdag::voxelize(*mesh, res(64));
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_GT(r->size(), 3000u);
  EXPECT_GT(distinct_colors(*r), 100u);
}
