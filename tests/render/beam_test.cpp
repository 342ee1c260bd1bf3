// The beam pre-pass (beam.hpp): the cone holds every ray of its block; its distance is a lower
// bound of every hit in the cone; rays started there give the same RayHit, field for field, as
// rays walked from the root entry; render() gives the same image with and without it.
#include <cmath>
#include <numbers>
#include <optional>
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

// What check_image saw: blocks whose start was positive (finite or infinite), finite, and blocks
// whose start path went below the root, so that callers can check that the pre-pass did
// something.
struct Useful {
  int started = 0, finite = 0, handed = 0;
};

// A random scene of the properties (rapidcheck): 4^3 .. 1024^3, 1 to 3000 voxels of a random
// kind, leaf colors or mips, either index variant; and the seed its voxels came from.
std::pair<Dag, std::uint64_t> random_dag() {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 11);
  const auto count = *rc::gen::inRange<std::size_t>(1, 3000);
  const auto kind = *rc::gen::inRange<int>(0, 3);
  const auto seed = *rc::gen::arbitrary<std::uint64_t>();
  DagBuildSettings bs;
  bs.mips = *rc::gen::arbitrary<bool>();
  bs.index = *rc::gen::arbitrary<bool>() ? IndexVariant::kPrefix : IndexVariant::kCounts;
  auto dag = Dag::build(test::random_set(levels, count, kind, seed), bs);
  RC_ASSERT(dag.has_value());
  return {std::move(*dag), seed};
}

// Every pixel of a width x height image, in blocks of `block` pixels, traced from the root entry
// and from the block's start (beam distance alone, then with the start node): the same hit in
// every field, and no hit before the start. lod_pixels > 0 (views with mips): LOD at that many
// pixels, the pre-pass told so. nullopt after the first failure.
template <DagView V>
std::optional<Useful> check_image(const V& view, const Camera& cam, std::uint32_t width,
                                  std::uint32_t height, std::uint32_t block, BeamSettings settings,
                                  double lod_pixels = 0) {
  const CameraFrame frame = camera_frame(cam, width, height);
  TraceOptions full;
  full.lod_per_t = lod_pixels * 2 * std::tan(0.5 * cam.fov_deg * std::numbers::pi / 180) / height;
  settings.lod_per_distance = view.mips() ? full.lod_per_t : 0;
  Useful useful;
  for (std::uint32_t y0 = 0; y0 < height; y0 += block) {
    for (std::uint32_t x0 = 0; x0 < width; x0 += block) {
      const std::uint32_t x1 = std::min(width, x0 + block), y1 = std::min(height, y0 + block);
      const auto start = block_start(view, frame, width, height, x0, y0, x1, y1, settings);
      useful.started += start.distance > 0;
      useful.finite += start.distance > 0 && std::isfinite(start.distance);
      useful.handed += start.node.depth > 0;
      for (std::uint32_t py = y0; py < y1; ++py) {
        for (std::uint32_t px = x0; px < x1; ++px) {
          const Ray ray = frame_ray(frame, width, height, px, py);
          TraceOptions opt = full;
          opt.t_start = beam_t_start(start.distance, ray.dir);
          const RayHit want = trace_ray(view, ray, full);
          const RayHit got = trace_ray(view, ray, opt);
          const RayHit handed = trace_ray(view, ray, opt, &start.node);
          if (!test::same_hit(got, want) || !test::same_hit(handed, want) ||
              (want.hit && want.t < opt.t_start)) {
            ADD_FAILURE() << "pixel " << px << "," << py << " of block " << x0 << "," << y0
                          << ": start " << opt.t_start << " node depth " << start.node.depth
                          << " hit " << want.hit << " at " << want.t << " level " << int(want.level)
                          << " voxel " << want.x << "," << want.y << "," << want.z << " got "
                          << got.hit << " at " << got.t << " voxel " << got.x << "," << got.y << ","
                          << got.z << " from the node " << handed.hit << " at " << handed.t
                          << " voxel " << handed.x << "," << handed.y << "," << handed.z;
            return std::nullopt;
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

// The beam walk's tests of a box (beam_detail::center_box_distance2, and meets_cone with the
// level's ball): random cones (half angles 10^-4 to 1 rad) from a random apex towards a random
// point of a random box of size 1 to 1024 (in half of the cases off by up to a quarter of the
// box), and points of the box: its corners, the aimed point, the point nearest the apex and
// random ones. Whenever a point lies inside the cone the box is said to meet it, and no point is
// nearer to the apex than the box distance.
RC_GTEST_PROP(Beam, BoxTestsAreConservative, ()) {
  const auto seed = *rc::gen::arbitrary<std::uint64_t>();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  const auto scale = *rc::gen::inRange<std::uint32_t>(0, 11);
  const std::uint32_t size = 1u << scale;
  std::uint32_t lo[3];
  for (std::uint32_t& c : lo) c = size * *rc::gen::inRange<std::uint32_t>(0, 4);
  auto box_point = [&] {
    Vec3 p;
    for (int a = 0; a < 3; ++a) p[a] = lo[a] + size * unit(rng);
    return p;
  };
  Beam b;
  for (int a = 0; a < 3; ++a) b.origin[a] = (unit(rng) * 8 - 2) * size;
  const Vec3 aim = box_point();
  const double off = unit(rng) < 0.5 ? 0.0 : 0.5 * size;
  Vec3 axis;
  for (int a = 0; a < 3; ++a) axis[a] = aim[a] - b.origin[a] + (unit(rng) - 0.5) * off;
  const double len = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  RC_PRE(len > 1e-9);
  for (int a = 0; a < 3; ++a) b.axis[a] = axis[a] / len;
  const double theta = std::exp(std::log(1e-4) * unit(rng));
  b.cos_half = std::cos(theta);
  b.sin_half = std::sin(theta);
  b.tan_half = std::tan(theta);
  const beam_detail::LevelBall ball = beam_detail::level_ball(b, scale);
  Vec3 v, nearest;
  for (int a = 0; a < 3; ++a) {
    v[a] = (lo[a] + ball.half) - b.origin[a];
    nearest[a] = std::clamp(b.origin[a], double(lo[a]), double(lo[a] + size));
  }
  const bool meets = beam_detail::meets_cone(b, v, ball);
  const double d2 = beam_detail::center_box_distance2(v, ball.half);
  for (int k = 0; k < 300; ++k) {
    const Vec3 p = k < 8 ? Vec3{double(lo[0] + (k & 1) * size), double(lo[1] + (k >> 1 & 1) * size),
                                double(lo[2] + (k >> 2 & 1) * size)}
                   : k == 8 ? aim
                   : k == 9 ? nearest
                            : box_point();
    Vec3 w;
    for (int a = 0; a < 3; ++a) w[a] = p[a] - b.origin[a];
    const double wl2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    RC_ASSERT(d2 <= wl2 * (1 + 1e-12));
    const double along = w[0] * b.axis[0] + w[1] * b.axis[1] + w[2] * b.axis[2];
    if (along > std::sqrt(wl2) * b.cos_half * (1 + 1e-12)) RC_ASSERT(meets);
  }
}

// One voxel in a 64^3 grid seen head-on: the distance is at most the voxel's, and at least that
// of the ball around the cell the walk stops at (voxel, sub-cube or brick, with width_factor
// 0); a block looking away gets INFINITY.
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
// pre-pass settings (the defaults in a third of the cases): the started walk hits exactly what
// the full walk hits.
RC_GTEST_PROP(Beam, StartedRaysHitWhatTheFullWalkHits, ()) {
  const auto [dag, seed] = random_dag();
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ull);
  const double n = dag.resolution();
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
  // A third of the cases run the defaults (render()'s), the others random settings.
  const BeamSettings settings =
      u(rng) < 0.33 ? BeamSettings{}
                    : BeamSettings{.min_cell = 1u << *rc::gen::inRange<std::uint32_t>(0, 4),
                                   .width_factor = u(rng) < 0.3 ? 0.0 : 4 * u(rng)};
  const double lod = dag.mips() && u(rng) < 0.5 ? 0.25 + 4 * u(rng) : 0;
  visit_view(dag, [&](const auto& view) {
    RC_ASSERT(check_image(view, cam, 24, 18, block, settings, lod).has_value());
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
  Useful useful;
  for (const Camera& cam : cams) {
    const auto u = check_image(view, cam, 128, 96, 8, BeamSettings{});
    ASSERT_TRUE(u.has_value());
    useful.started += u->started;
    useful.finite += u->finite;
    useful.handed += u->handed;
  }
  EXPECT_GE(useful.started, 192 * 2);  // every block of the two outside cameras (of 3 x 192)
  // Of the blocks that see a voxel, most start below the root (here: all 59).
  EXPECT_GE(useful.finite, 40);
  EXPECT_GE(useful.handed, useful.finite * 3 / 4);
}

// The same with LOD (the box scene with mips, LOD at 1 and 3 pixels): the pre-pass stops where
// a ray may stop, and started rays still hit what the full walk hits, LOD cells included.
TEST(Beam, CameraImagesWithLod) {
  auto dag = Dag::build(test::random_set(8, 20000, 1, 7), DagBuildSettings{.mips = true});
  ASSERT_TRUE(dag.has_value());
  const CountsView view(*dag);
  const Camera cams[] = {{{-300, -200, 400}, {128, 128, 128}, {0, 0, 1}, 40},
                         {{128, 128, 900}, {128, 128, 0}, {0, 1, 0}, 30}};
  for (double lod : {1.0, 3.0}) {
    Useful useful;
    for (const Camera& cam : cams) {
      const auto u = check_image(view, cam, 128, 96, 8, BeamSettings{}, lod);
      ASSERT_TRUE(u.has_value());
      useful.started += u->started;
      useful.finite += u->finite;
      useful.handed += u->handed;
    }
    // Most blocks start past the root entry (384 of the 2 x 192 with the default settings, which
    // look down to voxels: the blocks that see no voxel start at infinity, though their cones
    // meet occupied bricks), and most of those with a finite start below the root.
    EXPECT_GE(useful.started, 288) << lod;
    EXPECT_GE(useful.finite, 20) << lod;
    EXPECT_GE(useful.handed, useful.finite * 3 / 4) << lod;
  }
}

// With LOD a started walk tests the cells holding its start point at their own entry, as the
// walk from the root entry does: along +x from (0.5, 0.5, 0.5) to the one voxel (63, 0, 0) of a
// 64^3 grid at LOD 1 (size < t), the node [32, 64) entered at t = 31.5 is not small enough and
// [48, 64) at 47.5 is; a start at t = 40 inside [32, 64) must not stop there (32 < 40).
TEST(Beam, LodStartTestsCellsAtTheirOwnEntry) {
  VoxelSet set;
  set.levels = 6;
  set.add(63, 0, 0, {200, 10, 10});
  auto dag = Dag::build(std::move(set), DagBuildSettings{.mips = true});
  ASSERT_TRUE(dag.has_value());
  const Ray ray{{0.5, 0.5, 0.5}, {1, 0, 0}};
  TraceOptions opt{.lod_per_t = 1};
  const RayHit want = trace_dag(*dag, ray, opt);
  ASSERT_TRUE(want.hit);
  EXPECT_EQ(want.t, 47.5);
  EXPECT_EQ(want.level, 2);
  opt.t_start = 40;
  EXPECT_TRUE(test::same_hit(trace_dag(*dag, ray, opt), want));
}

// The descent path from the root towards voxel (x, y, z), down to `depth` or to the deepest
// occupied node on the way (test helper; beam_start_node finds such paths for the pre-pass).
template <DagView V>
StartNode<typename V::Node> path_towards(const V& v, const std::uint32_t (&p)[3],
                                         std::uint32_t depth) {
  const std::uint32_t levels = v.levels();
  StartNode<typename V::Node> s;
  auto node = v.root();
  auto mask_of = [&](std::uint32_t d) {
    if (d == levels - 2) {
      s.brick = v.brick(node);
      return render_detail::brick_sub_cube_mask(s.brick);
    }
    return v.child_mask(node);
  };
  s.node[0] = node;
  s.mask[0] = mask_of(0);
  for (std::uint32_t d = 0; d < depth && d + 2 < levels; ++d) {
    const std::uint32_t bit = levels - 1 - d;
    const std::uint32_t c =
        ((p[0] >> bit) & 1) | ((p[1] >> bit) & 1) << 1 | ((p[2] >> bit) & 1) << 2;
    if (!((s.mask[d] >> c) & 1)) break;
    node = v.child_at(node, s.mask[d], c);
    s.depth = d + 1;
    for (int a = 0; a < 3; ++a) s.lo[a] = p[a] >> bit << bit;
    s.node[d + 1] = node;
    s.mask[d + 1] = mask_of(d + 1);
  }
  return s;
}

// Any start node, holding the ray's start or not, with or without a start t, LOD or not, and
// random rays from inside and outside the grid in every octant (axis-parallel ones too): the
// hit is the full walk's in every field. Rays from inside start in the node of their origin
// about half the time (the case of shadow and AO rays).
RC_GTEST_PROP(Beam, StartNodeChangesNoHit, ()) {
  const auto [dag, seed] = random_dag();
  std::mt19937_64 rng(seed ^ 0x51ed270b27a1d8c3ull);
  const double n = dag.resolution();
  std::uniform_real_distribution<double> inner(0, n), outer(-n, 2 * n), u(0, 1), dir(-1, 1);
  visit_view(dag, [&](const auto& view) {
    for (int k = 0; k < 200; ++k) {
      const bool inside = u(rng) < 0.6;
      Ray ray;
      for (int a = 0; a < 3; ++a) {
        ray.origin[a] = inside ? inner(rng) : outer(rng);
        ray.dir[a] = u(rng) < 0.15 ? 0.0 : dir(rng);
      }
      const double len =
          std::sqrt(ray.dir[0] * ray.dir[0] + ray.dir[1] * ray.dir[1] + ray.dir[2] * ray.dir[2]);
      if (!(len > 0)) continue;
      for (int a = 0; a < 3; ++a) ray.dir[a] /= len;
      TraceOptions opt;
      if (dag.mips() && u(rng) < 0.4) opt.lod_per_t = 0.002 + 0.05 * u(rng);
      // The start node: towards the origin (inside), or towards a random point.
      std::uint32_t p[3];
      for (int a = 0; a < 3; ++a) {
        const double x = inside && u(rng) < 0.8 ? ray.origin[a] : inner(rng);
        p[a] = std::min(static_cast<std::uint32_t>(x), dag.resolution() - 1);
      }
      const auto start = path_towards(view, p, *rc::gen::inRange<std::uint32_t>(0, dag.levels()));
      const RayHit want = trace_ray(view, ray, opt);
      RC_ASSERT(test::same_hit(trace_ray(view, ray, opt, &start), want));
      // A start t from the full walk's own hit (a safe start: at or before the hit's entry).
      if (want.hit && u(rng) < 0.5) {
        opt.t_start = want.t * u(rng);
        RC_ASSERT(test::same_hit(trace_ray(view, ray, opt, &start), want));
      }
    }
    return 0;
  });
}

// trace_ray's hit path (`path`, in and out), carried from ray to ray as render() carries it
// from pixel to pixel: every hit is the one traced without it, field for field (the slot sum
// reuses the levels shared with the previous hit's path); after a hit the path is the one
// towards the hit cell's corner down to its node or brick (path_towards), with mips its slot
// bases are the nodes' own slots (node_index); a miss leaves it unchanged. Secondary rays from
// just off the hit face (secondary_origin), unbounded and short (t_max), in random directions,
// give occluded_ray the same answer with that path as start node as without, and that answer is
// trace_ray's hit. Random rays from inside and outside the grid (axis-parallel ones too), each
// followed by a burst of nearby rays that share most of its path; LOD in part of the scenes with
// mips.
RC_GTEST_PROP(Beam, HitPathIsRightAndStartsSecondaryRays, ()) {
  const auto [dag, seed] = random_dag();
  std::mt19937_64 rng(seed ^ 0x2545f4914f6cdd1dull);
  const double n = dag.resolution();
  const std::uint32_t levels = dag.levels();
  std::uniform_real_distribution<double> inner(0, n), outer(-n, 2 * n), u(0, 1), dir(-1, 1);
  auto normalize = [](Vec3& d) {
    const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(len > 0)) return false;
    for (int a = 0; a < 3; ++a) d[a] /= len;
    return true;
  };
  auto random_dir = [&](Vec3& d) {
    for (int a = 0; a < 3; ++a) d[a] = u(rng) < 0.15 ? 0.0 : dir(rng);
    return normalize(d);
  };
  int secondary = 0, reused = 0;
  visit_view(dag, [&](const auto& view) {
    using Path = StartNode<typename std::decay_t<decltype(view)>::Node>;
    Path path;  // carried from ray to ray
    TraceOptions opt;
    if (dag.mips() && u(rng) < 0.3) opt.lod_per_t = 0.002 + 0.05 * u(rng);
    auto check = [&](const Ray& ray) {
      const Path before = path;
      const RayHit h = trace_ray(view, ray, opt, nullptr, &path);
      RC_ASSERT(test::same_hit(h, trace_ray(view, ray, opt)));
      if (!h.hit) {
        RC_ASSERT(path.depth == before.depth && path.slot_depth == before.slot_depth);
        for (int a = 0; a < 3; ++a) RC_ASSERT(path.lo[a] == before.lo[a]);
        return;
      }
      // The node holding the hit cell (an LOD hit of the whole grid: the root).
      const std::uint32_t corner[3] = {h.x, h.y, h.z};
      const std::uint32_t want_depth =
          h.level == 0 ? 0 : std::min<std::uint32_t>(h.level - 1, levels - 2);
      const auto want = path_towards(view, corner, want_depth);
      RC_ASSERT(path.depth == want.depth);
      for (std::uint32_t d = 0; d <= path.depth; ++d) {
        RC_ASSERT(path.node[d] == want.node[d]);
        RC_ASSERT(path.mask[d] == want.mask[d]);
      }
      for (int a = 0; a < 3; ++a) RC_ASSERT(path.lo[a] == want.lo[a]);
      if (path.depth == levels - 2) RC_ASSERT(path.brick == want.brick);
      RC_ASSERT(path.slot_depth <= path.depth);
      if (dag.mips()) {
        for (std::uint32_t d = 0; d <= path.slot_depth; ++d) {
          const std::uint32_t up = levels - d;
          RC_ASSERT(node_index(view, d, corner[0] >> up, corner[1] >> up, corner[2] >> up) ==
                    std::optional<std::uint64_t>(path.slot[d]));
        }
      }
      reused += before.slot_depth > 0;
      const Vec3 o = secondary_origin(ray, h, levels);
      for (int j = 0; j < 4; ++j) {
        Ray r{o, {}};
        if (!random_dir(r.dir)) continue;
        TraceOptions sopt;
        if (j % 2) sopt.t_max = 0.5 + 8 * u(rng);
        if (j == 3) sopt.lod_per_t = opt.lod_per_t;
        const bool want_occluded = trace_ray(view, r, sopt).hit;
        RC_ASSERT(occluded_ray(view, r, sopt) == want_occluded);
        RC_ASSERT(occluded_ray(view, r, sopt, &path) == want_occluded);
        ++secondary;
      }
    };
    for (int k = 0; k < 100; ++k) {
      Ray ray;
      const bool inside = u(rng) < 0.4;
      for (int a = 0; a < 3; ++a) ray.origin[a] = inside ? inner(rng) : outer(rng);
      if (!random_dir(ray.dir)) continue;
      check(ray);
      for (int b = 0; b < 6; ++b) {  // nearby rays: a small turn of the direction
        Ray r = ray;
        for (int a = 0; a < 3; ++a) r.dir[a] += 0.02 * dir(rng);
        if (normalize(r.dir)) check(r);
      }
    }
    return 0;
  });
  RC_TAG(secondary > 0 ? "secondary rays" : "no hit");
  RC_TAG(reused > 0 ? "slot bases reused" : "nothing reused");
}

// render() with and without the pre-pass: the same hits and colors, with antialiasing too, and
// with LOD (mips) at 1 and 2 pixels.
TEST(Beam, RenderIsTheSameWithAndWithoutBeam) {
  auto scene =
      test::make_scene(test::random_set(6, 3000, 1, 9), IndexVariant::kCounts, /*mips=*/false);
  auto mips = test::make_scene(test::random_set(7, 9000, 1, 9), IndexVariant::kPrefix, true);
  struct Case {
    const test::TestScene* scene;
    std::uint32_t spp;
    double lod;
  };
  for (const Case& c : {Case{&scene, 1, 0}, Case{&scene, 3, 0}, Case{&mips, 1, 1},
                        Case{&mips, 3, 1}, Case{&mips, 1, 2}}) {
    RenderSettings s;
    s.width = 50;
    s.height = 37;
    s.spp = c.spp;
    s.lod_pixels = c.lod;
    s.threads = 2;
    s.camera = Camera{{-40, -30, 90}, {32, 32, 32}, {0, 0, 1}, 50};
    auto with = render(c.scene->dag, *c.scene->colors, s);
    s.beam_block = 0;
    auto without = render(c.scene->dag, *c.scene->colors, s);
    ASSERT_TRUE(with.has_value() && without.has_value());
    std::size_t lod_hits = 0;
    for (std::size_t i = 0; i < with->hits.size(); ++i) {
      ASSERT_TRUE(test::same_hit(with->hits[i], without->hits[i])) << i;
      ASSERT_EQ(with->color[i], without->color[i]) << i;
      lod_hits += with->hits[i].hit && with->hits[i].level < c.scene->dag.levels();
    }
    if (c.lod > 0) EXPECT_GT(lod_hits, 0u) << c.lod;  // LOD cells are among the hits
  }
  RenderSettings bad;
  bad.beam_block = 65;
  EXPECT_FALSE(render(scene.dag, *scene.colors, bad).has_value());
}

}  // namespace
}  // namespace voxdag
