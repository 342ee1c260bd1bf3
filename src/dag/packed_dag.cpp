// PackedDag::from_dag — the mirror-merged (SSVDAG) and bit-packed variants as a post-pass over the
// minimal plain Dag, plus the size breakdowns.
//
// Bottom-up over the plain levels: each plain node becomes a reference (canonical id, mirror bits)
// to the canonical image of its class. A node's 8 mirror images are written as keys over the
// children's canonical references (each reduced to the least mirror bits that give the same
// subtree, using the child's symmetry group), the least key is the canonical image, the least m
// giving it the reference's bits, and the set of m giving it the node's symmetry group. Keys are
// functions of the subtree image, so equal-up-to-mirroring subtrees meet in one table entry and
// the result is minimal within the variant. Then the packed layout is sized bottom-up (each
// level's pointer width from the next level's size) and written top-down.
#include <algorithm>
#include <array>
#include <span>

#include <fmt/format.h>
#include <tsl/robin_map.h>
#include <tsl/robin_set.h>
#include <xxhash.h>

#include "dag/packed_walk.hpp"
#include "voxdag/packed_dag.hpp"

namespace voxdag {

std::string_view dag_variant_name(DagVariant v) {
  switch (v) {
    case DagVariant::kSsvdag:
      return "ssvdag";
    case DagVariant::kPsvdag:
      return "psvdag";
    default:
      return "svdag";
  }
}

Result<DagVariant> parse_dag_variant(std::string_view name) {
  if (name == "svdag") return DagVariant::kSvdag;
  if (name == "ssvdag") return DagVariant::kSsvdag;
  if (name == "psvdag") return DagVariant::kPsvdag;
  return fail(ErrorCode::kInvalidArgument,
              fmt::format("unknown DAG variant '{}' (expected svdag, ssvdag or psvdag)", name));
}

namespace {

using packed_detail::bits_for;

// A canonical reference: id << 3 | mirror bits.
constexpr std::uint32_t kMaxIds = 1u << 29;

// Least element of the coset x ^ G, G a set of mirror bits (bit s set: s in G). O(8).
std::uint32_t reduce(std::uint32_t group, std::uint32_t x) {
  std::uint32_t best = x;
  for (std::uint32_t s = 1; s < 8; ++s) {
    if ((group >> s) & 1) best = std::min(best, x ^ s);
  }
  return best;
}

// The canonical nodes of one level: content[offset[i] .. offset[i+1]) = (mask, refs...).
struct Canon {
  std::vector<std::uint32_t> content;
  std::vector<std::uint64_t> offset{0};
  std::vector<std::uint64_t> hashes;
  std::vector<std::uint8_t> group;  // symmetry group per node
  std::vector<std::uint64_t> v;     // slots per node
  std::size_t size() const { return offset.size() - 1; }
  std::span<const std::uint32_t> node(std::size_t i) const {
    return {content.data() + offset[i], content.data() + offset[i + 1]};
  }
};

struct Key {
  std::span<const std::uint32_t> words;
};
struct KeyHash {
  using is_transparent = void;
  const Canon* c;
  std::size_t operator()(std::uint32_t id) const { return c->hashes[id]; }
  std::size_t operator()(const Key& k) const {
    return XXH3_64bits(k.words.data(), k.words.size_bytes());
  }
};
struct KeyEqual {
  using is_transparent = void;
  const Canon* c;
  bool operator()(std::uint32_t a, std::uint32_t b) const { return a == b; }
  bool operator()(const Key& k, std::uint32_t id) const {
    const auto w = c->node(id);
    return std::equal(w.begin(), w.end(), k.words.begin(), k.words.end());
  }
  bool operator()(std::uint32_t id, const Key& k) const { return (*this)(k, id); }
};

struct MaskHash {
  std::size_t operator()(std::uint64_t m) const { return XXH3_64bits(&m, sizeof m); }
};

// The canonical form of a plain Dag: per level the canonical nodes, bricks, and the root ref.
struct CanonDag {
  std::vector<Canon> inner;  // levels 0 .. L-3
  std::vector<std::uint64_t> bricks;
  std::vector<std::uint8_t> brick_group;
  std::uint32_t root_ref = 0;
};

// Canonical bricks: refs per plain brick.
std::vector<std::uint32_t> canon_bricks(const Dag& dag, bool mirrors, CanonDag& out) {
  const auto plain = dag.bricks();
  std::vector<std::uint32_t> refs(plain.size());
  if (!mirrors) {
    out.bricks.assign(plain.begin(), plain.end());
    out.brick_group.assign(plain.size(), 1);
    for (std::size_t i = 0; i < plain.size(); ++i) refs[i] = static_cast<std::uint32_t>(i) << 3;
    return refs;
  }
  tsl::robin_map<std::uint64_t, std::uint32_t, MaskHash> ids;
  for (std::size_t i = 0; i < plain.size(); ++i) {
    std::uint64_t img[8];
    std::uint64_t best = ~std::uint64_t{0};
    for (std::uint32_t m = 0; m < 8; ++m) {
      img[m] = mirror::brick(plain[i], m);
      best = std::min(best, img[m]);
    }
    std::uint32_t mstar = 8, group = 0;
    for (std::uint32_t m = 0; m < 8; ++m) {
      if (img[m] != best) continue;
      if (mstar == 8) mstar = m;
      group |= 1u << (m ^ mstar);
    }
    const auto [it, inserted] =
        ids.try_emplace(best, static_cast<std::uint32_t>(out.bricks.size()));
    if (inserted) {
      out.bricks.push_back(best);
      out.brick_group.push_back(static_cast<std::uint8_t>(group));
    }
    refs[i] = it->second << 3 | mstar;
  }
  return refs;
}

// Canonical nodes of plain inner level d, given the refs of the plain level below (indexed by
// word offset from its start, or by brick index). Returns the refs of this level's plain nodes,
// indexed by word offset from the level's start.
Result<std::vector<std::uint32_t>> canon_level(const Dag& dag, std::uint32_t d, bool mirrors,
                                               const std::vector<std::uint32_t>& below,
                                               const std::vector<std::uint8_t>& below_group,
                                               Canon& level) {
  namespace nl = node_layout;
  const DagParts& p = dag.parts();
  const std::uint32_t L = p.levels;
  const bool prefix = p.index == IndexVariant::kPrefix;
  const std::uint64_t begin = p.level_starts[d];
  const std::uint64_t end = d + 3 == L ? p.words.size() : p.level_starts[d + 1];
  const std::uint64_t below_begin = d + 3 == L ? 0 : p.level_starts[d + 1];
  std::vector<std::uint32_t> refs(end - begin);
  tsl::robin_set<std::uint32_t, KeyHash, KeyEqual> table(16, KeyHash{&level}, KeyEqual{&level});
  table.reserve(p.level_nodes[d]);
  const std::uint32_t images = mirrors ? 8 : 1;
  std::array<std::uint32_t, 9> key[8];
  for (std::uint64_t w = begin; w < end;) {
    const std::uint32_t hdr = p.words[w];
    const std::uint32_t mask = nl::mask(hdr);
    const std::uint32_t k = nl::child_count(hdr);
    std::uint32_t child[8];  // refs of the existing children, by child index c
    for (std::uint32_t j = 0, bits = mask; j < k; ++j, bits &= bits - 1) {
      const std::uint64_t e =
          w + (prefix ? nl::prefix_entry(hdr, j) : nl::counts_first_child(hdr) + j);
      child[std::countr_zero(bits)] = below[p.words[e] - below_begin];
    }
    std::uint32_t best = 0;
    for (std::uint32_t m = 0; m < images; ++m) {
      const std::uint32_t im = mirror::child_mask(mask, m);
      key[m][0] = im;
      std::uint32_t j = 1;
      for (std::uint32_t bits = im; bits; bits &= bits - 1) {
        const std::uint32_t r = child[std::countr_zero(bits) ^ m];
        key[m][j++] = (r & ~7u) | reduce(below_group[r >> 3], (r & 7) ^ m);
      }
      if (m > 0 && std::lexicographical_compare(key[m].begin(), key[m].begin() + k + 1,
                                                key[best].begin(), key[best].begin() + k + 1)) {
        best = m;
      }
    }
    std::uint32_t mstar = 8, group = 0;
    for (std::uint32_t m = 0; m < images; ++m) {
      if (!std::equal(key[m].begin(), key[m].begin() + k + 1, key[best].begin())) continue;
      if (mstar == 8) mstar = m;
      group |= 1u << (m ^ mstar);
    }
    const Key kk{std::span<const std::uint32_t>(key[best].data(), k + 1)};
    const std::uint64_t h = KeyHash{&level}(kk);
    auto it = table.find(kk, h);
    std::uint32_t id;
    if (it != table.end()) {
      id = *it;
    } else {
      if (level.size() >= kMaxIds) {
        return fail(ErrorCode::kTooLarge, fmt::format("packed DAG: level {} holds 2^29 nodes", d));
      }
      id = static_cast<std::uint32_t>(level.size());
      level.content.insert(level.content.end(), kk.words.begin(), kk.words.end());
      level.offset.push_back(level.content.size());
      level.hashes.push_back(h);
      level.group.push_back(static_cast<std::uint8_t>(group));
      level.v.push_back(dag.node_slots(static_cast<std::uint32_t>(w), d));
      table.insert(id);
    }
    refs[w - begin] = id << 3 | mstar;
    w += prefix ? 1 + k * nl::prefix_stride(hdr) : nl::counts_first_child(hdr) + k;
  }
  return refs;
}

Result<CanonDag> canonicalize(const Dag& dag, bool mirrors) {
  CanonDag c;
  const std::uint32_t L = dag.levels();
  std::vector<std::uint32_t> below = canon_bricks(dag, mirrors, c);
  std::vector<std::uint8_t> below_group = c.brick_group;
  c.inner.resize(L - 2);
  for (int d = static_cast<int>(L) - 3; d >= 0; --d) {
    auto refs = canon_level(dag, static_cast<std::uint32_t>(d), mirrors, below, below_group,
                            c.inner[static_cast<std::size_t>(d)]);
    if (!refs) return tl::unexpected(refs.error());
    below = std::move(*refs);
    below_group = c.inner[static_cast<std::size_t>(d)].group;
  }
  c.root_ref = below.empty() ? 0 : below[0];
  return c;
}

// The packed layout of a canonical DAG.
PackedDagParts lay_out(const Dag& dag, const CanonDag& c, bool mirrors) {
  const std::uint32_t L = dag.levels();
  PackedDagParts p;
  p.levels = L;
  p.mips = dag.mips();
  p.mirrors = mirrors;
  p.voxel_count = dag.voxel_count();
  p.slot_count = dag.slot_count();
  p.root_mirror = c.root_ref & 7;
  p.level_nodes.assign(L - 1, 0);
  p.level_start.assign(L - 2, 0);
  p.count_bits.assign(L - 2, 0);
  p.pointer_bits.assign(L - 2, 0);
  p.bricks = c.bricks;
  p.level_nodes[L - 2] = c.bricks.size();
  const std::uint32_t mb = mirrors ? 3 : 0;
  // Bottom-up: widths and node offsets per level.
  std::vector<std::vector<std::uint64_t>> offsets(L - 2);
  std::vector<std::uint64_t> level_bits(L - 2, 0);
  std::uint64_t below_max = c.bricks.empty() ? 0 : c.bricks.size() - 1;
  for (int d = static_cast<int>(L) - 3; d >= 0; --d) {
    const Canon& lv = c.inner[static_cast<std::size_t>(d)];
    p.level_nodes[d] = lv.size();
    std::uint64_t vmax = 0;
    for (auto v : lv.v) vmax = std::max(vmax, v);
    const std::uint32_t cw = bits_for(vmax), pw = bits_for(below_max);
    p.count_bits[d] = static_cast<std::uint8_t>(cw);
    p.pointer_bits[d] = static_cast<std::uint8_t>(pw);
    auto& off = offsets[static_cast<std::size_t>(d)];
    off.resize(lv.size());
    std::uint64_t pos = 0;
    for (std::size_t i = 0; i < lv.size(); ++i) {
      off[i] = pos;
      pos += 8 + cw + (lv.node(i).size() - 1) * (pw + mb);
    }
    level_bits[static_cast<std::size_t>(d)] = pos;
    below_max = off.empty() ? 0 : off.back();
  }
  std::uint64_t total = 0;
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    p.level_start[d] = total;
    total += level_bits[d];
  }
  p.bit_count = total;
  p.bits.assign(total / 64 + 2, 0);
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    const Canon& lv = c.inner[d];
    const std::uint32_t cw = p.count_bits[d], pw = p.pointer_bits[d];
    const bool to_bricks = d + 3 == L;
    for (std::size_t i = 0; i < lv.size(); ++i) {
      const auto w = lv.node(i);
      std::uint64_t pos = p.level_start[d] + offsets[d][i];
      packed_detail::write_bits(p.bits, pos, 8, w[0]);
      packed_detail::write_bits(p.bits, pos + 8, cw, lv.v[i]);
      pos += 8 + cw;
      for (std::size_t j = 1; j < w.size(); ++j, pos += pw + mb) {
        const std::uint32_t id = w[j] >> 3;
        packed_detail::write_bits(p.bits, pos, pw, to_bricks ? id : offsets[d + 1][id]);
        packed_detail::write_bits(p.bits, pos + pw, mb, w[j] & 7);
      }
    }
  }
  // One spare zero word past the last used one (read_bits may touch it).
  p.bits.resize((total + 63) / 64 + 1);
  return p;
}

}  // namespace

Result<PackedDag> PackedDag::from_dag(const Dag& dag, const PackedDagSettings& settings) {
  const std::uint32_t L = dag.levels();
  if (dag.empty()) {
    PackedDagParts p;
    p.levels = L;
    p.mips = dag.mips();
    p.mirrors = settings.mirrors;
    p.level_nodes.assign(L - 1, 0);
    p.level_start.assign(L - 2, 0);
    p.count_bits.assign(L - 2, 0);
    p.pointer_bits.assign(L - 2, 0);
    p.bits.assign(1, 0);
    return PackedDag(std::move(p));
  }
  auto c = canonicalize(dag, settings.mirrors);
  if (!c) return tl::unexpected(c.error());
  return PackedDag(lay_out(dag, *c, settings.mirrors));
}

PackedDag::PackedDag(PackedDagParts p) : p_(std::move(p)) {
  const std::uint32_t mb = p_.mirrors ? 3 : 0;
  const std::size_t n = p_.level_start.size();
  // Widths are checked by validate(); clamp here so that a bad part list cannot overflow.
  auto width = [](std::uint8_t w) { return std::min<std::uint32_t>(w, 64); };
  if (p_.count_bits.size() != n || p_.pointer_bits.size() != n) return;
  info_.resize(n);
  for (std::size_t d = 0; d < n; ++d) {
    PackedLevelInfo& li = info_[d];
    li.child_start = d + 1 < n ? p_.level_start[d + 1] : 0;
    li.ref_offset = 8 + width(p_.count_bits[d]);
    li.pointer_bits = std::min<std::uint32_t>(p_.pointer_bits[d], kMaxPointerBits);
    li.ref_bits = li.pointer_bits + mb;
    li.child_count_bits = d + 1 < n ? width(p_.count_bits[d + 1]) : 0;
  }
}

std::uint64_t PackedDag::node_count() const {
  std::uint64_t n = 0;
  for (auto c : p_.level_nodes) n += c;
  return n;
}

std::uint64_t PackedDag::byte_size() const {
  return (p_.bit_count + 7) / 8 + 8 * p_.bricks.size();
}

std::vector<std::uint64_t> PackedDag::bytes_per_level() const {
  std::vector<std::uint64_t> out(p_.level_nodes.size(), 0);
  if (out.empty()) return out;
  for (std::uint32_t d = 0; d < p_.level_start.size(); ++d) {
    out[d] = (packed_detail::level_end(p_, d) - p_.level_start[d] + 7) / 8;
  }
  out.back() = 8 * p_.bricks.size();
  return out;
}

DagByteBreakdown PackedDag::breakdown() const {
  DagByteBreakdown b;
  std::uint64_t mask_bits = 0, count_bits = 0, ptr_bits = 0, mirror_bits = 0;
  const std::uint64_t mb = p_.mirrors ? 3 : 0;
  for (std::uint32_t d = 0; d < p_.level_start.size(); ++d) {
    std::uint64_t refs = 0;
    packed_detail::walk_level(p_, d, packed_detail::level_end(p_, d),
                              [&](const packed_detail::WalkNode& n) {
                                refs += n.children;
                                return true;
                              });
    mask_bits += 8 * p_.level_nodes[d];
    count_bits += p_.count_bits[d] * p_.level_nodes[d];
    ptr_bits += p_.pointer_bits[d] * refs;
    mirror_bits += mb * refs;
  }
  b.masks = (mask_bits + 7) / 8;
  b.counts = (count_bits + 7) / 8;
  b.pointers = (ptr_bits + 7) / 8;
  b.mirrors = (mirror_bits + 7) / 8;
  b.bricks = 8 * p_.bricks.size();
  return b;
}

DagByteBreakdown plain_breakdown(const Dag& dag) {
  namespace nl = node_layout;
  DagByteBreakdown b;
  const DagParts& p = dag.parts();
  const bool prefix = p.index == IndexVariant::kPrefix;
  for (std::uint64_t w = 0; w < p.words.size();) {
    const std::uint32_t hdr = p.words[w];
    const std::uint32_t k = nl::child_count(hdr);
    b.masks += 1;
    b.counts += 3;
    b.pointers += 4 * k;
    if (prefix) {
      b.counts += 4 * (nl::prefix_stride(hdr) - 1) * k;
      w += 1 + k * nl::prefix_stride(hdr);
    } else {
      if (nl::count_escaped(hdr)) b.counts += 4 + 8;  // escape word and its big count
      w += nl::counts_first_child(hdr) + k;
    }
  }
  b.bricks = 8 * p.bricks.size();
  return b;
}

Result<DagByteBreakdown> mirrored_word_breakdown(const Dag& dag) {
  auto c = canonicalize(dag, true);
  if (!c) return tl::unexpected(c.error());
  DagByteBreakdown b;
  for (const Canon& lv : c->inner) {
    const std::uint64_t refs = lv.content.size() - lv.size();
    b.masks += lv.size();
    b.counts += 3 * lv.size();
    for (auto v : lv.v) {
      if (node_layout::count_needs_escape(v)) b.counts += 4 + 8;
    }
    // A pointer word gives 3 of its 32 bits to the mirror bits.
    b.pointers += (29 * refs + 7) / 8;
    b.mirrors += (3 * refs + 7) / 8;
  }
  b.bricks = 8 * c->bricks.size();
  return b;
}

}  // namespace voxdag
