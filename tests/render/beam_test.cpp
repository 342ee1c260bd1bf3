// The beam pre-pass (beam.hpp): the cone holds every ray of its block; its distance is a lower
// bound of every hit in the cone; rays started there give the same RayHit, field for field, as
// rays walked from the root entry; render() gives the same image with and without it.
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "random_voxels.hpp"
#include "render/reference_marcher.hpp"
#include "voxdag/beam.hpp"
#include "voxdag/render.hpp"

namespace voxdag {
namespace {

const bool kFixedSeed = [] {
  if (!std::getenv("RC_PARAMS")) setenv("RC_PARAMS", "seed=20261218", 0);
  return true;
}();

double angle(const Vec3& a, const Vec3& b) {
  const double d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const double la = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
  const double lb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
  return std::acos(std::clamp(d / (la * lb), -1.0, 1.0));
}

// Every pixel of a width x height image, in blocks of `block` pixels, traced with and without
// the block's beam start: the same hit in every field, and no hit before the start. Returns
// the number of blocks whose start was positive (finite or infinite), so that callers can
// check that the pre-pass did something.
template <DagView V>
int check_image(const V& view, const Camera& cam, std::uint32_t width, std::uint32_t height,
                std::uint32_t block, const BeamSettings& settings) {
  const CameraFrame frame = camera_frame(cam, width, height);
  int useful = 0;
  for (std::uint32_t y0 = 0; y0 < height; y0 += block) {
    for (std::uint32_t x0 = 0; x0 < width; x0 += block) {
      const std::uint32_t x1 = std::min(width, x0 + block), y1 = std::min(height, y0 + block);
      const auto beam = block_beam(frame, width, height, x0, y0, x1, y1);
      if (!beam) continue;
      const double distance = beam_distance(view, *beam, settings);
      useful += distance > 0;
      for (std::uint32_t py = y0; py < y1; ++py) {
        for (std::uint32_t px = x0; px < x1; ++px) {
          const Ray ray = frame_ray(frame, width, height, px, py);
          TraceOptions opt;
          opt.t_start = beam_t_start(distance, ray.dir);
          const RayHit want = trace_ray(view, ray);
          const RayHit got = trace_ray(view, ray, opt);
          if (!test::same_hit(got, want) || (want.hit && want.t < opt.t_start)) {
            ADD_FAILURE() << "pixel " << px << "," << py << " of block " << x0 << "," << y0
                          << ": start " << opt.t_start << " hit " << want.hit << " at " << want.t
                          << " voxel " << want.x << "," << want.y << "," << want.z << " got "
                          << got.hit << " at " << got.t << " voxel " << got.x << "," << got.y << ","
                          << got.z;
            return -1;
          }
        }
      }
    }
  }
  return useful;
}

RC_GTEST_PROP(Beam, ConeHoldsEveryDirectionOfItsBlock, ()) {
  const auto seed = *rc::gen::arbitrary<std::uint64_t>();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1), fov(5, 120);
  const Camera cam{
      {u(rng) * 100, u(rng) * 100, u(rng) * 100}, {u(rng), u(rng), u(rng)}, {0, 0, 1}, fov(rng)};
  RC_PRE(validate_camera(cam).has_value());
  const std::uint32_t w = 40, h = 30;
  const CameraFrame frame = camera_frame(cam, w, h);
  const auto block = *rc::gen::inRange<std::uint32_t>(1, 17);
  for (std::uint32_t y0 = 0; y0 < h; y0 += block) {
    for (std::uint32_t x0 = 0; x0 < w; x0 += block) {
      const std::uint32_t x1 = std::min(w, x0 + block), y1 = std::min(h, y0 + block);
      const auto beam = block_beam(frame, w, h, x0, y0, x1, y1);
      if (!beam) continue;
      RC_ASSERT(beam->origin == cam.eye);
      const double half = std::acos(beam->cos_half);
      // Pixel centers, and random sub-pixel points as antialiasing samples use them.
      std::uniform_real_distribution<double> fx(x0, x1), fy(y0, y1);
      for (int k = 0; k < 40; ++k) {
        const Ray r = k < 4 ? frame_ray(frame, w, h, x0 + (k & 1) * (x1 - x0 - 1),
                                        y0 + (k >> 1) * (y1 - y0 - 1))
                            : frame_ray_at(frame, w, h, fx(rng), fy(rng));
        RC_ASSERT(r.origin == beam->origin);
        RC_ASSERT(angle(r.dir, beam->axis) <= half);
      }
    }
  }
}

TEST(Beam, RejectsDegenerateDirectionSets) {
  const Vec3 o{0, 0, 0};
  EXPECT_FALSE(make_beam(o, std::span<const Vec3>{}).has_value());
  const Vec3 zero[] = {{0, 0, 0}};
  EXPECT_FALSE(make_beam(o, zero).has_value());
  const Vec3 wide[] = {{1, 0, 0}, {0, 1, 0}, {-1, 0, 0}};  // more than 60 degrees from the mean
  EXPECT_FALSE(make_beam(o, wide).has_value());
  const Vec3 one[] = {{0, 0, 2}};
  const auto b = make_beam(o, one);
  ASSERT_TRUE(b.has_value());
  EXPECT_DOUBLE_EQ(b->axis[2], 1.0);
  EXPECT_LT(std::acos(b->cos_half), 1e-6);
}

// One voxel in a 64^3 grid seen head-on: the distance is at most the voxel's, and at least that
// of the brick holding it (the default stops at bricks); a block looking away gets INFINITY.
TEST(Beam, DistanceOfOneVoxel) {
  VoxelSet set;
  set.levels = 6;
  set.add(40, 32, 32, {200, 10, 10});
  auto dag = Dag::build(std::move(set), DagBuildSettings{});
  ASSERT_TRUE(dag.has_value());
  const CountsView view(*dag);
  const Vec3 eye{0.5, 32.5, 32.5};
  const Vec3 towards[] = {{1, 0.001, 0}, {1, -0.001, 0}, {1, 0, 0.001}};
  const auto b = make_beam(eye, towards);
  ASSERT_TRUE(b.has_value());
  for (std::uint32_t cell : {1u, 2u, 4u}) {
    const double d = beam_distance(view, *b, BeamSettings{.min_cell = cell, .width_factor = 0});
    EXPECT_LE(d, 39.5) << cell;
    EXPECT_GE(d, cell == 4 ? 39.5 - 4 * std::sqrt(3.0) : 39.5 - cell * std::sqrt(3.0)) << cell;
    EXPECT_EQ(trace_ray(view, Ray{eye, {1, 0, 0}}).t, 39.5);
  }
  const Vec3 away[] = {{-1, 0.001, 0}, {-1, -0.001, 0}};
  EXPECT_EQ(beam_distance(view, *make_beam(eye, away)), INFINITY);
  EXPECT_EQ(beam_t_start(INFINITY, {1, 0, 0}), INFINITY);
  EXPECT_FALSE(trace_ray(view, Ray{eye, {1, 0, 0}}, TraceOptions{.t_start = INFINITY}).hit);
  EXPECT_EQ(beam_t_start(0, {1, 0, 0}), 0);
  EXPECT_LT(beam_t_start(10, {0, 2, 0}), 5);
  EXPECT_GT(beam_t_start(10, {0, 2, 0}), 5 * (1 - 1e-8));
}

// Random scenes (4^3 .. 1024^3), cameras outside and inside the grid, block sizes and
// pre-pass settings: the started walk hits exactly what the full walk hits.
RC_GTEST_PROP(Beam, StartedRaysHitWhatTheFullWalkHits, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 11);
  const auto count = *rc::gen::inRange<std::size_t>(1, 3000);
  const auto kind = *rc::gen::inRange<int>(0, 3);
  const auto seed = *rc::gen::arbitrary<std::uint64_t>();
  DagBuildSettings bs;
  bs.mips = *rc::gen::arbitrary<bool>();
  bs.index = *rc::gen::arbitrary<bool>() ? IndexVariant::kPrefix : IndexVariant::kCounts;
  auto dag = Dag::build(test::random_set(levels, count, kind, seed), bs);
  RC_ASSERT(dag.has_value());
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ull);
  const double n = dag->resolution();
  std::uniform_real_distribution<double> inner(0, n), outer(-n, 2 * n), u(0, 1), fov(10, 100);
  const bool inside = u(rng) < 0.3;
  Camera cam;
  for (int a = 0; a < 3; ++a) {
    cam.eye[a] = inside ? inner(rng) : outer(rng);
    cam.target[a] = inner(rng);
  }
  cam.up = {u(rng), u(rng), 1};
  cam.fov_deg = fov(rng);
  RC_PRE(validate_camera(cam).has_value());
  const auto block = *rc::gen::inRange<std::uint32_t>(1, 13);
  const BeamSettings settings{.min_cell = 1u << *rc::gen::inRange<std::uint32_t>(0, 4),
                              .width_factor = u(rng) < 0.3 ? 0.0 : 4 * u(rng)};
  visit_view(*dag, [&](const auto& view) {
    RC_ASSERT(check_image(view, cam, 24, 18, block, settings) >= 0);
    return 0;
  });
}

// Whole images of a box scene from outside: most blocks get a positive start (the pre-pass is
// not trivially 0), and the started rays agree.
TEST(Beam, CameraImagesOfBoxScene) {
  auto dag = Dag::build(test::random_set(7, 4000, 1, 5), DagBuildSettings{});
  ASSERT_TRUE(dag.has_value());
  const CountsView view(*dag);
  const Camera cams[] = {{{-80, -60, 100}, {64, 64, 64}, {0, 0, 1}, 50},
                         {{64, 64, 400}, {64, 64, 0}, {0, 1, 0}, 30},
                         {{60, 61, 63}, {0, 128, 20}, {0, 0, 1}, 90}};
  int useful = 0;
  for (const Camera& cam : cams) {
    const int u = check_image(view, cam, 64, 48, 8, BeamSettings{});
    ASSERT_GE(u, 0);
    useful += u;
  }
  EXPECT_GE(useful, 48 * 2);  // every block of the two outside cameras (of 3 x 48 blocks)
}

// render() with and without the pre-pass: the same hits and colors, with antialiasing too.
TEST(Beam, RenderIsTheSameWithAndWithoutBeam) {
  auto scene =
      test::make_scene(test::random_set(6, 3000, 1, 9), IndexVariant::kCounts, /*mips=*/false);
  for (std::uint32_t spp : {1u, 3u}) {
    RenderSettings s;
    s.width = 50;
    s.height = 37;
    s.spp = spp;
    s.threads = 2;
    s.camera = Camera{{-40, -30, 90}, {32, 32, 32}, {0, 0, 1}, 50};
    auto with = render(scene.dag, *scene.colors, s);
    s.beam_block = 0;
    auto without = render(scene.dag, *scene.colors, s);
    ASSERT_TRUE(with.has_value() && without.has_value());
    for (std::size_t i = 0; i < with->hits.size(); ++i) {
      ASSERT_TRUE(test::same_hit(with->hits[i], without->hits[i])) << i;
      ASSERT_EQ(with->color[i], without->color[i]) << i;
    }
  }
  RenderSettings bad;
  bad.beam_block = 65;
  EXPECT_FALSE(render(scene.dag, *scene.colors, bad).has_value());
}

}  // namespace
}  // namespace voxdag
