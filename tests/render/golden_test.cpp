// Golden images: small scenes rendered to PNG and compared with tests/data/render/*.png within a
// tolerance. Regenerate with VOXDAG_REGENERATE_GOLDEN=1 (then look at the images).
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>
#include <stb/stb_image.h>

#include "render/reference_marcher.hpp"
#include "test_util.hpp"
#include "voxdag/render_png.hpp"
#include "voxdag/render.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {
namespace {

// A MagicaVoxel-like model at 32^3 with a small palette: a ground plate, a house with a door and
// windows, a stepped roof, and a tree.
VoxelSet house_voxels() {
  VoxelSet v;
  v.levels = 5;
  const Rgb8 grass{86, 150, 60}, wall{220, 200, 160}, roof{170, 60, 50}, trunk{110, 75, 40},
      leaves{40, 120, 50}, door{90, 60, 30};
  for (std::uint32_t x = 0; x < 32; ++x)
    for (std::uint32_t y = 0; y < 32; ++y)
      v.add(x, y, 0, ((x / 4 + y / 4) % 2) ? grass : Rgb8{76, 135, 55});
  for (std::uint32_t z = 1; z <= 10; ++z) {
    for (std::uint32_t x = 6; x <= 20; ++x) {
      for (std::uint32_t y = 8; y <= 22; ++y) {
        const bool shell = x == 6 || x == 20 || y == 8 || y == 22;
        if (!shell) continue;
        const bool door_hole = y == 8 && x >= 12 && x <= 14 && z <= 5;
        const bool window =
            (z >= 6 && z <= 8) && ((y == 8 && (x == 8 || x == 9 || x == 17 || x == 18)) ||
                                   (x == 6 && (y == 12 || y == 13 || y == 17)));
        if (window) continue;
        v.add(x, y, z, door_hole ? door : wall);
      }
    }
  }
  for (std::uint32_t k = 0; k <= 7; ++k) {
    const std::uint32_t z = 11 + k;
    for (std::uint32_t x = 5 + k; x <= 21 - k; ++x)
      for (std::uint32_t y = 7; y <= 23; ++y) v.add(x, y, z, k % 2 ? roof : Rgb8{150, 50, 45});
  }
  for (std::uint32_t z = 1; z <= 8; ++z) v.add(26, 26, z, trunk);
  for (int dx = -3; dx <= 3; ++dx)
    for (int dy = -3; dy <= 3; ++dy)
      for (int dz = -3; dz <= 3; ++dz) {
        if (dx * dx + dy * dy + dz * dz > 10) continue;
        v.add(26 + dx, 26 + dy, 11 + dz,
              Rgb8{static_cast<std::uint8_t>(40 + 10 * (dz + 3)), leaves.g, leaves.b});
      }
  return v;
}

void check_golden(const std::string& name, const RenderResult& r) {
  const auto path = test::test_data() / "render" / (name + ".png");
  const char* regen = std::getenv("VOXDAG_REGENERATE_GOLDEN");
  if (regen && std::string(regen) == "1") {
    std::filesystem::create_directories(path.parent_path());
    ASSERT_TRUE(write_color_png(path, r));
    GTEST_SKIP() << "regenerated " << path;
  }
  int w = 0, h = 0, ch = 0;
  unsigned char* data = stbi_load(path.c_str(), &w, &h, &ch, 3);
  ASSERT_NE(data, nullptr) << "missing golden " << path << " (VOXDAG_REGENERATE_GOLDEN=1)";
  ASSERT_EQ(static_cast<std::uint32_t>(w), r.width);
  ASSERT_EQ(static_cast<std::uint32_t>(h), r.height);
  // Tolerance: a channel may differ by 2 anywhere (rounding), and up to 0.5% of the pixels may
  // differ more (edge pixels where another compiler's rounding picks the neighboring voxel).
  std::size_t off = 0;
  for (std::size_t i = 0; i < r.color.size(); ++i) {
    const int d =
        std::max({std::abs(data[3 * i] - r.color[i].r), std::abs(data[3 * i + 1] - r.color[i].g),
                  std::abs(data[3 * i + 2] - r.color[i].b)});
    off += d > 2;
  }
  stbi_image_free(data);
  EXPECT_LE(off * 200, r.color.size()) << off << " pixels differ from " << path;
}

TEST(RenderGolden, Demo64Iso) {
  const auto sc = test::make_scene(demo_voxels(6), IndexVariant::kCounts, false);
  RenderSettings s;
  s.width = 200;
  s.height = 150;
  s.view = ViewName::kIso;
  auto r = render(sc.dag, *sc.colors, s);
  ASSERT_TRUE(r) << r.error().to_string();
  check_golden("v1_demo64_iso", *r);
}

TEST(RenderGolden, Demo64IsoLod) {
  const auto sc = test::make_scene(demo_voxels(6), IndexVariant::kPrefix, true);
  RenderSettings s;
  s.width = 200;
  s.height = 150;
  s.lod_pixels = 8;
  auto r = render(sc.dag, *sc.colors, s);
  ASSERT_TRUE(r) << r.error().to_string();
  check_golden("v1_demo64_iso_lod8", *r);
}

TEST(RenderGolden, HouseFrontAndTop) {
  const auto sc = test::make_scene(house_voxels(), IndexVariant::kPrefix, true);
  for (const auto& [view, name] : {std::pair{ViewName::kFront, "v1_house32_front"},
                                   std::pair{ViewName::kTop, "v1_house32_top"}}) {
    RenderSettings s;
    s.width = 160;
    s.height = 120;
    s.view = view;
    s.fov_deg = 40;
    auto r = render(sc.dag, *sc.colors, s);
    ASSERT_TRUE(r) << r.error().to_string();
    check_golden(name, *r);
  }
  // A camera given explicitly, looking into the door from inside the volume.
  RenderSettings s;
  s.width = 120;
  s.height = 90;
  s.camera = Camera{{13.5, 2.5, 4.0}, {13.5, 20, 5}, {0, 0, 1}, 70};
  auto r = render(sc.dag, *sc.colors, s);
  ASSERT_TRUE(r) << r.error().to_string();
  check_golden("v1_house32_door", *r);
}

TEST(RenderGolden, HouseShadowsAoSpp) {
  const auto sc = test::make_scene(house_voxels(), IndexVariant::kCounts, false);
  RenderSettings s;
  s.width = 160;
  s.height = 120;
  s.fov_deg = 40;
  s.shadows = true;
  s.ao_rays = 8;
  s.ao_range = 6;
  s.spp = 4;
  auto r = render(sc.dag, *sc.colors, s);
  ASSERT_TRUE(r) << r.error().to_string();
  check_golden("v1_house32_iso_shadows_ao8_spp4", *r);
}

}  // namespace
}  // namespace voxdag
