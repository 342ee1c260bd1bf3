// Alpha (issue 16 §1): MASK cut-outs drop the surface less opaque than the cutoff, the filtered
// alpha of a voxel's piece is its opaque fraction, BLEND follows blend_cutoff, transparent
// texels' colors do not bleed, OPAQUE ignores alpha. On the generated models of
// tests/data/voxelize (make.py).
#include <gtest/gtest.h>

#include <array>
#include <fstream>

#include "test_util.hpp"
#include "voxdag/voxelize.hpp"

namespace {

using voxdag::Rgb8;

std::filesystem::path data(const std::string& name) {
  return voxdag::test::test_data() / "voxelize" / name;
}

voxdag::VoxelizeSettings res(std::uint32_t n, float blend_cutoff = 0.5f) {
  voxdag::VoxelizeSettings s;
  s.resolution = n;
  s.blend_cutoff = blend_cutoff;
  return s;
}

TEST(Alpha, LoaderReadsGltfAlphaModeAndCutoff) {
  auto m = voxdag::load_mesh(data("cutout_quad.gltf"));
  ASSERT_TRUE(m) << m.error().to_string();
  EXPECT_EQ(m->materials[0].alpha_mode, voxdag::AlphaMode::kMask);
  EXPECT_FLOAT_EQ(m->materials[0].alpha_cutoff, 0.5f);
  m = voxdag::load_mesh(data("alpha_checker_06.gltf"));
  ASSERT_TRUE(m);
  EXPECT_FLOAT_EQ(m->materials[0].alpha_cutoff, 0.6f);
  m = voxdag::load_mesh(data("blend_quad.gltf"));
  ASSERT_TRUE(m);
  EXPECT_EQ(m->materials[0].alpha_mode, voxdag::AlphaMode::kBlend);
  EXPECT_FLOAT_EQ(m->materials[0].base_color[3], 0.3f);
  m = voxdag::load_mesh(data("checker_quad.gltf"));
  ASSERT_TRUE(m);
  EXPECT_EQ(m->materials[0].alpha_mode, voxdag::AlphaMode::kOpaque);
}

// The quad's left half is opaque red, its right half transparent blue. Away from the border
// column pair every voxel of the left half remains, pure red, and none of the right half; at
// the border a piece stays when its filtered alpha (the texture level of the voxel's footprint
// mixes the two halves there) reaches the cutoff, and then shows red only: the transparent
// blue does not bleed in (alpha-weighted filtering).
TEST(Alpha, MaskCutOutDropsTheTransparentHalf) {
  for (std::uint32_t n : {8u, 16u, 64u}) {
    auto r = voxdag::voxelize_file(data("cutout_quad.gltf"), res(n));
    ASSERT_TRUE(r) << r.error().to_string();
    std::size_t left = 0, border = 0;
    for (std::size_t i = 0; i < r->size(); ++i) {
      const auto c = voxdag::morton_decode3(r->codes[i]);
      EXPECT_LE(c.x, n / 2) << n << ": a voxel of the transparent half at " << c.x << " " << c.y;
      EXPECT_EQ(r->colors[i], (Rgb8{255, 0, 0})) << n << ": " << c.x << " " << c.y;
      ++(c.x + 1 < n / 2 ? left : border);
    }
    EXPECT_EQ(left, std::size_t{n} * (n / 2 - 1)) << n;
    EXPECT_LE(border, std::size_t{2} * n) << n;
  }
}

// A one-texel alpha checker: every voxel's piece is half opaque (filtered alpha 128/255), so a
// cutoff below one half keeps the whole quad and one above drops it all. The kept color is the
// opaque texels' green: the transparent texels' black does not darken it.
TEST(Alpha, EnoughMeansTheOpaqueFractionReachesTheCutoff) {
  auto keep = voxdag::voxelize_file(data("alpha_checker_04.gltf"), res(8));
  ASSERT_TRUE(keep) << keep.error().to_string();
  EXPECT_EQ(keep->size(), 64u);
  for (Rgb8 c : keep->colors) EXPECT_EQ(c, (Rgb8{0, 255, 0}));
  auto drop = voxdag::voxelize_file(data("alpha_checker_06.gltf"), res(8));
  ASSERT_FALSE(drop);
  EXPECT_EQ(drop.error().code, voxdag::ErrorCode::kEmpty);
}

TEST(Alpha, BlendFollowsTheBlendCutoff) {
  // Alpha 0.3 everywhere: dropped at the default 0.5, kept from 0.3 down, opaque-like at 0.
  auto dropped = voxdag::voxelize_file(data("blend_quad.gltf"), res(8));
  ASSERT_FALSE(dropped);
  EXPECT_EQ(dropped.error().code, voxdag::ErrorCode::kEmpty);
  for (float cut : {0.3f, 0.0f}) {
    auto kept = voxdag::voxelize_file(data("blend_quad.gltf"), res(8, cut));
    ASSERT_TRUE(kept) << cut;
    EXPECT_EQ(kept->size(), 64u) << cut;
    for (Rgb8 c : kept->colors) EXPECT_EQ(c, (Rgb8{255, 255, 255}));
  }
  EXPECT_FALSE(voxdag::voxelize_file(data("blend_quad.gltf"), res(8, 0.31f)));
}

TEST(Alpha, OpaqueMaterialsIgnoreAlpha) {
  auto m = voxdag::load_mesh(data("cutout_quad.gltf"));
  ASSERT_TRUE(m);
  m->materials[0].alpha_mode = voxdag::AlphaMode::kOpaque;
  voxdag::VoxelizeSettings s = res(8);
  auto r = voxdag::voxelize(*m, s);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->size(), 64u);  // the whole quad, blue on the right
  for (std::size_t i = 0; i < r->size(); ++i) {
    const auto c = voxdag::morton_decode3(r->codes[i]);
    if (c.x == 3 || c.x == 4) continue;  // the border, filtered across both halves
    EXPECT_EQ(r->colors[i], c.x < 4 ? (Rgb8{255, 0, 0}) : (Rgb8{0, 0, 255})) << c.x;
  }
}

// OBJ/MTL (issue 16 §1): dissolve d < 1 makes a kBlend material of alpha d, dropped or kept by
// blend_cutoff like glTF BLEND (kept below 0.3, the edge being float rounding); d 0 (the MTL "Tr"
// ambiguity) is taken as opaque with a warning; an opacity map that is not the diffuse texture is a
// warning, not alpha.
TEST(Alpha, ObjDissolveIsBlendAlpha) {
  voxdag::test::TempDir dir;
  auto write_obj = [&](const std::string& stem, const std::string& mtl) {
    std::ofstream(dir / (stem + ".mtl")) << "newmtl m\nKd 1 1 1\n" + mtl;
    std::ofstream(dir / (stem + ".obj"))
        << "mtllib " + stem + ".mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl m\n"
        << "f 1 2 3\nf 1 3 4\n";
    return dir / (stem + ".obj");
  };
  const auto blend = write_obj("blend", "d 0.3\n");
  // The quad's material (assimp puts a default one first).
  auto material = [](const voxdag::Mesh& mesh) {
    return mesh.materials.at(mesh.triangles.at(0).material);
  };
  auto m = voxdag::load_mesh(blend);
  ASSERT_TRUE(m) << m.error().to_string();
  EXPECT_EQ(material(*m).alpha_mode, voxdag::AlphaMode::kBlend);
  EXPECT_FLOAT_EQ(material(*m).base_color[3], 0.3f);
  auto dropped = voxdag::voxelize_file(blend, res(8));
  ASSERT_FALSE(dropped);
  EXPECT_EQ(dropped.error().code, voxdag::ErrorCode::kEmpty);
  auto kept = voxdag::voxelize_file(blend, res(8, 0.29f));
  ASSERT_TRUE(kept) << kept.error().to_string();
  EXPECT_EQ(kept->size(), 64u);

  auto zero = voxdag::load_mesh(write_obj("zero", "d 0\n"));
  ASSERT_TRUE(zero) << zero.error().to_string();
  EXPECT_EQ(material(*zero).alpha_mode, voxdag::AlphaMode::kOpaque);
  ASSERT_EQ(zero->warnings.size(), 1u);
  EXPECT_NE(zero->warnings[0].find("opacity 0"), std::string::npos) << zero->warnings[0];

  auto map = voxdag::load_mesh(write_obj("map", "map_d other.png\n"));
  ASSERT_TRUE(map) << map.error().to_string();
  EXPECT_EQ(material(*map).alpha_mode, voxdag::AlphaMode::kOpaque);
  bool warned = false;
  for (const std::string& w : map->warnings) warned |= w.find("other.png") != std::string::npos;
  EXPECT_TRUE(warned);
}

// Vertex alpha multiplies the material's (mesh.hpp, AlphaMode): a BLEND quad whose corners have
// alpha 0.2 is dropped at the default cutoff and kept below 0.2 (its filtered alpha is 0.2 up to
// float rounding, so a cutoff of exactly 0.2 is the edge); the same corners on an opaque
// material change nothing.
TEST(Alpha, VertexAlphaCountsForBlend) {
  voxdag::Mesh mesh;
  voxdag::Material mat;
  mat.alpha_mode = voxdag::AlphaMode::kBlend;
  mesh.materials.push_back(mat);
  const std::array<float, 3> a{0, 0, 0}, b{1, 0, 0}, c{1, 1, 0}, d{0, 1, 0};
  for (const auto& t : {std::array{a, b, c}, std::array{a, c, d}}) {
    voxdag::MeshTriangle tri;
    tri.p = t;
    for (auto& col : tri.color) col = {1, 1, 1, 0.2f};
    mesh.triangles.push_back(tri);
  }
  EXPECT_FALSE(voxdag::voxelize(mesh, res(8)));
  auto kept = voxdag::voxelize(mesh, res(8, 0.19f));
  ASSERT_TRUE(kept) << kept.error().to_string();
  EXPECT_EQ(kept->size(), 64u);
  mesh.materials[0].alpha_mode = voxdag::AlphaMode::kOpaque;
  auto opaque = voxdag::voxelize(mesh, res(8));
  ASSERT_TRUE(opaque) << opaque.error().to_string();
  EXPECT_EQ(opaque->size(), 64u);
}

}  // namespace
