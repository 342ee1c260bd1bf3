// MagicaVoxel .vox reader (versions 150 and 200). Rules in docs/import.md.
//
// Layout: "VOX " magic, int32 version, then a MAIN chunk whose children are the model chunks
// (SIZE/XYZI pairs), the palette (RGBA), the scene graph (nTRN/nGRP/nSHP), layers (LAYR) and
// chunks we skip (PACK, MATL, MATT, rOBJ, rCAM, NOTE, IMAP, META, anything unknown). A chunk is
// id[4], int32 content size, int32 children size, content, children.
#include <algorithm>
#include <array>
#include <charconv>
#include <cstdint>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>

#include "core/bytes.hpp"
#include "import/import_util.hpp"
#include "import/vox_default_palette.hpp"
#include "voxdag/import.hpp"

namespace voxdag {
namespace {

using bytes::load_le;
using detail::chunk_id_string;

constexpr std::int32_t kMaxModelSide = 256;
constexpr int kMaxSceneDepth = 64;
// Node visits allowed while walking the scene graph; shared subgraphs are legal, so this bounds
// the expansion of a hostile graph (a chain of groups each listing its child twice).
constexpr std::uint64_t kMaxSceneVisits = 1u << 20;
// Model instances a scene may place (each costs about 100 bytes while reading).
constexpr std::size_t kMaxInstances = 1u << 18;

struct Model {
  std::int32_t size[3] = {0, 0, 0};
  std::size_t voxels_offset = 0;  // byte offset of the first (x, y, z, index) quadruple
  std::uint32_t count = 0;
};

// A signed permutation matrix (rows) and a translation: p' = r * p + t.
struct Xform {
  std::array<std::array<std::int8_t, 3>, 3> r{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  std::array<std::int64_t, 3> t{0, 0, 0};

  std::array<std::int64_t, 3> apply(const std::array<std::int64_t, 3>& p) const {
    std::array<std::int64_t, 3> out{};
    for (int i = 0; i < 3; ++i) out[i] = r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i];
    return out;
  }
  // this ∘ local: first local, then this.
  Xform then_local(const Xform& local) const {
    Xform out;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        out.r[i][j] = static_cast<std::int8_t>(r[i][0] * local.r[0][j] + r[i][1] * local.r[1][j] +
                                               r[i][2] * local.r[2][j]);
      }
      out.t[i] = r[i][0] * local.t[0] + r[i][1] * local.t[1] + r[i][2] * local.t[2] + t[i];
    }
    return out;
  }
};

enum class NodeKind : std::uint8_t { kTransform, kGroup, kShape };

struct Node {
  NodeKind kind = NodeKind::kTransform;
  std::int64_t offset = 0;  // byte offset of the node's chunk
  // Transform.
  Xform xform;
  std::int32_t child = -1;
  std::int32_t layer = -1;
  bool hidden = false;
  // Group.
  std::vector<std::int32_t> children;
  // Shape: the first model (later ones are animation frames).
  std::int32_t model = -1;
};

struct Instance {
  std::int32_t model = 0;
  Xform xform;
  bool centered = false;  // scene graph placement: v - floor(size / 2) before the transform
};

// Bounds-checked reader over one chunk's content.
class ContentReader {
 public:
  ContentReader(std::span<const std::uint8_t> file, std::size_t begin, std::size_t end,
                std::string_view chunk, std::string_view name)
      : file_(file), pos_(begin), end_(end), chunk_(chunk), name_(name) {}

  std::size_t pos() const { return pos_; }
  std::size_t remaining() const { return end_ - pos_; }

  Result<std::int32_t> i32() {
    if (remaining() < 4) return short_content(4);
    const std::int32_t v = load_le<std::int32_t>(file_.data() + pos_);
    pos_ += 4;
    return v;
  }

  Result<std::string_view> string() {
    const std::size_t at = pos_;
    auto n = i32();
    VOXDAG_RETURN_IF_ERROR(n);
    if (*n < 0 || static_cast<std::size_t>(*n) > remaining()) {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("{} string of {} bytes runs past the end of its chunk", chunk_, *n),
                  std::string(name_), static_cast<std::int64_t>(at));
    }
    std::string_view s(reinterpret_cast<const char*>(file_.data() + pos_),
                       static_cast<std::size_t>(*n));
    pos_ += static_cast<std::size_t>(*n);
    return s;
  }

  // Reads a DICT, calling `on_pair(key, value, offset)` for each pair.
  template <class F>
  Result<void> dict(F&& on_pair) {
    const std::size_t at = pos_;
    auto n = i32();
    VOXDAG_RETURN_IF_ERROR(n);
    // Each pair needs at least two 4-byte string sizes.
    if (*n < 0 || static_cast<std::uint64_t>(*n) > remaining() / 8) {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("{} dictionary of {} pairs does not fit its chunk", chunk_, *n),
                  std::string(name_), static_cast<std::int64_t>(at));
    }
    for (std::int32_t i = 0; i < *n; ++i) {
      const std::size_t pair_at = pos_;
      auto key = string();
      VOXDAG_RETURN_IF_ERROR(key);
      auto value = string();
      VOXDAG_RETURN_IF_ERROR(value);
      if (auto ok = on_pair(*key, *value, pair_at); !ok) return ok;
    }
    return {};
  }

 private:
  tl::unexpected<Error> short_content(std::size_t need) const {
    return fail(
        ErrorCode::kCorrupt,
        fmt::format("{} content ends {} bytes short of a field", chunk_, need - remaining()),
        std::string(name_), static_cast<std::int64_t>(pos_));
  }

  std::span<const std::uint8_t> file_;
  std::size_t pos_;
  std::size_t end_;
  std::string_view chunk_;
  std::string_view name_;
};

Result<std::int64_t> parse_int(std::string_view s) {
  std::int64_t v = 0;
  const char* b = s.data();
  const char* e = s.data() + s.size();
  if (b != e && *b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, v);
  if (ec != std::errc() || p != e || b == e) return fail(ErrorCode::kCorrupt, "");
  return v;
}

// "_t": three integers separated by spaces.
Result<std::array<std::int64_t, 3>> parse_translation(std::string_view s) {
  std::array<std::int64_t, 3> t{};
  std::size_t i = 0;
  for (int k = 0; k < 3; ++k) {
    while (i < s.size() && s[i] == ' ') ++i;
    std::size_t j = i;
    while (j < s.size() && s[j] != ' ') ++j;
    auto v = parse_int(s.substr(i, j - i));
    if (!v || *v < INT32_MIN || *v > INT32_MAX) return fail(ErrorCode::kCorrupt, "");
    t[k] = *v;
    i = j;
  }
  while (i < s.size() && s[i] == ' ') ++i;
  if (i != s.size()) return fail(ErrorCode::kCorrupt, "");
  return t;
}

// "_r": the rotation byte. Bits 0-1: column of the non-zero entry of row 0; bits 2-3: of row 1;
// row 2 takes the remaining column; bits 4, 5, 6: the rows' signs (1 = negative).
Result<Xform> parse_rotation(std::string_view s) {
  auto v = parse_int(s);
  if (!v || *v < 0 || *v > 127) return fail(ErrorCode::kCorrupt, "");
  const int bits = static_cast<int>(*v);
  const int c0 = bits & 3;
  const int c1 = (bits >> 2) & 3;
  if (c0 > 2 || c1 > 2 || c0 == c1) return fail(ErrorCode::kCorrupt, "");
  const int c2 = 3 - c0 - c1;
  Xform x;
  x.r = {};
  x.r[0][c0] = static_cast<std::int8_t>((bits >> 4) & 1 ? -1 : 1);
  x.r[1][c1] = static_cast<std::int8_t>((bits >> 5) & 1 ? -1 : 1);
  x.r[2][c2] = static_cast<std::int8_t>((bits >> 6) & 1 ? -1 : 1);
  return x;
}

class VoxParser {
 public:
  VoxParser(std::span<const std::uint8_t> bytes, std::string_view name,
            const ImportSettings& settings)
      : bytes_(bytes), name_(name), settings_(settings) {
    palette_ = detail::kVoxDefaultPalette;
  }

  Result<VoxelSet> run() {
    VOXDAG_RETURN_IF_ERROR(detail::check_resolution(settings_.resolution, name_));
    if (bytes_.size() < 8 || std::string_view(reinterpret_cast<const char*>(bytes_.data()), 4) !=
                                 std::string_view("VOX ", 4)) {
      return err(ErrorCode::kBadMagic, "not a MagicaVoxel file: missing 'VOX ' magic", 0);
    }
    const std::int32_t version = load_le<std::int32_t>(bytes_.data() + 4);
    if (version != 150 && version != 200) {
      return err(ErrorCode::kUnsupported,
                 fmt::format("unsupported .vox version {} (150 and 200 are read)", version), 4);
    }
    if (bytes_.size() < 20)
      return err(ErrorCode::kTruncated, "file ends inside the MAIN chunk header", 8);
    if (std::string_view(reinterpret_cast<const char*>(bytes_.data() + 8), 4) !=
        std::string_view("MAIN", 4)) {
      return err(
          ErrorCode::kCorrupt,
          fmt::format("first chunk is '{}', expected 'MAIN'", chunk_id_string(bytes_.data() + 8)),
          8);
    }
    const std::uint64_t main_content = load_le<std::uint32_t>(bytes_.data() + 12);
    const std::uint64_t main_children = load_le<std::uint32_t>(bytes_.data() + 16);
    if (20 + main_content + main_children > bytes_.size()) {
      return err(ErrorCode::kTruncated,
                 fmt::format("chunk 'MAIN' declares {} content and {} children bytes, past the end "
                             "of the file at byte {}",
                             main_content, main_children, bytes_.size()),
                 8);
    }
    const std::size_t begin = 20 + static_cast<std::size_t>(main_content);
    const std::size_t end = begin + static_cast<std::size_t>(main_children);
    VOXDAG_RETURN_IF_ERROR(read_chunks(begin, end));
    if (pending_size_) {
      return err(ErrorCode::kCorrupt, "SIZE chunk without a following XYZI", pending_size_offset_);
    }
    VOXDAG_RETURN_IF_ERROR(place_instances());
    return build();
  }

 private:
  tl::unexpected<Error> err(ErrorCode code, std::string message, std::int64_t offset) const {
    return fail(code, std::move(message), std::string(name_), offset);
  }

  Result<void> read_chunks(std::size_t begin, std::size_t end) {
    std::size_t pos = begin;
    while (pos < end) {
      if (end - pos < 12) {
        return err(
            ErrorCode::kTruncated,
            fmt::format("chunk header of 12 bytes runs past the end of its parent at byte {}", end),
            static_cast<std::int64_t>(pos));
      }
      const std::uint8_t* h = bytes_.data() + pos;
      const std::uint64_t content = load_le<std::uint32_t>(h + 4);
      const std::uint64_t children = load_le<std::uint32_t>(h + 8);
      const std::string id = chunk_id_string(h);
      if (content + children > end - pos - 12) {
        return err(ErrorCode::kTruncated,
                   fmt::format("chunk '{}' declares {} content and {} children bytes, past the end "
                               "of its parent at byte {}",
                               id, content, children, end),
                   static_cast<std::int64_t>(pos));
      }
      const std::size_t cbegin = pos + 12;
      const std::size_t cend = cbegin + static_cast<std::size_t>(content);
      if (auto ok = read_chunk(id, pos, cbegin, cend); !ok) return ok;
      pos = cend + static_cast<std::size_t>(children);  // children of non-MAIN chunks: skipped
    }
    return {};
  }

  Result<void> read_chunk(const std::string& id, std::size_t at, std::size_t begin,
                          std::size_t end) {
    ContentReader r(bytes_, begin, end, id, name_);
    const auto offset = static_cast<std::int64_t>(at);
    if (id == "SIZE") return read_size(r, offset);
    if (id == "XYZI") return read_xyzi(r, offset);
    if (id == "RGBA") return read_rgba(begin, end, offset);
    if (id == "nTRN") return read_transform(r, offset);
    if (id == "nGRP") return read_group(r, offset);
    if (id == "nSHP") return read_shape(r, offset);
    if (id == "LAYR") return read_layer(r, offset);
    return {};  // PACK, MATL, MATT, rOBJ, rCAM, NOTE, IMAP, META and unknown chunks
  }

  Result<void> read_size(ContentReader& r, std::int64_t offset) {
    if (pending_size_) {
      return err(ErrorCode::kCorrupt, "SIZE chunk follows a SIZE without XYZI", offset);
    }
    Model m;
    for (int k = 0; k < 3; ++k) {
      auto v = r.i32();
      VOXDAG_RETURN_IF_ERROR(v);
      m.size[k] = *v;
    }
    if (m.size[0] <= 0 || m.size[1] <= 0 || m.size[2] <= 0) {
      return err(ErrorCode::kCorrupt,
                 fmt::format("model size {}x{}x{} has a zero or negative side", m.size[0],
                             m.size[1], m.size[2]),
                 offset);
    }
    if (m.size[0] > kMaxModelSide || m.size[1] > kMaxModelSide || m.size[2] > kMaxModelSide) {
      return err(ErrorCode::kTooLarge,
                 fmt::format("model size {}x{}x{} exceeds {} per side", m.size[0], m.size[1],
                             m.size[2], kMaxModelSide),
                 offset);
    }
    pending_ = m;
    pending_size_ = true;
    pending_size_offset_ = offset;
    return {};
  }

  Result<void> read_xyzi(ContentReader& r, std::int64_t offset) {
    if (!pending_size_)
      return err(ErrorCode::kCorrupt, "XYZI chunk without a preceding SIZE", offset);
    pending_size_ = false;
    Model m = pending_;
    auto count = r.i32();
    VOXDAG_RETURN_IF_ERROR(count);
    const auto n = static_cast<std::uint32_t>(*count);
    if (n > r.remaining() / 4) {
      return err(
          ErrorCode::kCorrupt,
          fmt::format("XYZI declares {} voxels but its chunk holds {}", n, r.remaining() / 4),
          offset);
    }
    m.voxels_offset = r.pos();
    m.count = n;
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint8_t* v = bytes_.data() + m.voxels_offset + 4 * std::size_t(i);
      const auto voxel_at = static_cast<std::int64_t>(m.voxels_offset + 4 * std::size_t(i));
      if (v[0] >= m.size[0] || v[1] >= m.size[1] || v[2] >= m.size[2]) {
        return err(ErrorCode::kCorrupt,
                   fmt::format("voxel ({}, {}, {}) outside its model size {}x{}x{}", v[0], v[1],
                               v[2], m.size[0], m.size[1], m.size[2]),
                   voxel_at);
      }
      if (v[3] == 0) {
        return err(ErrorCode::kCorrupt,
                   fmt::format("voxel ({}, {}, {}) uses palette index 0", v[0], v[1], v[2]),
                   voxel_at);
      }
    }
    models_.push_back(m);
    return {};
  }

  Result<void> read_rgba(std::size_t begin, std::size_t end, std::int64_t offset) {
    if (end - begin < 1024) {
      return err(ErrorCode::kCorrupt,
                 fmt::format("RGBA chunk holds {} bytes, expected 1024", end - begin), offset);
    }
    // Entry i is the color of index i + 1; the last entry has no index.
    for (std::size_t i = 0; i + 1 < 256; ++i) {
      const std::uint8_t* c = bytes_.data() + begin + 4 * i;
      palette_[i + 1] = Rgb8{c[0], c[1], c[2]};
    }
    return {};
  }

  Result<void> add_node(std::int32_t id, Node node) {
    if (node_index_.count(id)) {
      return err(ErrorCode::kCorrupt, fmt::format("scene graph node id {} defined twice", id),
                 node.offset);
    }
    node_index_.emplace(id, nodes_.size());
    nodes_.push_back(std::move(node));
    return {};
  }

  Result<void> read_transform(ContentReader& r, std::int64_t offset) {
    Node node;
    node.kind = NodeKind::kTransform;
    node.offset = offset;
    auto id = r.i32();
    VOXDAG_RETURN_IF_ERROR(id);
    auto attrs = r.dict([&](std::string_view k, std::string_view v, std::size_t) -> Result<void> {
      if (k == "_hidden") node.hidden = v == "1";
      return {};
    });
    if (!attrs) return attrs;
    auto child = r.i32();
    VOXDAG_RETURN_IF_ERROR(child);
    auto reserved = r.i32();
    VOXDAG_RETURN_IF_ERROR(reserved);
    auto layer = r.i32();
    VOXDAG_RETURN_IF_ERROR(layer);
    auto frames = r.i32();
    VOXDAG_RETURN_IF_ERROR(frames);
    node.child = *child;
    node.layer = *layer;
    if (*frames > 0) {  // frame 0 only; later frames are animation
      Xform rot;
      std::array<std::int64_t, 3> t{0, 0, 0};
      auto frame =
          r.dict([&](std::string_view k, std::string_view v, std::size_t at) -> Result<void> {
            if (k == "_r") {
              auto x = parse_rotation(v);
              if (!x) {
                return err(ErrorCode::kCorrupt,
                           fmt::format("nTRN node {}: invalid rotation '{}'", *id, v),
                           static_cast<std::int64_t>(at));
              }
              rot = *x;
            } else if (k == "_t") {
              auto x = parse_translation(v);
              if (!x) {
                return err(ErrorCode::kCorrupt,
                           fmt::format("nTRN node {}: invalid translation '{}'", *id, v),
                           static_cast<std::int64_t>(at));
              }
              t = *x;
            }
            return {};
          });
      if (!frame) return frame;
      node.xform = rot;
      node.xform.t = t;
    }
    return add_node(*id, std::move(node));
  }

  Result<void> read_group(ContentReader& r, std::int64_t offset) {
    Node node;
    node.kind = NodeKind::kGroup;
    node.offset = offset;
    auto id = r.i32();
    VOXDAG_RETURN_IF_ERROR(id);
    auto attrs =
        r.dict([](std::string_view, std::string_view, std::size_t) -> Result<void> { return {}; });
    if (!attrs) return attrs;
    auto n = r.i32();
    VOXDAG_RETURN_IF_ERROR(n);
    if (*n < 0 || static_cast<std::uint64_t>(*n) > r.remaining() / 4) {
      return err(
          ErrorCode::kCorrupt,
          fmt::format("nGRP node {} declares {} children, more than its chunk holds", *id, *n),
          offset);
    }
    node.children.reserve(static_cast<std::size_t>(*n));
    for (std::int32_t i = 0; i < *n; ++i) node.children.push_back(*r.i32());
    return add_node(*id, std::move(node));
  }

  Result<void> read_shape(ContentReader& r, std::int64_t offset) {
    Node node;
    node.kind = NodeKind::kShape;
    node.offset = offset;
    auto id = r.i32();
    VOXDAG_RETURN_IF_ERROR(id);
    auto attrs =
        r.dict([](std::string_view, std::string_view, std::size_t) -> Result<void> { return {}; });
    if (!attrs) return attrs;
    auto n = r.i32();
    VOXDAG_RETURN_IF_ERROR(n);
    if (*n < 0) {
      return err(ErrorCode::kCorrupt, fmt::format("nSHP node {} declares {} models", *id, *n),
                 offset);
    }
    if (*n > 0) {
      auto model = r.i32();
      VOXDAG_RETURN_IF_ERROR(model);
      node.model = *model;
      if (node.model < 0) {
        return err(ErrorCode::kCorrupt,
                   fmt::format("nSHP node {} references unknown model id {}", *id, node.model),
                   offset);
      }
    }
    return add_node(*id, std::move(node));
  }

  Result<void> read_layer(ContentReader& r, std::int64_t) {
    auto id = r.i32();
    VOXDAG_RETURN_IF_ERROR(id);
    bool hidden = false;
    auto attrs = r.dict([&](std::string_view k, std::string_view v, std::size_t) -> Result<void> {
      if (k == "_hidden") hidden = v == "1";
      return {};
    });
    if (!attrs) return attrs;
    hidden_layers_[*id] = hidden;
    return {};
  }

  bool layer_hidden(std::int32_t layer) const {
    auto it = hidden_layers_.find(layer);
    return it != hidden_layers_.end() && it->second;
  }

  Result<void> place_instances() {
    if (nodes_.empty()) {
      // No scene graph: every model at the origin, in file order.
      for (std::size_t i = 0; i < models_.size(); ++i) {
        instances_.push_back(Instance{static_cast<std::int32_t>(i), Xform{}, false});
      }
      return {};
    }
    if (!node_index_.count(0)) {
      return err(ErrorCode::kCorrupt, "scene graph has no root node 0", nodes_.front().offset);
    }
    on_path_.assign(nodes_.size(), false);
    return walk(0, Xform{}, 1, nodes_.front().offset);
  }

  Result<void> walk(std::int32_t id, const Xform& parent, int depth, std::int64_t from) {
    auto it = node_index_.find(id);
    if (it == node_index_.end()) {
      return err(ErrorCode::kCorrupt, fmt::format("scene graph references unknown node id {}", id),
                 from);
    }
    const std::size_t index = it->second;
    const Node& node = nodes_[index];
    if (depth > kMaxSceneDepth) {
      return err(ErrorCode::kCorrupt,
                 fmt::format("scene graph deeper than {} levels at node {}", kMaxSceneDepth, id),
                 node.offset);
    }
    if (on_path_[index]) {
      return err(ErrorCode::kCorrupt, fmt::format("scene graph cycle through node {}", id),
                 node.offset);
    }
    if (++visits_ > kMaxSceneVisits) {
      return err(ErrorCode::kTooLarge,
                 fmt::format("scene graph expands to more than {} node visits", kMaxSceneVisits),
                 node.offset);
    }
    on_path_[index] = true;
    Result<void> ok;
    switch (node.kind) {
      case NodeKind::kTransform:
        if (!node.hidden && !layer_hidden(node.layer)) {
          ok = walk(node.child, parent.then_local(node.xform), depth + 1, node.offset);
        }
        break;
      case NodeKind::kGroup:
        for (std::int32_t c : node.children) {
          ok = walk(c, parent, depth + 1, node.offset);
          if (!ok) break;
        }
        break;
      case NodeKind::kShape:
        if (node.model >= 0) {
          if (static_cast<std::size_t>(node.model) >= models_.size()) {
            ok = err(ErrorCode::kCorrupt,
                     fmt::format("nSHP node {} references unknown model id {} ({} models)", id,
                                 node.model, models_.size()),
                     node.offset);
          } else if (instances_.size() == kMaxInstances) {
            ok = err(ErrorCode::kTooLarge,
                     fmt::format("scene graph places more than {} model instances", kMaxInstances),
                     node.offset);
          } else {
            instances_.push_back(Instance{node.model, parent, true});
          }
        }
        break;
    }
    on_path_[index] = false;
    return ok;
  }

  // Scene graph placement: MagicaVoxel turns a model about the center of its cell floor(size/2),
  // world = T + floor(R * (v + 1/2 - floor(size/2))); in integers, T + R * (v - floor(size/2))
  // minus one on every axis whose row of R is negative.
  std::array<std::int64_t, 3> place(const Instance& inst, const Model& m,
                                    std::array<std::int64_t, 3> v) const {
    if (!inst.centered) return inst.xform.apply(v);
    for (int k = 0; k < 3; ++k) v[k] -= m.size[k] / 2;
    auto out = inst.xform.apply(v);
    for (int i = 0; i < 3; ++i) {
      if (inst.xform.r[i][0] + inst.xform.r[i][1] + inst.xform.r[i][2] < 0) out[i] -= 1;
    }
    return out;
  }

  Result<VoxelSet> build() {
    // Bounds over the instances' SIZE boxes (a signed permutation maps box corners to corners).
    std::array<std::int64_t, 3> lo{INT64_MAX, INT64_MAX, INT64_MAX};
    std::array<std::int64_t, 3> hi{INT64_MIN, INT64_MIN, INT64_MIN};
    std::uint64_t total = 0;
    for (const Instance& inst : instances_) {
      const Model& m = models_[static_cast<std::size_t>(inst.model)];
      for (int c = 0; c < 8; ++c) {
        const std::array<std::int64_t, 3> corner{
            (c & 1) ? m.size[0] - 1 : 0, (c & 2) ? m.size[1] - 1 : 0, (c & 4) ? m.size[2] - 1 : 0};
        const auto p = place(inst, m, corner);
        for (int k = 0; k < 3; ++k) {
          lo[k] = std::min(lo[k], p[k]);
          hi[k] = std::max(hi[k], p[k]);
        }
      }
      total += m.count;
    }
    VoxelSet out;
    if (instances_.empty()) {
      auto levels = detail::grid_levels(1, settings_.resolution, name_);
      VOXDAG_RETURN_IF_ERROR(levels);
      out.levels = *levels;
      return out;
    }
    std::int64_t extent = 0;
    for (int k = 0; k < 3; ++k) extent = std::max(extent, hi[k] - lo[k] + 1);
    if (extent > (std::int64_t{1} << kMaxLevels)) {
      return err(ErrorCode::kTooLarge,
                 fmt::format("scene extent {} exceeds the largest grid 2^{}", extent, kMaxLevels),
                 -1);
    }
    auto levels =
        detail::grid_levels(static_cast<std::uint64_t>(extent), settings_.resolution, name_);
    VOXDAG_RETURN_IF_ERROR(levels);
    if (total > settings_.max_voxels) {
      return err(ErrorCode::kTooLarge,
                 fmt::format("scene places {} voxels, more than the limit {}", total,
                             settings_.max_voxels),
                 -1);
    }
    VOXDAG_RETURN_IF_ERROR(detail::check_memory_budget(total, settings_, name_, -1));
    out.levels = *levels;
    out.codes.reserve(static_cast<std::size_t>(total));
    out.colors.reserve(static_cast<std::size_t>(total));
    for (const Instance& inst : instances_) {
      const Model& m = models_[static_cast<std::size_t>(inst.model)];
      const std::uint8_t* v = bytes_.data() + m.voxels_offset;
      for (std::uint32_t i = 0; i < m.count; ++i, v += 4) {
        const auto p = place(inst, m, {v[0], v[1], v[2]});
        out.add(static_cast<std::uint32_t>(p[0] - lo[0]), static_cast<std::uint32_t>(p[1] - lo[1]),
                static_cast<std::uint32_t>(p[2] - lo[2]), palette_[v[3]]);
      }
    }
    if (auto ok = out.normalize(DuplicateRule::kLast); !ok) {
      return tl::unexpected(with_file(ok.error(), name_));
    }
    return out;
  }

  std::span<const std::uint8_t> bytes_;
  std::string_view name_;
  const ImportSettings& settings_;
  std::array<Rgb8, 256> palette_;
  std::vector<Model> models_;
  Model pending_;
  bool pending_size_ = false;
  std::int64_t pending_size_offset_ = -1;
  std::vector<Node> nodes_;
  std::unordered_map<std::int32_t, std::size_t> node_index_;
  std::unordered_map<std::int32_t, bool> hidden_layers_;
  std::vector<bool> on_path_;
  std::uint64_t visits_ = 0;
  std::vector<Instance> instances_;
};

}  // namespace

Result<VoxelSet> parse_vox(std::span<const std::uint8_t> bytes, std::string_view name,
                           const ImportSettings& settings) {
  return VoxParser(bytes, name, settings).run();
}

}  // namespace voxdag
