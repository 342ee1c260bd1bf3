// The DAG caster against Embree 3 (an independent ray tracer) on the same voxels: Embree traces
// one quad per exposed voxel face, the DAG walk (with the beam pre-pass, as render() runs it)
// traces the voxels, and at least 99.9 % of the pixels must agree: both miss, or both hit the
// same voxel (a pixel whose ray passes within float rounding of a voxel edge may pick the
// neighbor; Embree runs in robust mode, whose edges are watertight: in its default mode rays
// through the shared edge of two faces slip through on 0.1 % of the house's pixels). The views are
// chosen so that a share of the pixels between 15 % and 95 % hit, so an image of misses (or of hits
// on a wall) cannot pass by chance. Skipped when the build has no Embree (libembree-dev).
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "random_voxels.hpp"
#include "voxdag/beam.hpp"
#include "voxdag/import.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/render.hpp"

#ifdef VOXDAG_HAVE_EMBREE
#include <embree3/rtcore.h>
#endif

namespace voxdag {
namespace {

#ifdef VOXDAG_HAVE_EMBREE

// Embree over the exposed faces of a DAG's voxels: four vertices per face (no sharing, kept
// simple), the owning voxel per quad.
class EmbreeVoxels {
 public:
  explicit EmbreeVoxels(const Dag& dag, const std::vector<std::uint64_t>& codes) {
    const std::uint32_t n = dag.resolution();
    for (const std::uint64_t code : codes) {
      const Coord3 c = morton_decode3(code);
      const std::uint32_t p[3] = {c.x, c.y, c.z};
      for (std::uint32_t dir = 0; dir < 6; ++dir) {
        const std::uint32_t a = dir / 2, b = (a + 1) % 3, d = (a + 2) % 3;
        const bool positive = dir & 1;
        std::uint32_t q[3] = {p[0], p[1], p[2]};
        if (positive ? q[a] + 1 < n : q[a] > 0) {
          q[a] = positive ? q[a] + 1 : q[a] - 1;
          if (dag.contains(q[0], q[1], q[2])) continue;  // hidden face
        }
        for (std::uint32_t k = 0; k < 4; ++k) {
          float v[3] = {static_cast<float>(p[0]), static_cast<float>(p[1]),
                        static_cast<float>(p[2])};
          if (positive) v[a] += 1;
          v[b] += (k == 1 || k == 2) ? 1 : 0;
          v[d] += k >= 2 ? 1 : 0;
          indices_.push_back(static_cast<std::uint32_t>(vertices_.size() / 3));
          vertices_.insert(vertices_.end(), v, v + 3);
        }
        voxel_.push_back(code);
      }
    }
    vertices_.push_back(0);  // Embree reads 16 bytes at the last vertex
    device_ = rtcNewDevice("threads=1");
    scene_ = rtcNewScene(device_);
    // Robust mode: watertight edges, so that rays through the shared edge of two faces do not
    // slip through the surface.
    rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);
    RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_QUAD);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, vertices_.data(), 0,
                               3 * sizeof(float), (vertices_.size() - 1) / 3);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4, indices_.data(), 0,
                               4 * sizeof(std::uint32_t), indices_.size() / 4);
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene_, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene_);
  }
  ~EmbreeVoxels() {
    rtcReleaseScene(scene_);
    rtcReleaseDevice(device_);
  }
  EmbreeVoxels(const EmbreeVoxels&) = delete;
  EmbreeVoxels& operator=(const EmbreeVoxels&) = delete;

  // The Morton code of the voxel the ray hits first, or nullopt.
  std::optional<std::uint64_t> trace(const Ray& ray) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit r{};
    r.ray.org_x = static_cast<float>(ray.origin[0]);
    r.ray.org_y = static_cast<float>(ray.origin[1]);
    r.ray.org_z = static_cast<float>(ray.origin[2]);
    r.ray.dir_x = static_cast<float>(ray.dir[0]);
    r.ray.dir_y = static_cast<float>(ray.dir[1]);
    r.ray.dir_z = static_cast<float>(ray.dir[2]);
    r.ray.tnear = 0;
    r.ray.tfar = INFINITY;
    r.ray.mask = ~0u;
    r.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene_, &ctx, &r);
    if (r.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
    return voxel_[r.hit.primID];
  }
  std::size_t quads() const { return voxel_.size(); }

 private:
  std::vector<float> vertices_;
  std::vector<std::uint32_t> indices_;
  std::vector<std::uint64_t> voxel_;
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
};

struct Agreement {
  std::size_t pixels = 0, hits = 0, same = 0;
};

// A width x height image of `cam` traced by both, the DAG in 8x8 beam blocks.
Agreement compare(const Dag& dag, const EmbreeVoxels& embree, const Camera& cam,
                  std::uint32_t width, std::uint32_t height) {
  const CameraFrame frame = camera_frame(cam, width, height);
  Agreement a;
  visit_view(dag, [&](const auto& view) {
    for (std::uint32_t y0 = 0; y0 < height; y0 += 8) {
      for (std::uint32_t x0 = 0; x0 < width; x0 += 8) {
        const std::uint32_t x1 = std::min(width, x0 + 8), y1 = std::min(height, y0 + 8);
        double distance = 0;
        if (auto b = block_beam(frame, width, height, x0, y0, x1, y1)) {
          distance = beam_distance(view, *b);
        }
        for (std::uint32_t py = y0; py < y1; ++py) {
          for (std::uint32_t px = x0; px < x1; ++px) {
            const Ray ray = frame_ray(frame, width, height, px, py);
            TraceOptions opt;
            opt.t_start = beam_t_start(distance, ray.dir);
            const RayHit h = trace_ray(view, ray, opt);
            const auto e = embree.trace(ray);
            ++a.pixels;
            a.hits += h.hit;
            if (h.hit != e.has_value()) continue;
            a.same += !h.hit || *e == morton_encode3(h.x, h.y, h.z);
          }
        }
      }
    }
    return 0;
  });
  return a;
}

void expect_agreement(const Dag& dag, const std::vector<std::uint64_t>& codes,
                      const std::vector<Camera>& cams) {
  const EmbreeVoxels embree(dag, codes);
  ASSERT_GT(embree.quads(), 0u);
  for (const Camera& cam : cams) {
    const Agreement a = compare(dag, embree, cam, 160, 120);
    const double hit_share = static_cast<double>(a.hits) / a.pixels;
    const double same = static_cast<double>(a.same) / a.pixels;
    EXPECT_GT(hit_share, 0.15) << "view too empty to mean anything";
    EXPECT_LT(hit_share, 0.95) << "view too full to mean anything";
    EXPECT_GE(same, 0.999) << a.pixels - a.same << " of " << a.pixels << " pixels differ";
  }
}

// Clustered random voxels (many isolated voxels, so many edges) and solid boxes at 128^3.
TEST(EmbreeAgreement, GeneratedScene) {
  VoxelSet set = test::random_set(7, 20000, 1, 42);
  for (std::uint32_t x = 10; x < 50; ++x) {
    for (std::uint32_t y = 80; y < 120; ++y) {
      for (std::uint32_t z = 0; z < 12; ++z) set.add(x, y, z, {90, 90, 90});
    }
  }
  ASSERT_TRUE(set.normalize(DuplicateRule::kLast).has_value());
  const std::vector<std::uint64_t> codes = set.codes;
  auto dag = Dag::build(std::move(set), DagBuildSettings{});
  ASSERT_TRUE(dag.has_value());
  expect_agreement(*dag, codes,
                   {Camera{{-20, -10, 120}, {58, 58, 50}, {0, 0, 1}, 40},
                    Camera{{58, -40, 60}, {58, 58, 40}, {0, 0, 1}, 40},
                    Camera{{58, 58, 200}, {58, 58, 0}, {0, 1, 0}, 30}});
}

// A real MagicaVoxel scene (skipped without ../shared/data): its automatic iso and front views.
TEST(EmbreeAgreement, MagicaVoxelHouse) {
  const std::filesystem::path path =
      std::filesystem::path(VOXDAG_SHARED_DATA) / "vox/mmmm/obj_house3.vox";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " absent";
  auto set = import_file(path, ImportSettings{});
  ASSERT_TRUE(set.has_value()) << set.error().to_string();
  ASSERT_TRUE(set->normalize(DuplicateRule::kLast).has_value());
  const std::vector<std::uint64_t> codes = set->codes;
  auto dag = Dag::build(std::move(*set), DagBuildSettings{});
  ASSERT_TRUE(dag.has_value());
  const auto cells = occupied_cells(*dag);
  expect_agreement(*dag, codes,
                   {fit_camera(cells, dag->resolution(), ViewName::kIso, 50, 160.0 / 120),
                    fit_camera(cells, dag->resolution(), ViewName::kFront, 50, 160.0 / 120)});
}

#else

TEST(EmbreeAgreement, SkippedWithoutEmbree) {
  GTEST_SKIP() << "built without Embree 3 (apt-get install libembree-dev)";
}

#endif

}  // namespace
}  // namespace voxdag
