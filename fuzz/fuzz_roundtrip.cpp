// libFuzzer round-trip target: bytes -> a random voxel set -> build_contents -> serialize_vdag ->
// parse_vdag -> Scene, then compare with the input. Byte 0: levels (2..9); byte 1: bit 0 index
// variant, bit 1 mips, bits 2-3 codec (raw, vbr lossless, vbr, bc1), bit 4 duplicate rule; then
// 9 bytes per voxel: x, y, z as u16 (taken modulo the resolution) and r g b.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "fuzz_util.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/format.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace voxdag;
  fuzz::Bytes in(data, size);
  const std::uint32_t levels = 2 + in.u8() % 8;
  const std::uint8_t flags = in.u8();
  const std::uint32_t mask = (1u << levels) - 1;
  VoxelSet voxels;
  voxels.levels = levels;
  while (in.left() >= 9) {
    const std::uint32_t x = (in.u8() | in.u8() << 8) & mask;
    const std::uint32_t y = (in.u8() | in.u8() << 8) & mask;
    const std::uint32_t z = (in.u8() | in.u8() << 8) & mask;
    const Rgb8 c{in.u8(), in.u8(), in.u8()};
    voxels.add(x, y, z, c);
  }
  VOXDAG_FUZZ_CHECK(
      voxels.normalize((flags & 16) ? DuplicateRule::kAverage : DuplicateRule::kLast).has_value());
  VOXDAG_FUZZ_CHECK(voxels.is_normalized());

  BuildSettings bs;
  bs.threads = 1;
  bs.index = (flags & 1) ? IndexVariant::kPrefix : IndexVariant::kCounts;
  bs.mips = (flags & 2) != 0;
  static const char* const kCodecs[] = {"raw", "vbr:threshold=0", "vbr", "bc1"};
  const int codec = (flags >> 2) & 3;
  bs.codec = kCodecs[codec];
  const bool exact = codec < 2;
  auto built = build_contents(voxels, bs, "fuzz");
  VOXDAG_FUZZ_CHECK(built.has_value());
  // raw's payload is the color stream itself (payload_source): compare bytes, not vectors.
  VOXDAG_FUZZ_CHECK(built->load_payload().has_value());
  auto bytes = serialize_vdag(*built);
  VOXDAG_FUZZ_CHECK(bytes.has_value());
  auto bytes2 = serialize_vdag(*built);
  VOXDAG_FUZZ_CHECK(bytes2.has_value() && *bytes2 == *bytes);  // deterministic
  auto parsed = parse_vdag(*bytes, "roundtrip");
  VOXDAG_FUZZ_CHECK(parsed.has_value());
  VOXDAG_FUZZ_CHECK(parsed->color_payload == built->color_payload);
  auto scene = Scene::from_contents(std::move(*parsed));
  VOXDAG_FUZZ_CHECK(scene.has_value());
  const Dag& dag = scene->dag();
  VOXDAG_FUZZ_CHECK(dag.levels() == levels);
  VOXDAG_FUZZ_CHECK(dag.voxel_count() == voxels.size());

  // Geometry: the traversal gives back exactly the input codes; point queries agree.
  std::vector<std::uint64_t> codes;
  dag.for_each_voxel([&](std::uint64_t code, std::uint64_t) { codes.push_back(code); });
  VOXDAG_FUZZ_CHECK(codes == voxels.codes);
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    const auto [x, y, z] = morton_decode3(voxels.codes[i]);
    const auto slot = dag.voxel_index(x, y, z);
    VOXDAG_FUZZ_CHECK(slot.has_value());
    if (!bs.mips) VOXDAG_FUZZ_CHECK(*slot == i);
    const auto color = scene->color(x, y, z);
    VOXDAG_FUZZ_CHECK(color.has_value());
    if (exact) VOXDAG_FUZZ_CHECK(*color == voxels.colors[i]);
  }
  // A few empty cells stay empty.
  for (std::uint32_t q = 0; q <= mask; q += 1 + mask / 7) {
    const std::uint64_t code = morton_encode3(q, mask - q, q);
    const bool present = std::binary_search(voxels.codes.begin(), voxels.codes.end(), code);
    VOXDAG_FUZZ_CHECK(dag.contains(q, mask - q, q) == present);
  }
  // Colors: the whole decoded stream equals the stream built from the voxels (exact codecs).
  VOXDAG_FUZZ_CHECK(scene->colors().size() == dag.slot_count());
  if (exact) VOXDAG_FUZZ_CHECK(scene->decoded_colors() == build_color_stream(voxels, bs.mips));
  return 0;
}
