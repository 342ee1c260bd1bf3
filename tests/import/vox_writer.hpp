// Test helper: builds MagicaVoxel .vox byte buffers chunk by chunk, and a slow reference of the
// placement rules (docs/import.md) to check the reader against.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include "voxdag/srgb.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/voxels.hpp"

namespace voxdag::test {

using Bytes = std::vector<std::uint8_t>;
using Dict = std::vector<std::pair<std::string, std::string>>;

inline void put_i32(Bytes& b, std::int32_t v) {
  const auto u = static_cast<std::uint32_t>(v);
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(u >> (8 * i)));
}
inline void put_str(Bytes& b, std::string_view s) {
  put_i32(b, static_cast<std::int32_t>(s.size()));
  b.insert(b.end(), s.begin(), s.end());
}
inline void put_dict(Bytes& b, const Dict& d) {
  put_i32(b, static_cast<std::int32_t>(d.size()));
  for (const auto& [k, v] : d) {
    put_str(b, k);
    put_str(b, v);
  }
}
inline void append(Bytes& a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
}

inline Bytes chunk(std::string_view id, const Bytes& content, const Bytes& children = {}) {
  Bytes b(id.begin(), id.end());
  put_i32(b, static_cast<std::int32_t>(content.size()));
  put_i32(b, static_cast<std::int32_t>(children.size()));
  append(b, content);
  append(b, children);
  return b;
}

struct VoxModel {
  std::int32_t size[3] = {1, 1, 1};
  std::vector<std::array<std::uint8_t, 4>> voxels;  // x, y, z, color index
};

inline Bytes model_chunks(const VoxModel& m) {
  Bytes size;
  for (int k = 0; k < 3; ++k) put_i32(size, m.size[k]);
  Bytes xyzi;
  put_i32(xyzi, static_cast<std::int32_t>(m.voxels.size()));
  for (const auto& v : m.voxels) xyzi.insert(xyzi.end(), v.begin(), v.end());
  Bytes out = chunk("SIZE", size);
  append(out, chunk("XYZI", xyzi));
  return out;
}

// RGBA chunk for a palette indexed by color index (entry i of the chunk is index i + 1).
inline Bytes rgba_chunk(const std::array<Rgb8, 256>& by_index) {
  Bytes c;
  for (int i = 0; i < 256; ++i) {
    const Rgb8 col = by_index[static_cast<std::size_t>((i + 1) % 256)];
    c.insert(c.end(), {col.r, col.g, col.b, 255});
  }
  return chunk("RGBA", c);
}

inline Bytes ntrn(std::int32_t id, std::int32_t child, std::int32_t layer, const Dict& frame,
                  const Dict& attrs = {}) {
  Bytes c;
  put_i32(c, id);
  put_dict(c, attrs);
  put_i32(c, child);
  put_i32(c, -1);
  put_i32(c, layer);
  put_i32(c, 1);
  put_dict(c, frame);
  return chunk("nTRN", c);
}
inline Bytes ngrp(std::int32_t id, const std::vector<std::int32_t>& children) {
  Bytes c;
  put_i32(c, id);
  put_dict(c, {});
  put_i32(c, static_cast<std::int32_t>(children.size()));
  for (auto ch : children) put_i32(c, ch);
  return chunk("nGRP", c);
}
inline Bytes nshp(std::int32_t id, std::int32_t model) {
  Bytes c;
  put_i32(c, id);
  put_dict(c, {});
  put_i32(c, 1);
  put_i32(c, model);
  put_dict(c, {});
  return chunk("nSHP", c);
}
inline Bytes layr(std::int32_t id, bool hidden) {
  Bytes c;
  put_i32(c, id);
  put_dict(c, hidden ? Dict{{"_hidden", "1"}} : Dict{});
  put_i32(c, -1);
  return chunk("LAYR", c);
}

// "VOX " + version + MAIN{children}.
inline Bytes vox_file(const Bytes& children, std::int32_t version = 150) {
  Bytes b{'V', 'O', 'X', ' '};
  put_i32(b, version);
  append(b, chunk("MAIN", {}, children));
  return b;
}

// The 48 valid rotation bytes (signed permutations).
inline std::vector<int> all_rotation_bytes() {
  std::vector<int> out;
  for (int c0 = 0; c0 < 3; ++c0) {
    for (int c1 = 0; c1 < 3; ++c1) {
      if (c0 == c1) continue;
      for (int s = 0; s < 8; ++s) out.push_back(c0 | c1 << 2 | s << 4);
    }
  }
  return out;
}

// Slow reference placement, in floating point as MagicaVoxel describes it: the model turns about
// the center of its cell floor(size / 2), so voxel v lands at T + floor(R * (v + 1/2 - size / 2))
// with R's row i holding +-1 in column c_i (centered = false: at v). Later placements win; the
// result is translated by the minimum over the placed SIZE boxes.
struct RefInstance {
  int model = 0;
  int rotation = 4;  // identity
  std::array<std::int64_t, 3> t{0, 0, 0};
  bool centered = true;
};

using VoxelMap = std::map<std::tuple<std::uint32_t, std::uint32_t, std::uint32_t>, Rgb8>;

inline std::array<std::int64_t, 3> ref_place(const RefInstance& in, const VoxModel& m,
                                             std::array<std::int64_t, 3> v) {
  if (!in.centered) return v;
  double local[3];
  for (int k = 0; k < 3; ++k) local[k] = double(v[k]) + 0.5 - std::floor(m.size[k] / 2.0);
  const int col[3] = {in.rotation & 3, (in.rotation >> 2) & 3,
                      3 - (in.rotation & 3) - ((in.rotation >> 2) & 3)};
  std::array<std::int64_t, 3> out{};
  for (int i = 0; i < 3; ++i) {
    const double sign = (in.rotation >> (4 + i)) & 1 ? -1.0 : 1.0;
    out[i] = static_cast<std::int64_t>(std::floor(sign * local[col[i]])) + in.t[i];
  }
  return out;
}

inline VoxelMap ref_scene(const std::vector<VoxModel>& models,
                          const std::vector<RefInstance>& instances,
                          const std::array<Rgb8, 256>& palette) {
  std::array<std::int64_t, 3> lo{INT64_MAX, INT64_MAX, INT64_MAX};
  for (const auto& in : instances) {
    const auto& m = models[static_cast<std::size_t>(in.model)];
    for (std::int64_t x = 0; x < m.size[0]; ++x)
      for (std::int64_t y = 0; y < m.size[1]; ++y)
        for (std::int64_t z = 0; z < m.size[2]; ++z) {
          const auto p = ref_place(in, m, {x, y, z});
          for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]);
        }
  }
  VoxelMap out;
  for (const auto& in : instances) {
    const auto& m = models[static_cast<std::size_t>(in.model)];
    for (const auto& v : m.voxels) {
      const auto p = ref_place(in, m, {v[0], v[1], v[2]});
      out[{static_cast<std::uint32_t>(p[0] - lo[0]), static_cast<std::uint32_t>(p[1] - lo[1]),
           static_cast<std::uint32_t>(p[2] - lo[2])}] = palette[v[3]];
    }
  }
  return out;
}

inline VoxelMap to_map(const VoxelSet& s) {
  VoxelMap out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Coord3 c = morton_decode3(s.codes[i]);
    out[{c.x, c.y, c.z}] = s.colors[i];
  }
  return out;
}

}  // namespace voxdag::test
