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
    VOXDAG_RETURN_IF_ERROR(refs);
    below = std::move(*refs);
    below_group = c.inner[static_cast<std::size_t>(d)].group;
  }
  c.root_ref = below.empty() ? 0 : below[0];
  return c;
}

// Re-bases every stored node, top-down and greedily, to the mirror image its references use
// most (the root to its own instance): a node K re-based by r is stored as mirror_r(K), so a
// reference (K, m) becomes (K', m ^ r), reduced by K's symmetry group (the group is unchanged:
// mirrors commute), and K's own child c' is its old child c' ^ r with bits m ^ r. Node ids,
// counts and groups stay; the result is the same DAG, minimal within the variant.
void rebase_mirrors(CanonDag& c, std::uint32_t L) {
  std::vector<std::uint8_t> r(1, static_cast<std::uint8_t>(c.root_ref & 7));
  if (L == 2) c.bricks[c.root_ref >> 3] = mirror::brick(c.bricks[c.root_ref >> 3], r[0]);
  c.root_ref &= ~7u;
  std::uint32_t tmp[9];
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    Canon& lv = c.inner[d];
    const bool to_bricks = d + 3 == L;
    const std::vector<std::uint8_t>& g = to_bricks ? c.brick_group : c.inner[d + 1].group;
    std::vector<std::array<std::uint32_t, 8>> hist(g.size(), std::array<std::uint32_t, 8>{});
    for (std::size_t i = 0; i < lv.size(); ++i) {
      std::uint32_t* w = lv.content.data() + lv.offset[i];
      const std::size_t k = lv.offset[i + 1] - lv.offset[i] - 1;
      const std::uint32_t ri = r[i];
      if (ri != 0) {
        const std::uint32_t mask = w[0], im = mirror::child_mask(mask, ri);
        tmp[0] = im;
        std::size_t j = 1;
        for (std::uint32_t bits = im; bits; bits &= bits - 1, ++j) {
          const auto cc = static_cast<std::uint32_t>(std::countr_zero(bits)) ^ ri;
          tmp[j] = w[1 + node_layout::child_rank(mask, cc)] ^ ri;
        }
        std::copy(tmp, tmp + k + 1, w);
      }
      for (std::size_t j = 1; j <= k; ++j) ++hist[w[j] >> 3][w[j] & 7];
    }
    std::vector<std::uint8_t> next(g.size(), 0);
    for (std::size_t t = 0; t < g.size(); ++t) {
      std::uint64_t best = 0;
      for (std::uint32_t cand = 0; cand < 8; ++cand) {
        std::uint64_t score = 0;
        for (std::uint32_t s = 0; s < 8; ++s) {
          if ((g[t] >> s) & 1) score += hist[t][cand ^ s];
        }
        if (score > best) best = score, next[t] = static_cast<std::uint8_t>(cand);
      }
    }
    for (std::size_t i = 0; i < lv.size(); ++i) {
      for (std::uint64_t e = lv.offset[i] + 1; e < lv.offset[i + 1]; ++e) {
        const std::uint32_t ref = lv.content[e], t = ref >> 3;
        lv.content[e] = (ref & ~7u) | reduce(g[t], (ref & 7) ^ next[t]);
      }
    }
    if (to_bricks) {
      for (std::size_t t = 0; t < c.bricks.size(); ++t)
        c.bricks[t] = mirror::brick(c.bricks[t], next[t]);
    }
    r = std::move(next);
  }
}

// Histogram of a level's references: [bits of the target's offset][mirror bits != 0].
using RefHist = std::vector<std::array<std::uint64_t, 2>>;

// The cheapest fitting format of a reference with offset bits `b` (and m != 0 when nz): the
// index into fmt[0 .. n), the least size, ties to the lowest index.
std::uint32_t pick_format(const std::array<std::uint8_t, 4>& fmt, std::uint32_t n, std::uint32_t b,
                          bool nz) {
  std::uint32_t best = 0, best_size = ~0u;
  for (std::uint32_t f = 0; f < n; ++f) {
    if (b > (fmt[f] & ~kRefMirror) || (nz && !(fmt[f] & kRefMirror))) continue;
    if (const std::uint32_t s = packed_detail::ref_size(fmt[f]); s < best_size)
      best = f, best_size = s;
  }
  return best;
}

struct LevelFormats {
  std::uint32_t tag_bits = 0;
  std::array<std::uint8_t, 4> fmt{};
  std::uint64_t bits = 0;  // of all the level's references, tags included
};

// The smallest set of 2^tb formats (tb in 0..kMaxTagBits) for a level's references; format 0 is
// the catch-all (full width, mirror bits when `mirrors`). Exhaustive over the candidate widths
// present in the histogram: O(widths^3 · widths) per level.
LevelFormats choose_formats(const RefHist& hist, std::uint32_t full, bool mirrors, bool frequency,
                            std::uint32_t max_tag_bits) {
  const std::uint8_t catch_all = static_cast<std::uint8_t>(full | (mirrors ? kRefMirror : 0));
  auto cost = [&](const std::array<std::uint8_t, 4>& fmt, std::uint32_t tb) {
    const std::uint32_t n = 1u << tb;
    std::uint64_t total = 0;
    for (std::uint32_t b = 0; b < hist.size(); ++b) {
      for (std::uint32_t nz = 0; nz < 2; ++nz) {
        if (!hist[b][nz]) continue;
        const std::uint32_t f = pick_format(fmt, n, b, nz != 0);
        total += hist[b][nz] * (tb + packed_detail::ref_size(fmt[f]));
      }
    }
    return total;
  };
  LevelFormats best;
  best.fmt = {catch_all, 0, 0, 0};
  best.bits = cost(best.fmt, 0);
  if (!frequency || max_tag_bits == 0) return best;
  std::vector<std::uint8_t> cands;
  for (std::uint32_t b = 0; b < hist.size(); ++b) {
    if (hist[b][0] || hist[b][1]) {
      if (mirrors) cands.push_back(static_cast<std::uint8_t>(b | kRefMirror));
      cands.push_back(static_cast<std::uint8_t>(b));
    }
  }
  const std::size_t n = cands.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::array<std::uint8_t, 4> f1{catch_all, cands[i], 0, 0};
    if (const auto c = cost(f1, 1); c < best.bits) best = {1, f1, c};
    for (std::size_t j = i + 1; j < n && max_tag_bits >= 2; ++j) {
      for (std::size_t k = j + 1; k < n; ++k) {
        const std::array<std::uint8_t, 4> f2{catch_all, cands[i], cands[j], cands[k]};
        if (const auto c = cost(f2, 2); c < best.bits) best = {2, f2, c};
      }
    }
  }
  return best;
}

// One inner level's layout: the formats, count field and the stored order of its nodes.
struct LevelLayout {
  LevelFormats formats;
  std::uint64_t count_base = 0;
  std::uint32_t count_bits = 0;
  std::uint32_t count_short = 0;      // ws (= count_bits: no width flag)
  std::vector<std::uint32_t> order;   // stored position -> node id
  std::vector<std::uint64_t> offset;  // node id -> bit offset from the level's start
  std::uint64_t bits = 0;
};

// The short count width ws of a level whose counts are v - base in `cw` bits: the ws < cw that
// makes the level's count fields (a 1-bit width flag, then ws or cw bits) least, or cw (no flag)
// when none saves bits. O(nodes + 64^2).
std::uint32_t choose_short_count(const std::vector<std::uint64_t>& v, std::uint64_t base,
                                 std::uint32_t cw) {
  std::array<std::uint64_t, 65> hist{};
  for (const std::uint64_t x : v) ++hist[bits_for(x - base)];
  std::uint32_t best_ws = cw;
  std::uint64_t best = v.size() * std::uint64_t{cw};
  for (std::uint32_t ws = 0; ws < cw; ++ws) {
    std::uint64_t bits = v.size();
    for (std::uint32_t b = 0; b <= cw; ++b) bits += hist[b] * (b <= ws ? ws : cw);
    if (bits < best) best = bits, best_ws = ws;
  }
  return best_ws;
}

// Bits of the count field of a node with `v` slots in level layout `ll` (flag included).
std::uint32_t count_field_bits(const LevelLayout& ll, std::uint64_t v) {
  if (ll.count_short >= ll.count_bits) return ll.count_bits;
  return 1 + (bits_for(v - ll.count_base) > ll.count_short ? ll.count_bits : ll.count_short);
}

// Stored order of `count` nodes: by decreasing references per bit of the node (so that the
// short offsets cover the most references), ties in id order; the id order without `frequency`.
// With `up` (the level above; settings.sibling_order), only the nodes referenced more than once
// are sorted so; the nodes referenced once follow them in the order their references appear in
// `up` (its nodes in id order, each node's references in order), so that the children of one
// node lie next to each other: a slot sum reads its preceding siblings' counts from one or two
// cache lines, and a walk's next sibling is often in the line of the last one. Cost O(count log
// count + references).
std::vector<std::uint32_t> stored_order(const std::vector<std::uint64_t>& refs,
                                        const std::vector<std::uint64_t>& size, bool frequency,
                                        const Canon* up = nullptr) {
  std::vector<std::uint32_t> order(refs.size());
  for (std::uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  if (!frequency) return order;
  if (up) {
    order.clear();
    for (std::uint32_t i = 0; i < refs.size(); ++i) {
      if (refs[i] > 1) order.push_back(i);
    }
  }
  std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return refs[a] * size[b] > refs[b] * size[a];
  });
  if (up) {
    for (std::size_t i = 0; i < up->size(); ++i) {
      for (std::uint64_t e = up->offset[i] + 1; e < up->offset[i + 1]; ++e) {
        const std::uint32_t id = up->content[e] >> 3;
        if (refs[id] == 1) order.push_back(id);
      }
    }
  }
  return order;
}

// The node alignment a of a level whose nodes, of `size` bits, are stored in `order`:
// settings.node_align when fixed (clamped to kMaxNodeAlign), else the a in 0..max_node_align that
// makes the padding between them plus the references into the level from `up` (the level
// above, its formats chosen for the offsets in units of 2^a) least; ties to the smaller a. Cost
// per a: one pass over the nodes and references, and choose_formats.
std::uint32_t choose_align(const Canon& up, const std::vector<std::uint32_t>& order,
                           const std::vector<std::uint64_t>& size, const PackedDagSettings& s) {
  if (s.node_align >= 0) return std::min(static_cast<std::uint32_t>(s.node_align), kMaxNodeAlign);
  std::uint32_t best_a = 0;
  std::uint64_t best = ~std::uint64_t{0};
  std::vector<std::uint64_t> unit_offset(size.size());
  const std::uint32_t max_a = std::min(s.max_node_align, kMaxNodeAlign);
  for (std::uint32_t a = 0; a <= max_a; ++a) {
    const std::uint64_t unit = std::uint64_t{1} << a;
    std::uint64_t pos = 0, pad = 0, last = 0;
    for (const std::uint32_t i : order) {
      const std::uint64_t at = (pos + unit - 1) & ~(unit - 1);
      pad += at - pos;
      unit_offset[i] = last = at >> a;
      pos = at + size[i];
    }
    const std::uint32_t full = bits_for(last);
    RefHist hist(full + 1, std::array<std::uint64_t, 2>{});
    for (std::size_t i = 0; i < up.size(); ++i) {
      for (std::uint64_t e = up.offset[i] + 1; e < up.offset[i + 1]; ++e) {
        const std::uint32_t ref = up.content[e];
        ++hist[bits_for(unit_offset[ref >> 3])][(ref & 7) != 0];
      }
    }
    const std::uint64_t cost =
        pad + choose_formats(hist, full, s.mirrors, s.frequency, s.max_tag_bits).bits;
    if (cost < best) best = cost, best_a = a;
  }
  return best_a;
}

// References into each level: refs[d][id] for d = 0 .. L-2 (bricks last; the root counts 1).
std::vector<std::vector<std::uint64_t>> reference_counts(const CanonDag& c, std::uint32_t L) {
  std::vector<std::vector<std::uint64_t>> refs(L - 1);
  refs[0].assign(L == 2 ? c.bricks.size() : c.inner[0].size(), 1);
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    const Canon& lv = c.inner[d];
    auto& r = refs[d + 1];
    r.assign(d + 3 == L ? c.bricks.size() : c.inner[d + 1].size(), 0);
    for (std::size_t i = 0; i < lv.size(); ++i) {
      for (std::uint64_t e = lv.offset[i] + 1; e < lv.offset[i + 1]; ++e) ++r[lv.content[e] >> 3];
    }
  }
  return refs;
}

// The packed layout of a canonical DAG: sized bottom-up (each level's formats from the offsets
// of the level below, its nodes' order from their sizes and reference counts), written
// top-down.
PackedDagParts lay_out(const Dag& dag, const CanonDag& c, const PackedDagSettings& s) {
  const std::uint32_t L = dag.levels();
  const bool mirrors = s.mirrors;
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
  p.count_short.assign(L - 2, 0);
  p.count_base.assign(L - 2, 0);
  p.tag_bits.assign(L - 2, 0);
  p.count_derived.assign(L - 2, 0);
  p.ref_formats.assign(L - 2, std::array<std::uint8_t, 4>{});
  p.node_align.assign(L - 2, 0);
  const auto refs = reference_counts(c, L);
  // Bricks: frequency order, offsets = positions.
  const std::vector<std::uint32_t> brick_order =
      stored_order(refs[L - 2], std::vector<std::uint64_t>(c.bricks.size(), 1), s.frequency);
  std::vector<std::uint64_t> brick_pos(c.bricks.size());
  p.bricks.resize(c.bricks.size());
  for (std::size_t i = 0; i < brick_order.size(); ++i) {
    brick_pos[brick_order[i]] = i;
    p.bricks[i] = c.bricks[brick_order[i]];
  }
  std::vector<std::uint64_t> below_offset = brick_pos;
  p.level_nodes[L - 2] = c.bricks.size();
  std::uint64_t below_max = c.bricks.empty() ? 0 : c.bricks.size() - 1;
  std::vector<LevelLayout> lay(L - 2);
  for (int di = static_cast<int>(L) - 3; di >= 0; --di) {
    const auto d = static_cast<std::size_t>(di);
    const Canon& lv = c.inner[d];
    LevelLayout& ll = lay[d];
    p.level_nodes[d] = lv.size();
    const std::uint32_t full = bits_for(below_max);
    RefHist hist(full + 1, std::array<std::uint64_t, 2>{});
    for (std::size_t i = 0; i < lv.size(); ++i) {
      for (std::uint64_t e = lv.offset[i] + 1; e < lv.offset[i + 1]; ++e) {
        const std::uint32_t ref = lv.content[e];
        ++hist[bits_for(below_offset[ref >> 3])][(ref & 7) != 0];
      }
    }
    ll.formats = choose_formats(hist, full, mirrors, s.frequency, s.max_tag_bits);
    std::uint64_t vmin = ~std::uint64_t{0}, vmax = 0;
    for (auto v : lv.v) vmin = std::min(vmin, v), vmax = std::max(vmax, v);
    const bool derived = s.derived_counts && d + 3 == L;
    ll.count_base = s.count_base && !derived ? vmin : 0;
    ll.count_bits = derived ? 0 : bits_for(vmax - ll.count_base);
    ll.count_short =
        s.short_counts ? choose_short_count(lv.v, ll.count_base, ll.count_bits) : ll.count_bits;
    p.count_derived[d] = derived ? 1 : 0;
    const std::uint32_t tb = ll.formats.tag_bits, nf = 1u << tb;
    std::vector<std::uint64_t> size(lv.size());
    for (std::size_t i = 0; i < lv.size(); ++i) {
      std::uint64_t bits = 8 + count_field_bits(ll, lv.v[i]);
      for (std::uint64_t e = lv.offset[i] + 1; e < lv.offset[i + 1]; ++e) {
        const std::uint32_t ref = lv.content[e];
        const std::uint32_t f =
            pick_format(ll.formats.fmt, nf, bits_for(below_offset[ref >> 3]), (ref & 7) != 0);
        bits += tb + packed_detail::ref_size(ll.formats.fmt[f]);
      }
      size[i] = bits;
    }
    ll.order = stored_order(refs[d], size, s.frequency,
                            s.sibling_order && d > 0 ? &c.inner[d - 1] : nullptr);
    const std::uint32_t align = d == 0 ? 0 : choose_align(c.inner[d - 1], ll.order, size, s);
    const std::uint64_t unit = std::uint64_t{1} << align;
    ll.offset.assign(lv.size(), 0);
    below_offset.assign(lv.size(), 0);
    std::uint64_t pos = 0;
    for (const std::uint32_t i : ll.order) {
      pos = (pos + unit - 1) & ~(unit - 1);
      ll.offset[i] = pos;
      below_offset[i] = pos >> align;
      below_max = pos >> align;
      pos += size[i];
    }
    ll.bits = pos;
    p.node_align[d] = static_cast<std::uint8_t>(align);
    p.count_bits[d] = static_cast<std::uint8_t>(ll.count_bits);
    p.count_short[d] = static_cast<std::uint8_t>(ll.count_short);
    p.count_base[d] = ll.count_base;
    p.tag_bits[d] = static_cast<std::uint8_t>(tb);
    for (std::uint32_t f = 0; f < nf; ++f) p.ref_formats[d][f] = ll.formats.fmt[f];
  }
  std::uint64_t total = 0;
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    p.level_start[d] = total;
    total += lay[d].bits;
  }
  p.bit_count = total;
  p.bits.assign(total / 64 + 2, 0);
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    const Canon& lv = c.inner[d];
    const LevelLayout& ll = lay[d];
    const std::uint32_t tb = ll.formats.tag_bits, nf = 1u << tb;
    const bool to_bricks = d + 3 == L;
    for (const std::uint32_t i : ll.order) {
      const auto w = lv.node(i);
      const auto k = static_cast<std::uint32_t>(w.size() - 1);
      std::uint64_t pos = p.level_start[d] + ll.offset[i];
      packed_detail::write_bits(p.bits, pos, 8, w[0]);
      const std::uint64_t tags_at = pos + 8;
      const std::uint64_t count = lv.v[i] - ll.count_base;
      pos = tags_at + tb * k;
      if (ll.count_short < ll.count_bits) {
        const bool wide = bits_for(count) > ll.count_short;
        packed_detail::write_bits(p.bits, pos, 1, wide ? 1 : 0);
        packed_detail::write_bits(p.bits, pos + 1, wide ? ll.count_bits : ll.count_short, count);
      } else {
        packed_detail::write_bits(p.bits, pos, ll.count_bits, count);
      }
      pos += count_field_bits(ll, lv.v[i]);
      for (std::uint32_t j = 0; j < k; ++j) {
        const std::uint32_t ref = w[j + 1], id = ref >> 3;
        const std::uint64_t off =
            to_bricks ? brick_pos[id] : lay[d + 1].offset[id] >> p.node_align[d + 1];
        const std::uint32_t f = pick_format(ll.formats.fmt, nf, bits_for(off), (ref & 7) != 0);
        if (f & 1) packed_detail::write_bits(p.bits, tags_at + j, 1, 1);
        if (f & 2) packed_detail::write_bits(p.bits, tags_at + k + j, 1, 1);
        const std::uint8_t fb = ll.formats.fmt[f];
        const std::uint32_t width = fb & ~kRefMirror;
        packed_detail::write_bits(p.bits, pos, width, off);
        if (fb & kRefMirror) packed_detail::write_bits(p.bits, pos + width, 3, ref & 7);
        pos += packed_detail::ref_size(fb);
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
    p.count_short.assign(L - 2, 0);
    p.count_base.assign(L - 2, 0);
    p.tag_bits.assign(L - 2, 0);
    p.count_derived.assign(L - 2, 0);
    p.ref_formats.assign(L - 2, std::array<std::uint8_t, 4>{});
    p.node_align.assign(L - 2, 0);
    p.bits.assign(1, 0);
    return PackedDag(std::move(p));
  }
  auto c = canonicalize(dag, settings.mirrors);
  VOXDAG_RETURN_IF_ERROR(c);
  if (settings.mirrors && settings.frequency) rebase_mirrors(*c, L);
  return PackedDag(lay_out(dag, *c, settings));
}

PackedDag::PackedDag(PackedDagParts p) : p_(std::move(p)) {
  const std::size_t n = p_.level_start.size();
  // Widths are checked by validate(); clamp here so that a bad part list cannot overflow.
  if (p_.count_bits.size() != n || p_.count_short.size() != n || p_.count_base.size() != n ||
      p_.tag_bits.size() != n || p_.count_derived.size() != n || p_.ref_formats.size() != n ||
      p_.node_align.size() != n) {
    return;
  }
  info_.resize(n);
  for (std::size_t d = 0; d < n; ++d) {
    PackedLevelInfo& li = info_[d];
    li.child_start = d + 1 < n ? p_.level_start[d + 1] : 0;
    li.child_shift = d + 1 < n ? std::min<std::uint32_t>(p_.node_align[d + 1], kMaxNodeAlign) : 0;
    li.count_base = p_.count_base[d];
    li.count_bits = std::min<std::uint32_t>(p_.count_bits[d], 64);
    li.count_short = std::min<std::uint32_t>(p_.count_short[d], li.count_bits);
    li.count_flag = li.count_short < li.count_bits ? 1 : 0;
    li.count_delta = li.count_bits - li.count_short;
    li.tag_bits = std::min<std::uint32_t>(p_.tag_bits[d], kMaxTagBits);
    li.count_derived = p_.count_derived[d] != 0;
    for (std::uint32_t f = 0; f < 4; ++f) {
      const std::uint8_t fb = p_.ref_formats[d][f];
      li.width[f] = std::min<std::uint32_t>(fb & ~kRefMirror, kMaxPointerBits);
      li.size[f] = li.width[f] + ((fb & kRefMirror) ? 3 : 0);
    }
    for (std::uint32_t f = 0; f < 4; ++f) {
      li.delta[f] = static_cast<std::int64_t>(li.size[f]) - li.size[0];
      li.offset_mask[f] = (std::uint64_t{1} << li.width[f]) - 1;  // width <= kMaxPointerBits
      li.mirror_mask[f] = (p_.ref_formats[d][f] & kRefMirror) ? 7 : 0;
    }
    li.count_mask =
        li.count_bits >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << li.count_bits) - 1;
    // count_short == count_bits when a level has no short counts, which may be 64 (a hostile
    // file's width): no shift by 64.
    li.short_mask =
        li.count_short >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << li.count_short) - 1;
    li.skip_lo = li.delta[1];
    li.skip_hi = li.delta[2];
    li.skip_both = li.delta[3] - li.delta[1] - li.delta[2];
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
  std::uint64_t mask_bits = 0, count_bits = 0, mirror_bits = 0;
  for (std::uint32_t d = 0; d < p_.level_start.size(); ++d) {
    const auto& fmt = p_.ref_formats[d];
    packed_detail::walk_level(p_, d, packed_detail::level_end(p_, d),
                              [&](const packed_detail::WalkNode& n) {
                                for (std::uint32_t j = 0; j < n.children; ++j) {
                                  mirror_bits += (fmt[n.format[j]] & kRefMirror) ? 3 : 0;
                                }
                                count_bits += n.count_field;
                                return true;
                              });
    mask_bits += 8 * p_.level_nodes[d];
  }
  // The rest of the stream: offsets, tags and the alignment padding between nodes (the price
  // of the shorter offsets).
  const std::uint64_t ptr_bits = p_.bit_count - mask_bits - count_bits - mirror_bits;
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
  VOXDAG_RETURN_IF_ERROR(c);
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
