// Shadows, ambient occlusion and antialiasing of render(): each against a direct computation
// with the brute-force reference marcher (the same secondary rays, traced by the oracle),
// determinism, and the settings' error checks.
#include <cmath>

#include <gtest/gtest.h>

#include "render/reference_marcher.hpp"
#include "test_util.hpp"
#include "voxdag/render.hpp"

namespace voxdag {
namespace {

using test::make_scene;
using test::reference_march;

// A floor at z = 0 with a roof plate at z = 6 over part of it and a few pillars.
VoxelSet shelter_voxels() {
  VoxelSet v;
  v.levels = 5;
  for (std::uint32_t x = 0; x < 32; ++x)
    for (std::uint32_t y = 0; y < 32; ++y) v.add(x, y, 0, {180, 180, 180});
  for (std::uint32_t x = 8; x < 20; ++x)
    for (std::uint32_t y = 8; y < 20; ++y) v.add(x, y, 6, {200, 80, 60});
  for (std::uint32_t z = 1; z < 6; ++z) {
    v.add(8, 8, z, {90, 90, 200});
    v.add(19, 19, z, {90, 90, 200});
  }
  return v;
}

bool ref_occluded(const Dag& dag, const Ray& r, double t_max) {
  const test::RefHit h = reference_march(dag, r);
  return h.hit && h.t < t_max;
}

TEST(RenderLighting, ShadowsAndAoMatchTheReferenceOnTheSameRays) {
  for (bool prefix : {false, true}) {
    const auto sc = make_scene(shelter_voxels(),
                               prefix ? IndexVariant::kPrefix : IndexVariant::kCounts, prefix);
    RenderSettings s;
    s.width = 48;
    s.height = 36;
    s.threads = 2;
    s.shadows = true;
    s.ao_rays = 6;
    s.ao_range = 5;
    auto r = render(sc.dag, *sc.colors, s);
    ASSERT_TRUE(r) << r.error().to_string();
    const Vec3 l = light_direction(s.up_axis);
    std::uint64_t shadow = 0, ao = 0, shadowed = 0;
    for (std::uint32_t py = 0; py < s.height; ++py) {
      for (std::uint32_t px = 0; px < s.width; ++px) {
        const std::size_t i = static_cast<std::size_t>(py) * s.width + px;
        const RayHit& h = r->hits[i];
        if (!h.hit) {
          EXPECT_EQ(r->color[i], s.background);
          continue;
        }
        const Ray ray = camera_ray(r->camera, s.width, s.height, px, py);
        const Vec3 o = secondary_origin(ray, h, sc.dag.levels());
        double light = 1;
        if (l[h.axis] * h.normal > 0) {
          ++shadow;
          if (ref_occluded(sc.dag, Ray{o, l}, INFINITY)) light = 0, ++shadowed;
        }
        std::uint32_t open = 0;
        for (std::uint32_t j = 0; j < s.ao_rays; ++j) {
          const Vec3 d = ao_direction(h, px, py, 0, j, s.ao_rays);
          // Cosine-weighted around the face normal: unit length, on the normal's side.
          ASSERT_NEAR(d[0] * d[0] + d[1] * d[1] + d[2] * d[2], 1.0, 1e-12);
          ASSERT_GE(d[h.axis] * h.normal, 0.0);
          open += !ref_occluded(sc.dag, Ray{o, d}, s.ao_range);
        }
        ao += s.ao_rays;
        const Rgb8 want =
            shade(r->albedo[i], h.axis, h.normal, s.up_axis, light, double(open) / s.ao_rays);
        ASSERT_EQ(r->color[i], want) << "pixel " << px << "," << py;
      }
    }
    EXPECT_EQ(r->shadow_rays, shadow);
    EXPECT_EQ(r->ao_rays, ao);
    EXPECT_EQ(r->primary_rays, std::uint64_t{s.width} * s.height);
    EXPECT_GT(shadowed, 0u);  // the roof casts a shadow on the floor in this view
    EXPECT_LT(shadowed, shadow);
  }
}

TEST(RenderLighting, DeterministicAcrossThreadCountsAndSppAverages) {
  const auto sc = make_scene(shelter_voxels(), IndexVariant::kCounts, false);
  RenderSettings s;
  s.width = 40;
  s.height = 30;
  s.shadows = true;
  s.ao_rays = 4;
  s.spp = 5;
  s.threads = 1;
  auto a = render(sc.dag, *sc.colors, s);
  s.threads = 2;
  auto b = render(sc.dag, *sc.colors, s);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->color, b->color);
  EXPECT_EQ(a->primary_rays, 5u * 40 * 30);
  // spp averages in linear light: a pixel fully inside the background stays the background,
  // and antialiased images differ from the center-sampled one only on some pixels.
  s.spp = 1;
  auto c = render(sc.dag, *sc.colors, s);
  ASSERT_TRUE(c);
  EXPECT_EQ(a->color[0], s.background);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < c->color.size(); ++i) differ += !(a->color[i] == c->color[i]);
  EXPECT_GT(differ, 0u);
  EXPECT_LT(differ, c->color.size());
}

TEST(RenderLighting, SppOneWithoutShadowsIsThePlainShading) {
  const auto sc = make_scene(shelter_voxels(), IndexVariant::kCounts, false);
  RenderSettings s;
  s.width = 32;
  s.height = 24;
  auto r = render(sc.dag, *sc.colors, s);
  ASSERT_TRUE(r);
  for (std::size_t i = 0; i < r->color.size(); ++i) {
    const RayHit& h = r->hits[i];
    const Rgb8 want = h.hit ? shade(r->albedo[i], h.axis, h.normal, s.up_axis) : s.background;
    ASSERT_EQ(r->color[i], want);
  }
  EXPECT_EQ(r->shadow_rays + r->ao_rays, 0u);
}

TEST(RenderLighting, BadSettingsAreErrors) {
  const auto sc = make_scene(shelter_voxels(), IndexVariant::kCounts, false);
  for (auto edit :
       {+[](RenderSettings& s) { s.spp = 0; }, +[](RenderSettings& s) { s.spp = 257; },
        +[](RenderSettings& s) { s.ao_rays = 257; }, +[](RenderSettings& s) { s.ao_range = -1; },
        +[](RenderSettings& s) { s.ao_range = NAN; }, +[](RenderSettings& s) { s.up_axis = 3; }}) {
    RenderSettings s;
    s.width = 8;
    s.height = 8;
    edit(s);
    auto r = render(sc.dag, *sc.colors, s);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
  }
}

}  // namespace
}  // namespace voxdag
