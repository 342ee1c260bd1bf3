// Ray caster tests: the DAG traversal against the brute-force DDA reference on random scenes and
// cameras, special rays (axis-parallel, grazing, starting inside), LOD slots, camera checks, PNG.
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <random>
#include <unordered_map>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#define STB_IMAGE_IMPLEMENTATION
#include <stb/stb_image.h>

#include "render/reference_marcher.hpp"
#include "test_util.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/render_png.hpp"
#include "voxdag/render.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {
namespace {

using test::make_scene;
using test::reference_march;
using test::TestScene;

// Random voxels: a few solid boxes plus uniform noise, random colors.
VoxelSet random_voxels(std::uint32_t levels, std::uint32_t seed, double density) {
  std::mt19937 rng(seed);
  VoxelSet v;
  v.levels = levels;
  const std::uint32_t n = 1u << levels;
  auto color = [&] {
    return Rgb8{static_cast<std::uint8_t>(rng()), static_cast<std::uint8_t>(rng()),
                static_cast<std::uint8_t>(rng())};
  };
  std::uniform_int_distribution<std::uint32_t> coord(0, n - 1);
  const auto noise = static_cast<std::uint64_t>(density * n * n * n);
  for (std::uint64_t i = 0; i < noise; ++i) v.add(coord(rng), coord(rng), coord(rng), color());
  for (int b = 0; b < 3; ++b) {
    std::uint32_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = coord(rng);
      hi[a] = std::min(n, lo[a] + 1 + coord(rng) / 3);
    }
    const Rgb8 c = color();
    for (std::uint32_t x = lo[0]; x < hi[0]; ++x)
      for (std::uint32_t y = lo[1]; y < hi[1]; ++y)
        for (std::uint32_t z = lo[2]; z < hi[2]; ++z) v.add(x, y, z, c);
  }
  return v;
}

std::unordered_map<std::uint64_t, Rgb8> color_map(const VoxelSet& v) {
  std::unordered_map<std::uint64_t, Rgb8> m;
  for (std::size_t i = 0; i < v.size(); ++i) m[v.codes[i]] = v.colors[i];
  return m;
}

// Compares one ray of the DAG caster with the reference. Returns false (with a gtest failure)
// on disagreement; counts ties (different voxels entered at the same t) in `ties`.
bool agree(const TestScene& sc, const std::unordered_map<std::uint64_t, Rgb8>& colors,
           const Ray& ray, int& ties) {
  const RayHit h = trace_dag(sc.dag, ray);
  const test::RefHit r = reference_march(sc.dag, ray);
  auto where = [&] {
    return ::testing::Message() << "ray o=(" << ray.origin[0] << "," << ray.origin[1] << ","
                                << ray.origin[2] << ") d=(" << ray.dir[0] << "," << ray.dir[1]
                                << "," << ray.dir[2] << ") dag=" << h.hit << "@(" << h.x << ","
                                << h.y << "," << h.z << ") t=" << h.t << " ref=" << r.hit << "@("
                                << r.x << "," << r.y << "," << r.z << ") t=" << r.t;
  };
  if (h.hit != r.hit) {
    ADD_FAILURE() << where();
    return false;
  }
  if (!h.hit) return true;
  EXPECT_EQ(h.level, sc.dag.levels());
  if (h.x != r.x || h.y != r.y || h.z != r.z) {
    // Only a tie is acceptable: both cells entered at the same parameter.
    if (std::abs(h.t - r.t) > 1e-9 * (1 + std::abs(r.t))) {
      ADD_FAILURE() << "different voxels at different t: " << where();
      return false;
    }
    ++ties;
  }
  const auto slot = sc.dag.voxel_index(h.x, h.y, h.z);
  if (!slot || *slot != h.slot) {
    ADD_FAILURE() << "slot " << h.slot << " is not the voxel's slot: " << where();
    return false;
  }
  const Rgb8 want = colors.at(morton_encode3(h.x, h.y, h.z));
  if (!(sc.colors->at(h.slot) == want)) {
    ADD_FAILURE() << "color mismatch: " << where();
    return false;
  }
  if (std::abs(h.t - test::reference_cell_t(ray, h.x, h.y, h.z)) > 1e-9 * (1 + h.t)) {
    ADD_FAILURE() << "hit t differs from the cell's entry: " << where();
    return false;
  }
  return true;
}

RC_GTEST_PROP(RenderProperty, DagCasterMatchesBruteForceMarcher, ()) {
  const auto levels = *rc::gen::inRange<std::uint32_t>(2, 7);  // 4^3 .. 64^3
  const auto seed = *rc::gen::arbitrary<std::uint32_t>();
  const double density = *rc::gen::element(0.0, 0.002, 0.02, 0.1);
  const bool prefix = *rc::gen::arbitrary<bool>();
  const bool mips = *rc::gen::arbitrary<bool>();
  const TestScene sc = make_scene(random_voxels(levels, seed, density),
                                  prefix ? IndexVariant::kPrefix : IndexVariant::kCounts, mips);
  RC_PRE(!sc.dag.empty());
  const auto colors = color_map(sc.voxels);
  std::mt19937 rng(seed ^ 0x9e3779b9u);
  const double n = sc.dag.resolution();
  std::uniform_real_distribution<double> outer(-n, 2 * n), inner(0, n), unit(-1, 1);
  Camera cam;
  // Half the cameras inside the volume.
  const bool inside = *rc::gen::arbitrary<bool>();
  for (int a = 0; a < 3; ++a) {
    cam.eye[a] = inside ? inner(rng) : outer(rng);
    cam.target[a] = inner(rng);
    cam.up[a] = unit(rng);
  }
  cam.fov_deg = *rc::gen::inRange(20, 120);
  RC_PRE(validate_camera(cam).has_value());
  int ties = 0, rays = 0;
  const std::uint32_t w = 20, hgt = 15;
  for (std::uint32_t py = 0; py < hgt; ++py) {
    for (std::uint32_t px = 0; px < w; ++px, ++rays) {
      RC_ASSERT(agree(sc, colors, camera_ray(cam, w, hgt, px, py), ties));
    }
  }
  RC_ASSERT(ties * 50 <= rays);  // ties are rare with random cameras
}

TEST(Render, AxisParallelAndGrazingRays) {
  for (bool prefix : {false, true}) {
    const TestScene sc = make_scene(random_voxels(4, 7, 0.05),
                                    prefix ? IndexVariant::kPrefix : IndexVariant::kCounts, true);
    const auto colors = color_map(sc.voxels);
    int ties = 0, count = 0;
    const double n = 16;
    for (const Ray& r : test::axis_parallel_rays(n)) {
      ASSERT_TRUE(agree(sc, colors, r, ties));
      ++count;
    }
    // Grazing rays: lying in a face plane with a small slope, or almost parallel to a face.
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> pos(0, n), slope(-0.05, 0.05);
    for (int i = 0; i < 2000; ++i, ++count) {
      Ray r;
      const int axis = i % 3;
      r.origin = {pos(rng), pos(rng), pos(rng)};
      r.origin[axis] = std::floor(r.origin[axis]);  // in a face plane
      r.origin[(axis + 1) % 3] = -1;                // enter from outside
      r.dir = {0, 0, 0};
      r.dir[(axis + 1) % 3] = 1;
      r.dir[(axis + 2) % 3] = slope(rng);
      if (i % 2) r.dir[axis] = 1e-12 * (i % 4 == 1 ? 1 : -1);
      ASSERT_TRUE(agree(sc, colors, r, ties));
    }
    EXPECT_LE(ties * 100, count);
  }
}

// The traversal keeps its plane tables in ray order (octant mirroring): every octant, rays from
// outside and from inside the grid, hit t bit-equal to a slab test of the hit cell (the same
// arithmetic), the voxel and slot those of the reference.
TEST(Render, EveryOctantMatchesReferenceWithExactT) {
  for (bool prefix : {false, true}) {
    for (bool mips : {false, true}) {
      const TestScene sc = make_scene(random_voxels(6, 23 + prefix * 2 + mips, 0.01),
                                      prefix ? IndexVariant::kPrefix : IndexVariant::kCounts, mips);
      const auto colors = color_map(sc.voxels);
      std::mt19937 rng(5 + prefix + 2 * mips);
      const double n = sc.dag.resolution();
      std::uniform_real_distribution<double> outer(-n, 2 * n), inner(0, n), mag(0.05, 1);
      int ties = 0, count = 0, hits = 0;
      for (std::uint32_t octant = 0; octant < 8; ++octant) {
        for (int i = 0; i < 400; ++i, ++count) {
          Ray r;
          for (int a = 0; a < 3; ++a) {
            r.origin[a] = i % 2 ? inner(rng) : outer(rng);
            r.dir[a] = (octant >> a) & 1 ? -mag(rng) : mag(rng);
          }
          ASSERT_TRUE(agree(sc, colors, r, ties));
          const RayHit h = trace_dag(sc.dag, r);
          if (!h.hit) continue;
          ++hits;
          double tn, tf;
          std::uint32_t axis;
          slab_test(make_ray_setup(r), h.x, h.y, h.z, 1, tn, tf, axis);
          EXPECT_EQ(h.t, std::max(tn, 0.0));
          EXPECT_EQ(h.normal, (octant >> h.axis) & 1 ? 1 : -1);
        }
      }
      EXPECT_GT(hits * 10, count);  // the scene is hit often enough to mean something
      EXPECT_LE(ties * 100, count);
    }
  }
}

TEST(Render, RaysStartingInsideOccupiedVoxelsHitAtZero) {
  const TestScene sc = make_scene(random_voxels(5, 11, 0.1), IndexVariant::kCounts, false);
  const auto colors = color_map(sc.voxels);
  int ties = 0;
  for (std::size_t i = 0; i < sc.voxels.size(); i += 7) {
    const Coord3 c = morton_decode3(sc.voxels.codes[i]);
    Ray r;
    r.origin = {c.x + 0.3, c.y + 0.6, c.z + 0.45};
    r.dir = {0.3, -0.8, 0.2};
    const RayHit h = trace_dag(sc.dag, r);
    ASSERT_TRUE(h.hit);
    EXPECT_EQ(h.t, 0.0);
    EXPECT_EQ(std::tuple(h.x, h.y, h.z), std::tuple(c.x, c.y, c.z));
    ASSERT_TRUE(agree(sc, colors, r, ties));
  }
}

TEST(Render, FacesAndNormals) {
  VoxelSet v;
  v.levels = 3;
  v.add(4, 4, 4, {200, 100, 50});
  const TestScene sc = make_scene(v, IndexVariant::kCounts, false);
  struct Case {
    Vec3 o, d;
    std::uint8_t axis;
    int normal;
    double t;
  } cases[] = {{{4.5, 4.5, -1}, {0, 0, 1}, 2, -1, 5}, {{4.5, 4.5, 9}, {0, 0, -1}, 2, 1, 4},
               {{0, 4.5, 4.5}, {1, 0, 0}, 0, -1, 4},  {{8, 4.5, 4.5}, {-1, 0, 0}, 0, 1, 3},
               {{4.5, -2, 4.5}, {0, 1, 0}, 1, -1, 6}, {{4.5, 7, 4.5}, {0, -1, 0}, 1, 1, 2}};
  for (const auto& c : cases) {
    const RayHit h = trace_dag(sc.dag, Ray{c.o, c.d});
    ASSERT_TRUE(h.hit);
    EXPECT_EQ(h.axis, c.axis);
    EXPECT_EQ(h.normal, c.normal);
    EXPECT_DOUBLE_EQ(h.t, c.t);
  }
  // Misses: passing beside the voxel, pointing away, and a ray along its outer face plane from the
  // negative side (the convention puts it in the cells on the positive side of the plane).
  EXPECT_FALSE(trace_dag(sc.dag, Ray{{3.5, 4.5, -1}, {0, 0, 1}}).hit);
  EXPECT_FALSE(trace_dag(sc.dag, Ray{{4.5, 4.5, -1}, {0, 0, -1}}).hit);
  EXPECT_FALSE(trace_dag(sc.dag, Ray{{4.5, 5.0, -1}, {0, 0, 1}}).hit);
  EXPECT_TRUE(trace_dag(sc.dag, Ray{{4.5, 4.0, -1}, {0, 0, 1}}).hit);
  // Shading: the +z face faces the light more than the -y face, which beats +x.
  const Rgb8 top = shade({200, 200, 200}, 2, 1), side = shade({200, 200, 200}, 1, -1),
             right = shade({200, 200, 200}, 0, 1), back = shade({200, 200, 200}, 1, 1);
  EXPECT_GT(top.r, side.r);
  EXPECT_GT(side.r, right.r);
  EXPECT_GT(right.r, back.r);
  EXPECT_EQ(back.r, shade({200, 200, 200}, 2, -1).r);  // unlit faces get the ambient term
}

TEST(Render, RenderImageMatchesReferencePerPixel) {
  for (bool prefix : {false, true}) {
    VoxelSet v = demo_voxels(6);
    const TestScene sc =
        make_scene(std::move(v), prefix ? IndexVariant::kPrefix : IndexVariant::kCounts, prefix);
    RenderSettings s;
    s.width = 48;
    s.height = 40;
    s.threads = 2;
    auto r = render(sc.dag, *sc.colors, s);
    ASSERT_TRUE(r) << r.error().to_string();
    const auto colors = color_map(sc.voxels);
    int ties = 0, hits = 0;
    for (std::uint32_t py = 0; py < s.height; ++py) {
      for (std::uint32_t px = 0; px < s.width; ++px) {
        const std::size_t i = py * s.width + px;
        const Ray ray = camera_ray(r->camera, s.width, s.height, px, py);
        ASSERT_TRUE(agree(sc, colors, ray, ties));
        const RayHit& h = r->hits[i];
        const test::RefHit ref = reference_march(sc.dag, ray);
        ASSERT_EQ(h.hit, ref.hit);
        if (h.hit) {
          ++hits;
          EXPECT_EQ(r->albedo[i], colors.at(morton_encode3(h.x, h.y, h.z)));
          EXPECT_EQ(r->color[i], shade(r->albedo[i], h.axis, h.normal));
        } else {
          EXPECT_EQ(r->color[i], s.background);
        }
      }
    }
    EXPECT_GT(hits, static_cast<int>(s.width * s.height / 6));  // the framing shows the scene
  }
}

TEST(Render, LodHitsCarryTheNodeSlot) {
  const TestScene sc = make_scene(demo_voxels(6), IndexVariant::kCounts, true);
  const std::uint32_t L = sc.dag.levels();
  for (double lod : {1.0, 4.0, 16.0, 1e9}) {
    RenderSettings s;
    s.width = 64;
    s.height = 48;
    s.lod_pixels = lod;
    auto r = render(sc.dag, *sc.colors, s);
    ASSERT_TRUE(r) << r.error().to_string();
    int coarse = 0;
    for (const RayHit& h : r->hits) {
      if (!h.hit) continue;
      const std::uint32_t up = L - h.level;
      const auto slot = sc.dag.node_index(h.level, h.x >> up, h.y >> up, h.z >> up);
      ASSERT_TRUE(slot.has_value());
      EXPECT_EQ(*slot, h.slot);
      EXPECT_EQ((h.x >> up) << up, h.x);  // the cell corner is aligned to its level
      coarse += h.level < L;
    }
    if (lod >= 16) EXPECT_GT(coarse, 0);
    if (lod == 1e9) {
      for (const RayHit& h : r->hits) {
        if (h.hit) EXPECT_EQ(h.level, 0);
      }
    }
  }
  // LOD without mips is a usage error.
  const TestScene leaf = make_scene(demo_voxels(4), IndexVariant::kCounts, false);
  RenderSettings s;
  s.lod_pixels = 2;
  auto r = render(leaf.dag, *leaf.colors, s);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
}

TEST(Render, TinyAndEmptyImages) {
  const TestScene sc = make_scene(demo_voxels(4), IndexVariant::kCounts, false);
  RenderSettings s;
  s.width = 1;
  s.height = 1;
  auto r = render(sc.dag, *sc.colors, s);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->color.size(), 1u);
  // An empty scene renders all background.
  VoxelSet none;
  none.levels = 4;
  const TestScene empty = make_scene(none, IndexVariant::kPrefix, true);
  ASSERT_TRUE(empty.dag.empty());
  s.width = 7;
  s.height = 5;
  r = render(empty.dag, *empty.colors, s);
  ASSERT_TRUE(r) << r.error().to_string();
  for (const Rgb8& c : r->color) EXPECT_EQ(c, s.background);
  for (const ViewName view : {ViewName::kFront, ViewName::kIso, ViewName::kTop}) {
    s.view = view;
    EXPECT_TRUE(render(sc.dag, *sc.colors, s));
  }
}

TEST(Render, RejectsBadSettings) {
  const TestScene sc = make_scene(demo_voxels(4), IndexVariant::kCounts, false);
  auto code = [&](const RenderSettings& s) {
    auto r = render(sc.dag, *sc.colors, s);
    return r ? ErrorCode::kOk : r.error().code;
  };
  RenderSettings s;
  s.width = 0;
  EXPECT_EQ(code(s), ErrorCode::kInvalidArgument);
  s.width = 20000;
  EXPECT_EQ(code(s), ErrorCode::kInvalidArgument);
  s = {};
  s.camera = Camera{{1, 2, 3}, {1, 2, 3}, {0, 0, 1}, 50};
  EXPECT_EQ(code(s), ErrorCode::kInvalidArgument);
  s.camera = Camera{{1, 2, 3}, {1, 2, 9}, {0, 0, 1}, 50};  // up parallel to the view
  EXPECT_EQ(code(s), ErrorCode::kInvalidArgument);
  s.camera = Camera{{1, 2, 3}, {4, 2, 9}, {0, 0, 1}, 180};
  EXPECT_EQ(code(s), ErrorCode::kInvalidArgument);
  s.camera = Camera{{NAN, 2, 3}, {4, 2, 9}, {0, 0, 1}, 60};
  EXPECT_EQ(code(s), ErrorCode::kInvalidArgument);
  s.camera.reset();
  s.fov_deg = -1;
  EXPECT_EQ(code(s), ErrorCode::kInvalidArgument);
  s.fov_deg = 50;
  s.lod_pixels = -1;
  EXPECT_EQ(code(s), ErrorCode::kInvalidArgument);
  const test::VectorDecoder wrong({Rgb8{}});
  s = {};
  EXPECT_EQ(render(sc.dag, wrong, s).error().code, ErrorCode::kCorrupt);
  EXPECT_FALSE(parse_view_name("side"));
  EXPECT_EQ(*parse_view_name("top"), ViewName::kTop);
}

TEST(Render, OccupiedBoundsAreExactOnSmallGrids) {
  for (std::uint32_t seed = 0; seed < 20; ++seed) {
    const TestScene sc =
        make_scene(random_voxels(2 + seed % 5, seed, 0.001),
                   seed % 2 ? IndexVariant::kPrefix : IndexVariant::kCounts, false);
    if (sc.dag.empty()) continue;
    std::array<std::uint32_t, 3> lo{~0u, ~0u, ~0u}, hi{0, 0, 0};
    for (auto code : sc.voxels.codes) {
      const Coord3 c = morton_decode3(code);
      const std::uint32_t p[3] = {c.x, c.y, c.z};
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], p[a]);
        hi[a] = std::max(hi[a], p[a] + 1);
      }
    }
    const Bounds b = occupied_bounds(sc.dag);
    EXPECT_FALSE(b.empty);
    EXPECT_EQ(b.lo, lo);
    EXPECT_EQ(b.hi, hi);
  }
}

TEST(Render, PngRoundTrip) {
  test::TempDir dir;
  std::vector<Rgb8> px(5 * 3);
  for (std::size_t i = 0; i < px.size(); ++i) {
    px[i] = {static_cast<std::uint8_t>(i * 17), static_cast<std::uint8_t>(255 - i),
             static_cast<std::uint8_t>(i * i)};
  }
  const auto path = dir / "a.png";
  ASSERT_TRUE(write_png_rgb(path, px, 5, 3));
  int w = 0, h = 0, ch = 0;
  unsigned char* data = stbi_load(path.c_str(), &w, &h, &ch, 3);
  ASSERT_NE(data, nullptr);
  EXPECT_EQ(w, 5);
  EXPECT_EQ(h, 3);
  for (std::size_t i = 0; i < px.size(); ++i) {
    EXPECT_EQ(data[3 * i], px[i].r);
    EXPECT_EQ(data[3 * i + 1], px[i].g);
    EXPECT_EQ(data[3 * i + 2], px[i].b);
  }
  stbi_image_free(data);
  // 16-bit gray depth: nearest hit brightest, background 0.
  const TestScene sc = make_scene(demo_voxels(5), IndexVariant::kCounts, false);
  RenderSettings s;
  s.width = 32;
  s.height = 24;
  auto r = render(sc.dag, *sc.colors, s);
  ASSERT_TRUE(r);
  ASSERT_TRUE(write_depth_png(dir / "d.png", *r));
  ASSERT_TRUE(write_normal_png(dir / "n.png", *r));
  unsigned short* d = stbi_load_16((dir / "d.png").c_str(), &w, &h, &ch, 1);
  ASSERT_NE(d, nullptr);
  double tmin = INFINITY;
  std::size_t nearest = 0;
  for (std::size_t i = 0; i < r->hits.size(); ++i) {
    if (r->hits[i].hit && r->hits[i].t < tmin) tmin = r->hits[i].t, nearest = i;
    if (!r->hits[i].hit) EXPECT_EQ(d[i], 0);
    if (r->hits[i].hit) EXPECT_GT(d[i], 0);
  }
  EXPECT_EQ(d[nearest], 65535);
  stbi_image_free(d);
  // The in-place RGB path and the sample path are one encoder: the same bytes.
  std::vector<std::uint16_t> samples;
  for (const Rgb8& c : px) samples.insert(samples.end(), {c.r, c.g, c.b});
  auto a = encode_png_rgb(px, 5, 3);
  auto b = encode_png(samples, 5, 3, 3, 8);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(*a, *b);
  EXPECT_FALSE(encode_png_rgb(px, 5, 4));
  EXPECT_FALSE(encode_png(std::vector<std::uint16_t>(5), 2, 2, 1, 8));
  EXPECT_FALSE(encode_png(std::vector<std::uint16_t>(4), 2, 2, 2, 8));
  EXPECT_FALSE(write_png_rgb(dir / "no" / "such" / "dir.png", px, 5, 3));
}

}  // namespace
}  // namespace voxdag

namespace voxdag {
namespace {

// Runs the voxdag CLI with `args`; returns the exit status.
int run_cli(const std::string& args) {
  const std::string cmd = std::string(VOXDAG_CLI) + " " + args + " >/dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(RenderCli, RendersADemoFileWithDepthAndNormals) {
  test::TempDir dir;
  const std::string vdag = (dir / "d.vdag").string();
  ASSERT_EQ(run_cli("demo -q -r 32 --mips -o " + vdag), 0);
  const std::string out = (dir / "a.png").string(), depth = (dir / "d.png").string(),
                    normals = (dir / "n.png").string();
  ASSERT_EQ(run_cli("render " + vdag + " -o " + out + " --width 40 --height 30 --view top --lod 2" +
                    " --background 1,2,3 --depth " + depth + " --normals " + normals),
            0);
  int w = 0, h = 0, ch = 0;
  for (const auto& p : {out, depth, normals}) {
    ASSERT_TRUE(stbi_info(p.c_str(), &w, &h, &ch)) << p;
    EXPECT_EQ(w, 40);
    EXPECT_EQ(h, 30);
  }
  unsigned char* px = stbi_load(out.c_str(), &w, &h, &ch, 3);
  ASSERT_NE(px, nullptr);
  EXPECT_EQ(px[0], 1);  // a corner pixel shows the background
  EXPECT_EQ(px[1], 2);
  EXPECT_EQ(px[2], 3);
  stbi_image_free(px);
  ASSERT_EQ(run_cli("render " + vdag + " -o " + out + " --camera 40,-20,30,16,16,8,0,0,1 --fov 60"),
            0);
  // Usage errors exit 2, library errors 1, and leave no file behind.
  const std::string bad = (dir / "bad.png").string();
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --camera 1,2,3"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --background 1,2,256"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --view side"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --width 0"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --height 20000"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --camera 1,2,3,1,2,3,0,0,1"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --camera 0,0,0,0,0,1,0,0,1"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --spp 0"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --spp 257"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --spp -1"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --ao 300"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --ao x"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --ao 4 --ao-range -1"), 2);
  EXPECT_EQ(run_cli("render " + vdag + " -o " + bad + " --fov 180"), 2);
  EXPECT_FALSE(std::filesystem::exists(bad));
}

}  // namespace
}  // namespace voxdag
