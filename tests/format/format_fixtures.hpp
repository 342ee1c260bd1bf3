// Test fixtures for the .vdag format: fixed voxel sets, hand-made DAGs, contents builders, and a
// minimal container assembler for files the writer would never produce.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>
#include <memory>

#include "dag/packed_walk.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/dag.hpp"
#include "voxdag/format.hpp"
#include "voxdag/packed_dag.hpp"
#include "voxdag/voxels.hpp"

namespace voxdag::test {

inline bool regenerate_golden() {
  const char* v = std::getenv("VOXDAG_REGENERATE_GOLDEN");
  return v != nullptr && std::string_view(v) == "1";
}

// Little-endian field access in a byte buffer.
inline std::uint64_t get_u64(const std::vector<std::uint8_t>& b, std::size_t at) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = v << 8 | b.at(at + i);
  return v;
}
inline std::uint32_t get_u32(const std::vector<std::uint8_t>& b, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = v << 8 | b.at(at + i);
  return v;
}
inline void put_u64(std::vector<std::uint8_t>& b, std::size_t at, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) b.at(at + i) = static_cast<std::uint8_t>(v >> (8 * i));
}
inline void put_u32(std::vector<std::uint8_t>& b, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.at(at + i) = static_cast<std::uint8_t>(v >> (8 * i));
}

// Offset of the section-table entry with tag `tag` (header 40 bytes, entries 32 bytes).
inline std::size_t entry_offset(const std::vector<std::uint8_t>& file, std::string_view tag) {
  const std::uint32_t n = get_u32(file, 16);
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::size_t e = 40 + 32 * std::size_t{i};
    if (std::memcmp(file.data() + e, tag.data(), 4) == 0) return e;
  }
  ADD_FAILURE() << "no section " << tag;
  return 0;
}
inline std::size_t section_offset(const std::vector<std::uint8_t>& f, std::string_view tag) {
  return static_cast<std::size_t>(get_u64(f, entry_offset(f, tag) + 8));
}
inline std::size_t section_size(const std::vector<std::uint8_t>& f, std::string_view tag) {
  return static_cast<std::size_t>(get_u64(f, entry_offset(f, tag) + 16));
}

// One section for assemble_container().
struct RawSection {
  std::string tag;  // 4 bytes
  std::uint32_t flags = 0;
  std::vector<std::uint8_t> bytes;
};

// Lays out a v1 container (header, table, 8-aligned zero-padded sections, checksums) from raw
// sections, independently of the library's writer.
inline std::vector<std::uint8_t> assemble_container(const std::vector<RawSection>& sections) {
  const std::size_t table_end = 40 + 32 * sections.size();
  std::size_t pos = table_end;
  std::vector<std::size_t> offsets;
  for (const auto& s : sections) {
    offsets.push_back(pos);
    pos = (pos + s.bytes.size() + 7) / 8 * 8;
  }
  std::vector<std::uint8_t> out(pos, 0);
  const std::uint8_t magic[8] = {'V', 'D', 'A', 'G', '\r', '\n', 0x1a, '\n'};
  std::memcpy(out.data(), magic, 8);
  put_u32(out, 8, 1);
  put_u32(out, 16, static_cast<std::uint32_t>(sections.size()));
  put_u64(out, 24, out.size());
  for (std::size_t i = 0; i < sections.size(); ++i) {
    const std::size_t e = 40 + 32 * i;
    std::memcpy(out.data() + e, sections[i].tag.data(), 4);
    put_u32(out, e + 4, sections[i].flags);
    put_u64(out, e + 8, offsets[i]);
    put_u64(out, e + 16, sections[i].bytes.size());
    std::copy(sections[i].bytes.begin(), sections[i].bytes.end(), out.begin() + offsets[i]);
  }
  EXPECT_TRUE(reseal_vdag_checksums(out).has_value());
  return out;
}

// The sections of a file as RawSections (for reassembly with changes).
inline std::vector<RawSection> split_container(const std::vector<std::uint8_t>& file) {
  std::vector<RawSection> out;
  const std::uint32_t n = get_u32(file, 16);
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::size_t e = 40 + 32 * std::size_t{i};
    RawSection s;
    s.tag.assign(reinterpret_cast<const char*>(file.data() + e), 4);
    s.flags = get_u32(file, e + 4);
    const auto off = static_cast<std::size_t>(get_u64(file, e + 8));
    const auto size = static_cast<std::size_t>(get_u64(file, e + 16));
    s.bytes.assign(file.begin() + off, file.begin() + off + size);
    out.push_back(std::move(s));
  }
  return out;
}

// The DAG of a completely full 2^L grid, laid out by hand: one node per level, all eight children
// pointing at the single node below. Exercises escaped counts (counts variant, v >= 0xFFFFFF from
// L = 8) and wide prefixes (prefix variant, v > 2^32 from L = 11) with a tiny DAG. Escaped counts
// are indexed in word order.
inline DagParts full_cube_parts(std::uint32_t L, IndexVariant index, bool mips) {
  DagParts p;
  p.levels = L;
  p.index = index;
  p.mips = mips;
  p.level_nodes.assign(L - 1, 1);
  p.level_starts.assign(L - 2, 0);
  p.bricks = {~std::uint64_t{0}};
  const std::uint64_t mip = mips ? 1 : 0;
  std::vector<std::uint64_t> v(L - 1);
  v[L - 2] = mips ? 1 + 8 + 64 : 64;
  for (int d = static_cast<int>(L) - 3; d >= 0; --d) v[d] = mip + 8 * v[d + 1];
  const bool prefix = index == IndexVariant::kPrefix;
  auto node_words = [&](std::uint32_t d) -> std::uint64_t {
    if (prefix) return 1 + 8 * (v[d] > 0xFFFFFFFFull ? 3 : 2);
    return 1 + (v[d] >= kCountEscape ? 1 : 0) + 8;
  };
  std::uint64_t pos = 0;
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    p.level_starts[d] = pos;
    pos += node_words(d);
  }
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    const std::uint32_t ptr = d + 3 == L ? 0 : static_cast<std::uint32_t>(p.level_starts[d + 1]);
    if (prefix) {
      const bool wide = v[d] > 0xFFFFFFFFull;
      p.words.push_back(0xFFu | (wide ? 1u << 8 : 0u));
      for (std::uint64_t j = 0; j < 8; ++j) {
        const std::uint64_t pre = j * v[d + 1];
        p.words.push_back(ptr);
        p.words.push_back(static_cast<std::uint32_t>(pre));
        if (wide) p.words.push_back(static_cast<std::uint32_t>(pre >> 32));
      }
    } else {
      if (v[d] >= kCountEscape) {
        p.words.push_back(0xFFu | kCountEscape << 8);
        p.words.push_back(static_cast<std::uint32_t>(p.big_counts.size()));
        p.big_counts.push_back(v[d]);
      } else {
        p.words.push_back(0xFFu | static_cast<std::uint32_t>(v[d]) << 8);
      }
      for (int j = 0; j < 8; ++j) p.words.push_back(ptr);
    }
  }
  p.voxel_count = std::uint64_t{1} << (3 * L);
  p.slot_count = v[0];
  return p;
}

// Packs a color stream as the raw codec does: r g b per color.
inline std::vector<std::uint8_t> pack_rgb(const std::vector<Rgb8>& colors) {
  std::vector<std::uint8_t> out;
  out.reserve(colors.size() * 3);
  for (const Rgb8& c : colors) {
    out.push_back(c.r);
    out.push_back(c.g);
    out.push_back(c.b);
  }
  return out;
}

// Contents for a normalized voxel set: Dag::build, the color stream packed as "raw".
inline VdagContents contents_from_voxels(const VoxelSet& voxels, IndexVariant index, bool mips,
                                         std::string metadata = "{}") {
  DagBuildSettings s;
  s.index = index;
  s.mips = mips;
  s.threads = 1;
  auto dag = Dag::build(voxels, s);
  EXPECT_TRUE(dag.has_value()) << (dag ? "" : dag.error().to_string());
  VdagContents c;
  if (!dag) return c;
  c.dag = std::move(*dag);
  c.codec = "raw";
  c.color_count = c.dag.slot_count();
  c.color_payload = pack_rgb(build_color_stream(voxels, mips));
  c.metadata_json = std::move(metadata);
  return c;
}

// Contents around hand-made parts, with a 3-byte solid-color payload (the format does not look
// into payloads, so huge full-cube DAGs stay tiny).
inline VdagContents contents_from_parts(DagParts parts) {
  VdagContents c;
  auto dag = Dag::from_parts(std::move(parts));
  EXPECT_TRUE(dag.has_value()) << (dag ? "" : dag.error().to_string());
  if (!dag) return c;
  c.dag = std::move(*dag);
  c.codec = "test-solid";
  c.color_count = c.dag.slot_count();
  c.color_payload = {0x80, 0x40, 0x20};
  c.metadata_json = R"({"fixture":"full cube"})";
  return c;
}

// Fixed voxel sets used by the golden files. Never change them: the golden files are kept.
// A 4^3 grid (one brick) with six voxels.
inline VoxelSet fixture_one_brick() {
  VoxelSet v;
  v.levels = 2;
  v.add(0, 0, 0, {255, 0, 0});
  v.add(1, 0, 0, {0, 255, 0});
  v.add(0, 1, 0, {0, 0, 255});
  v.add(3, 3, 3, {255, 255, 255});
  v.add(2, 1, 3, {10, 20, 30});
  v.add(1, 2, 1, {200, 100, 50});
  EXPECT_TRUE(v.normalize(DuplicateRule::kLast).has_value());
  return v;
}

// A spherical shell of radius 6.5 in a 16^3 grid, colored by position.
inline VoxelSet fixture_sphere16() {
  VoxelSet v;
  v.levels = 4;
  for (std::uint32_t z = 0; z < 16; ++z)
    for (std::uint32_t y = 0; y < 16; ++y)
      for (std::uint32_t x = 0; x < 16; ++x) {
        const double dx = x - 7.5, dy = y - 7.5, dz = z - 7.5;
        const double r2 = dx * dx + dy * dy + dz * dz;
        if (r2 >= 5.5 * 5.5 && r2 <= 7.0 * 7.0)
          v.add(x, y, z,
                {static_cast<std::uint8_t>(x * 16), static_cast<std::uint8_t>(y * 16),
                 static_cast<std::uint8_t>(z * 16)});
      }
  EXPECT_TRUE(v.normalize(DuplicateRule::kLast).has_value());
  return v;
}

// A 2x2 checkerboard slab (two voxels thick) in a 64^3 grid (levels 6): lots of sharing.
inline VoxelSet fixture_checker64() {
  VoxelSet v;
  v.levels = 6;
  for (std::uint32_t z = 30; z < 32; ++z)
    for (std::uint32_t y = 0; y < 64; ++y)
      for (std::uint32_t x = 0; x < 48; ++x)
        if (((x >> 1) + (y >> 1)) % 2 == 0)
          v.add(x, y, z,
                {static_cast<std::uint8_t>(((x >> 3) & 1) * 255), 128,
                 static_cast<std::uint8_t>(((y >> 4) & 1) * 255)});
  EXPECT_TRUE(v.normalize(DuplicateRule::kLast).has_value());
  return v;
}

// An empty 8^3 grid.
inline VoxelSet fixture_empty8() {
  VoxelSet v;
  v.levels = 3;
  return v;
}

// The first padding bit between two nodes of a packed DAG's stream (a node whose end is not on
// its level's alignment, followed by another node), or ~0 when there is none. O(nodes).
inline std::uint64_t first_padding_bit(const PackedDagParts& p) {
  for (std::uint32_t d = 1; d + 2 < p.levels; ++d) {
    std::uint64_t prev_end = 0, pad = ~std::uint64_t{0};
    packed_detail::walk_level(
        p, d, packed_detail::level_end(p, d), [&](const packed_detail::WalkNode& w) {
          if (prev_end != 0 && prev_end < w.pos) {
            pad = prev_end;
            return false;
          }
          std::uint64_t end = w.pos + 8 + p.tag_bits[d] * w.children + w.count_field;
          for (std::uint32_t j = 0; j < w.children; ++j)
            end += packed_detail::ref_size(p.ref_formats[d][w.format[j]]);
          prev_end = end;
          return true;
        });
    if (pad != ~std::uint64_t{0}) return pad;
  }
  return ~std::uint64_t{0};
}

// The golden files of format v1: file name, contents.
struct GoldenCase {
  std::string file;
  VoxelSet voxels;  // empty for hand-made DAGs
  VdagContents contents;
};

// A DAG variant golden: the fixture's counts DAG and its variant built with `s`.
inline GoldenCase variant_case(std::string file, VoxelSet v, bool mips,
                               const PackedDagSettings& s) {
  const std::string meta = R"({"fixture":")" + file + R"(","dag":")" +
                           (s.mirrors ? "ssvdag" : "psvdag") + R"(","mips":)" +
                           (mips ? "true" : "false") + "}";
  VdagContents c = contents_from_voxels(v, IndexVariant::kCounts, mips, meta);
  auto packed = PackedDag::from_dag(c.dag, s);
  EXPECT_TRUE(packed.has_value());
  if (packed) c.variant = std::make_shared<const PackedDag>(std::move(*packed));
  return {std::move(file), std::move(v), std::move(c)};
}

// DVAR version 1 goldens (one reference format per level, counts without a base: the layout
// the settings {frequency = false, count_base = false, node_align = 0} still build), version
// 2 goldens (the frequency layout with nodes back to back: node_align = 0) and version 3
// goldens (node alignment chosen among a <= 3: max_node_align = kMaxNodeAlignV3). The writer now
// writes version 4, so these are kept to be read, not re-serialized: they must load, hold the
// fixture's voxels and decode to the same node stream.
inline std::vector<GoldenCase> legacy_variant_cases() {
  const PackedDagSettings v1{.mirrors = true,
                             .frequency = false,
                             .count_base = false,
                             .derived_counts = false,
                             .short_counts = false,
                             .node_align = 0};
  PackedDagSettings v1p = v1;
  v1p.mirrors = false;
  std::vector<GoldenCase> out;
  out.push_back(variant_case("sphere16_ssvdag.vdag", fixture_sphere16(), false, v1));
  out.push_back(variant_case("checker64_ssvdag_mips.vdag", fixture_checker64(), true, v1));
  out.push_back(variant_case("sphere16_psvdag_mips.vdag", fixture_sphere16(), true, v1p));
  out.push_back(variant_case(
      "sphere16_ssvdag_dvar2.vdag", fixture_sphere16(), false,
      {.mirrors = true, .short_counts = false, .node_align = 0, .sibling_order = false}));
  out.push_back(variant_case(
      "checker64_ssvdag_mips_dvar2.vdag", fixture_checker64(), true,
      {.mirrors = true, .short_counts = false, .node_align = 0, .sibling_order = false}));
  out.push_back(variant_case(
      "sphere16_psvdag_mips_dvar2.vdag", fixture_sphere16(), true,
      {.mirrors = false, .short_counts = false, .node_align = 0, .sibling_order = false}));
  const PackedDagSettings v3{.mirrors = true,
                             .short_counts = false,
                             .max_node_align = kMaxNodeAlignV3,
                             .sibling_order = false};
  PackedDagSettings v3p = v3;
  v3p.mirrors = false;
  out.push_back(variant_case("sphere16_ssvdag_dvar3.vdag", fixture_sphere16(), false, v3));
  out.push_back(variant_case("checker64_ssvdag_mips_dvar3.vdag", fixture_checker64(), true, v3));
  out.push_back(variant_case("sphere16_psvdag_mips_dvar3.vdag", fixture_sphere16(), true, v3p));
  out.push_back(variant_case(
      "checker64_ssvdag_align8_dvar3.vdag", fixture_checker64(), false,
      {.mirrors = true, .short_counts = false, .node_align = 3, .sibling_order = false}));
  return out;
}

inline std::vector<GoldenCase> golden_cases() {
  std::vector<GoldenCase> out;
  auto add = [&](std::string file, VoxelSet v, IndexVariant index, bool mips) {
    const std::string meta = R"({"fixture":")" + file + R"(","index":")" +
                             std::string(index_variant_name(index)) + R"(","mips":)" +
                             (mips ? "true" : "false") + "}";
    VdagContents c = contents_from_voxels(v, index, mips, meta);
    out.push_back({std::move(file), std::move(v), std::move(c)});
  };
  add("one_brick_counts.vdag", fixture_one_brick(), IndexVariant::kCounts, false);
  add("sphere16_counts.vdag", fixture_sphere16(), IndexVariant::kCounts, false);
  add("sphere16_prefix_mips.vdag", fixture_sphere16(), IndexVariant::kPrefix, true);
  add("checker64_counts_mips.vdag", fixture_checker64(), IndexVariant::kCounts, true);
  add("checker64_prefix.vdag", fixture_checker64(), IndexVariant::kPrefix, false);
  add("empty8_counts.vdag", fixture_empty8(), IndexVariant::kCounts, false);
  out.push_back({"full256_counts_escaped.vdag", VoxelSet{},
                 contents_from_parts(full_cube_parts(8, IndexVariant::kCounts, false))});
  out.push_back({"full2048_prefix_wide.vdag", VoxelSet{},
                 contents_from_parts(full_cube_parts(11, IndexVariant::kPrefix, false))});
  // DAG variant files (section DVAR version 4, issue 15): the same fixtures stored as ssvdag /
  // psvdag in the frequency layout with chosen node alignments (a <= 5) and short counts where
  // they save bits, and one with every level aligned to 32 bits (padding between nodes,
  // alignments beyond version 3's); these four with every node in frequency order (the builder
  // until geom6), the `_sib` ones with the builder's default, the nodes referenced once in
  // sibling order (PackedDagSettings::sibling_order): the same format, another node order.
  auto add_variant = [&](std::string file, VoxelSet v, bool mips, PackedDagSettings s) {
    out.push_back(variant_case(std::move(file), std::move(v), mips, s));
  };
  add_variant("sphere16_ssvdag_dvar4.vdag", fixture_sphere16(), false,
              {.mirrors = true, .sibling_order = false});
  add_variant("checker64_ssvdag_mips_dvar4.vdag", fixture_checker64(), true,
              {.mirrors = true, .sibling_order = false});
  add_variant("sphere16_psvdag_mips_dvar4.vdag", fixture_sphere16(), true,
              {.mirrors = false, .sibling_order = false});
  add_variant("checker64_ssvdag_align32_dvar4.vdag", fixture_checker64(), false,
              {.mirrors = true, .node_align = 5, .sibling_order = false});
  add_variant("sphere16_ssvdag_sib_dvar4.vdag", fixture_sphere16(), false, {.mirrors = true});
  add_variant("checker64_ssvdag_mips_sib_dvar4.vdag", fixture_checker64(), true, {.mirrors = true});
  return out;
}

}  // namespace voxdag::test
