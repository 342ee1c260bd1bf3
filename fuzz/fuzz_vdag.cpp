// libFuzzer target: the .vdag reader. Each input is parsed twice: as it is (the checksums stop
// most mutations) and with its checksums recomputed (reseal_vdag_checksums), so that mutations
// reach the header, table and section checks behind them. An accepted file must validate, answer
// queries that agree with a full traversal, open its color stream, and serialize back to bytes
// that parse to the same contents; a DAG variant file's DVAR must validate and answer (voxels,
// slots, ray hits) as the DAG it expands to.
#include <cstdint>
#include <vector>

#include "fuzz_util.hpp"
#include "voxdag/dag_view.hpp"
#include "voxdag/format.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/packed_dag.hpp"
#include "voxdag/render.hpp"
#include "voxdag/scene.hpp"

namespace voxdag::fuzz {
namespace {

bool same_parts(const DagParts& a, const DagParts& b) {
  return a.levels == b.levels && a.index == b.index && a.mips == b.mips &&
         a.voxel_count == b.voxel_count && a.slot_count == b.slot_count &&
         a.level_nodes == b.level_nodes && a.level_starts == b.level_starts && a.words == b.words &&
         a.bricks == b.bricks && a.big_counts == b.big_counts;
}

void check_accepted(const VdagContents& c) {
  const Dag& dag = c.dag;
  VOXDAG_FUZZ_CHECK(dag.validate().has_value());
  VOXDAG_FUZZ_CHECK(c.color_count == dag.slot_count());
  const std::uint32_t res = dag.resolution();
  // A traversal agrees with point queries on the first voxels (bounded: files may hold billions).
  std::uint64_t visited = 0, last_slot = 0;
  bool first = true;
  std::uint64_t last_code = 0;
  if (dag.voxel_count() <= (1u << 16)) {
    dag.for_each_voxel([&](std::uint64_t code, std::uint64_t slot) {
      VOXDAG_FUZZ_CHECK(first || code > last_code);
      VOXDAG_FUZZ_CHECK(first || slot > last_slot);
      VOXDAG_FUZZ_CHECK(slot < dag.slot_count());
      if (visited < 256) {
        const auto [x, y, z] = morton_decode3(code);
        VOXDAG_FUZZ_CHECK(x < res && y < res && z < res);
        VOXDAG_FUZZ_CHECK(dag.voxel_index(x, y, z) == slot);
      }
      first = false;
      last_code = code;
      last_slot = slot;
      ++visited;
    });
    VOXDAG_FUZZ_CHECK(visited == dag.voxel_count());
  }
  // Queries anywhere, including outside the grid, never fail.
  for (std::uint32_t q : {0u, 1u, res / 2, res - 1, res, 0xffffffffu}) {
    (void)dag.voxel_index(q, q, q);
    (void)dag.voxel_index(q, 0, res - 1);
    for (std::uint32_t level = 0; level <= dag.levels() + 1; ++level) {
      (void)dag.node_index(level, q >> (dag.levels() - std::min(level, dag.levels())), 0, 0);
    }
  }
  // The color stream opens (or is rejected) and answers queries.
  if (c.color_count <= (1u << 20)) {
    auto scene = Scene::from_contents(c);
    if (scene) {
      VOXDAG_FUZZ_CHECK(scene->colors().size() == c.color_count);
      for (std::uint32_t q : {0u, res / 2, res - 1}) (void)scene->color(q, q, q);
      if (c.color_count > 0) {
        (void)scene->colors().at(0);
        (void)scene->colors().at(c.color_count - 1);
      }
    }
  }
  // A DAG variant file (DVAR): the variant validates and answers as the expanded DAG.
  if (c.variant) {
    const PackedDag& v = *c.variant;
    VOXDAG_FUZZ_CHECK(v.validate().has_value());
    VOXDAG_FUZZ_CHECK(v.voxel_count() == dag.voxel_count() && v.slot_count() == dag.slot_count());
    if (dag.voxel_count() <= (1u << 16)) {
      std::uint64_t n = 0;
      for_each_voxel(PackedView(v), [&](std::uint64_t code, std::uint64_t slot) {
        if (n++ >= 256) return;
        const auto [x, y, z] = morton_decode3(code);
        VOXDAG_FUZZ_CHECK(dag.voxel_index(x, y, z) == slot);
      });
      VOXDAG_FUZZ_CHECK(n == dag.voxel_count());
      // Rays through the variant hit what they hit in the plain DAG, slot for slot (child
      // decode and the preceding siblings' sums of mirrored instances, as the renderer uses them).
      const double r = res;
      const Ray rays[] = {{{-1, 0.5 * r, 0.5 * r}, {1, 0.01, 0.02}},
                          {{r + 1, 0.3 * r, 0.7 * r}, {-1, 0.1, -0.05}},
                          {{0.5 * r, -1, 0.5 * r}, {0.03, 1, -0.02}},
                          {{-1, -1, -1}, {1, 1.01, 0.99}},
                          {{r + 1, r + 1, r + 1}, {-1, -0.98, -1.02}}};
      for (const Ray& ray : rays) {
        const RayHit a = trace_ray(PackedView(v), ray);
        const RayHit b = visit_view(dag, [&](const auto& pv) { return trace_ray(pv, ray); });
        VOXDAG_FUZZ_CHECK(a.hit == b.hit && a.x == b.x && a.y == b.y && a.z == b.z &&
                          a.slot == b.slot && a.t == b.t);
      }
    }
  }
  // Serialize and parse again: the same contents.
  auto bytes = serialize_vdag(c);
  VOXDAG_FUZZ_CHECK(bytes.has_value());
  auto again = parse_vdag(*bytes, "reserialized");
  VOXDAG_FUZZ_CHECK(again.has_value());
  VOXDAG_FUZZ_CHECK(same_parts(again->dag.parts(), dag.parts()));
  VOXDAG_FUZZ_CHECK(again->codec == c.codec && again->color_payload == c.color_payload);
  VOXDAG_FUZZ_CHECK(again->color_count == c.color_count);
  VOXDAG_FUZZ_CHECK(!again->variant == !c.variant);
  if (c.variant) VOXDAG_FUZZ_CHECK(encode_dvar(*again->variant) == encode_dvar(*c.variant));
}

void parse_one(std::span<const std::uint8_t> bytes) {
  auto r = parse_vdag(bytes, "fuzz");
  if (!r) {
    VOXDAG_FUZZ_CHECK(r.error().code != ErrorCode::kOk && !r.error().message.empty());
    return;
  }
  check_accepted(*r);
}

}  // namespace
}  // namespace voxdag::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace voxdag;
  fuzz::parse_one({data, size});
  (void)read_vdag_layout({data, size}, "fuzz");
  std::vector<std::uint8_t> copy(data, data + size);
  if (reseal_vdag_checksums(copy)) fuzz::parse_one(copy);
  return 0;
}
