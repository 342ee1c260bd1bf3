// Structural validation of a Dag: the reference check (validate_reference, one node at a time,
// names the first error) and the fast check (validate) that runs on every open.
#include <algorithm>
#include <atomic>
#include <bit>
#include <cstdint>
#include <span>
#include <type_traits>
#include <vector>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/huge_pages.hpp"
#include "dag/dag_validate.hpp"
#include "voxdag/dag.hpp"
#include "voxdag/node_layout.hpp"

namespace voxdag {

Result<void> dag_structure_reference(const DagParts& p) {
  namespace nl = node_layout;
  const std::uint32_t L = p.levels;
  auto corrupt = [](std::string msg) { return fail(ErrorCode::kCorrupt, std::move(msg)); };
  if (L < kMinLevels || L > kMaxLevels) {
    return corrupt(fmt::format("dag: levels {} outside [{}, {}]", L, kMinLevels, kMaxLevels));
  }
  if (p.index != IndexVariant::kCounts && p.index != IndexVariant::kPrefix) {
    return corrupt("dag: unknown index variant");
  }
  if (p.level_nodes.size() != L - 1 || p.level_starts.size() != L - 2) {
    return corrupt(fmt::format("dag: {} level node counts and {} level starts for {} levels",
                               p.level_nodes.size(), p.level_starts.size(), L));
  }
  if (p.bricks.size() != p.level_nodes[L - 2]) {
    return corrupt(
        fmt::format("dag: {} bricks stored, {} declared", p.bricks.size(), p.level_nodes[L - 2]));
  }
  if (p.words.size() > 0xFFFFFFFFull) return corrupt("dag: more than 2^32 words");
  if (p.voxel_count == 0) {
    for (auto n : p.level_nodes) {
      if (n != 0) return corrupt("dag: no voxels but nodes declared");
    }
    if (!p.words.empty() || !p.bricks.empty() || !p.big_counts.empty() || p.slot_count != 0) {
      return corrupt("dag: no voxels but node data present");
    }
    for (auto s : p.level_starts) {
      if (s != 0) return corrupt("dag: no voxels but level starts set");
    }
    return {};
  }
  if (p.level_nodes[0] != 1) return corrupt("dag: the root level must hold exactly one node");

  // Per node, bottom-up: its slots (v) and voxels. Bricks first.
  std::vector<std::uint64_t> below_v(p.bricks.size()), below_n(p.bricks.size());
  for (std::size_t i = 0; i < p.bricks.size(); ++i) {
    if (p.bricks[i] == 0) return corrupt(fmt::format("dag: brick {} is empty", i));
    below_v[i] = brick_slot_count(p.bricks[i], p.mips);
    below_n[i] = static_cast<std::uint64_t>(std::popcount(p.bricks[i]));
  }
  std::vector<std::uint32_t> below_starts;  // node starts of the level below (inner levels)
  const bool prefix = p.index == IndexVariant::kPrefix;
  const std::uint64_t mip = p.mips ? 1 : 0;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> escapes;  // (word offset, big-count index)
  for (int d = static_cast<int>(L) - 3; d >= 0; --d) {
    const std::uint64_t begin = p.level_starts[d];
    const std::uint64_t end = d + 3 == static_cast<int>(L) ? p.words.size() : p.level_starts[d + 1];
    if (begin > end || end > p.words.size()) {
      return corrupt(
          fmt::format("dag: level {} spans words [{}, {}) of {}", d, begin, end, p.words.size()));
    }
    if (d == 0 && begin != 0) return corrupt("dag: the root level must start at word 0");
    std::vector<std::uint32_t> starts;
    std::vector<std::uint64_t> v, n;
    const bool to_bricks = d + 3 == static_cast<int>(L);
    std::uint64_t w = begin;
    while (w < end) {
      if (starts.size() >= p.level_nodes[d]) {
        return corrupt(fmt::format("dag: level {} holds more than its {} declared nodes at word {}",
                                   d, p.level_nodes[d], w));
      }
      const std::uint32_t hdr = p.words[w];
      if (nl::mask(hdr) == 0)
        return corrupt(fmt::format("dag: node at word {} has no children", w));
      const std::uint32_t k = nl::child_count(hdr);
      const bool escaped = !prefix && nl::count_escaped(hdr);
      const bool wide = prefix && nl::prefix_wide(hdr);
      if (prefix && nl::prefix_unknown_flags(hdr)) {
        return corrupt(fmt::format("dag: node at word {} has unknown flag bits", w));
      }
      // Node size and entry offsets, from the header alone (the escape or width is checked
      // against the children's sum below).
      const std::uint64_t size = prefix ? 1 + std::uint64_t{k} * nl::prefix_stride(hdr)
                                        : std::uint64_t{nl::counts_first_child(hdr)} + k;
      if (w + size > end) {
        return corrupt(fmt::format("dag: node at word {} runs past the end of level {}", w, d));
      }
      std::uint64_t sum_v = mip, sum_n = 0;
      for (std::uint32_t j = 0; j < k; ++j) {
        const std::uint64_t e =
            w + (prefix ? nl::prefix_entry(hdr, j) : nl::counts_first_child(hdr) + j);
        const std::uint32_t ptr = p.words[e];
        std::size_t child;
        if (to_bricks) {
          if (ptr >= p.bricks.size()) {
            return corrupt(fmt::format("dag: node at word {} points to brick {} of {}", w, ptr,
                                       p.bricks.size()));
          }
          child = ptr;
        } else {
          const auto it = std::lower_bound(below_starts.begin(), below_starts.end(), ptr);
          if (it == below_starts.end() || *it != ptr) {
            return corrupt(fmt::format(
                "dag: node at word {} points to word {}, not a node of level {}", w, ptr, d + 1));
          }
          child = static_cast<std::size_t>(it - below_starts.begin());
        }
        if (prefix) {
          const std::uint64_t pre = nl::prefix_value(hdr, &p.words[e]);
          if (pre != sum_v - mip) {
            return corrupt(fmt::format("dag: node at word {}: prefix {} of child {} should be {}",
                                       w, pre, j, sum_v - mip));
          }
        }
        sum_v += below_v[child];
        sum_n += below_n[child];
      }
      if (prefix) {
        if (wide != nl::prefix_needs_wide(sum_v)) {
          return corrupt(fmt::format("dag: node at word {} has the wrong prefix width", w));
        }
      } else {
        std::uint64_t stored = nl::count_field(hdr);
        if (escaped) {
          const std::uint32_t bi = p.words[w + nl::kEscapeWord];
          if (bi >= p.big_counts.size()) {
            return corrupt(fmt::format("dag: node at word {} has a bad big-count index {}", w, bi));
          }
          escapes.emplace_back(w, bi);
          stored = p.big_counts[bi];
          if (!nl::count_needs_escape(stored)) {
            return corrupt(fmt::format("dag: node at word {} escapes a small count", w));
          }
        }
        if (stored != sum_v) {
          return corrupt(fmt::format("dag: node at word {} counts {} slots, its children add to {}",
                                     w, stored, sum_v));
        }
      }
      starts.push_back(static_cast<std::uint32_t>(w));
      v.push_back(sum_v);
      n.push_back(sum_n);
      w += size;
    }
    if (starts.size() != p.level_nodes[d]) {
      return corrupt(fmt::format("dag: level {} holds {} nodes, {} declared", d, starts.size(),
                                 p.level_nodes[d]));
    }
    below_starts = std::move(starts);
    below_v = std::move(v);
    below_n = std::move(n);
  }
  // Canonical: the escaped nodes use the side table in the order they appear in the words.
  std::sort(escapes.begin(), escapes.end());
  for (std::size_t k = 0; k < escapes.size(); ++k) {
    if (escapes[k].second != k) {
      return corrupt(fmt::format("dag: node at word {} uses big count {}, expected {} (word order)",
                                 escapes[k].first, escapes[k].second, k));
    }
  }
  if (escapes.size() != p.big_counts.size()) {
    return corrupt(
        fmt::format("dag: {} big counts stored, {} used", p.big_counts.size(), escapes.size()));
  }
  if (prefix && !p.big_counts.empty()) return corrupt("dag: prefix variant with big counts");
  if (below_v.size() != 1) return corrupt("dag: the root level must hold exactly one node");
  if (below_v[0] != p.slot_count) {
    return corrupt(
        fmt::format("dag: root holds {} slots, header says {}", below_v[0], p.slot_count));
  }
  if (below_n[0] != p.voxel_count) {
    return corrupt(
        fmt::format("dag: root holds {} voxels, header says {}", below_n[0], p.voxel_count));
  }
  return {};
}

namespace {

// The node starts of one inner level: per 64 words of the level, a bit per word (set where a node
// starts) beside the number of nodes that start before those 64 words, so that a child pointer
// maps to its node's index with one 16-byte read (the reference searches a sorted list) and the
// level's nodes can be walked in order from any block. Memory: 2 bits per word of the level.
struct StartsBlock {
  std::uint64_t bits;
  std::uint64_t rank;
};

class LevelStarts {
 public:
  void reset(std::uint64_t begin, std::uint64_t end) {
    begin_ = begin;
    size_ = end - begin;
    blocks_.assign((size_ + 63) / 64, StartsBlock{0, 0});
  }
  void mark(std::uint64_t w) {
    blocks_[(w - begin_) >> 6].bits |= std::uint64_t{1} << ((w - begin_) & 63);
  }
  // Fills in the ranks (after every mark); returns the number of nodes.
  std::uint64_t finish() {
    std::uint64_t r = 0;
    for (StartsBlock& b : blocks_) {
      b.rank = r;
      r += static_cast<std::uint64_t>(std::popcount(b.bits));
    }
    return r;
  }
  // The index of the node starting at word w, or -1 when no node of this level starts there.
  std::int64_t find(std::uint64_t w) const {
    const std::uint64_t off = w - begin_;  // wraps around below begin_
    if (off >= size_) return -1;
    const StartsBlock b = blocks_[off >> 6];
    const std::uint64_t bit = std::uint64_t{1} << (off & 63);
    if ((b.bits & bit) == 0) return -1;
    return static_cast<std::int64_t>(b.rank + std::popcount(b.bits & (bit - 1)));
  }
  std::uint64_t begin() const { return begin_; }
  std::size_t block_count() const { return blocks_.size(); }
  const StartsBlock& block(std::size_t q) const { return blocks_[q]; }

 private:
  std::uint64_t begin_ = 0, size_ = 0;
  HugePageVector<StartsBlock> blocks_;
};

// One inner level's node headers, scanned in word order: where each node starts, and the
// big-count indices its escaped nodes use (they must be consecutive: first, first + 1, ...).
struct LevelScan {
  LevelStarts starts;
  std::uint64_t escape_first = 0, escape_count = 0;
};

// Scans the headers of level d (words [begin, end)): masks non-zero, no unknown prefix flags, each
// node inside the level, at most `declared` nodes and exactly that many, escape indices inside
// BIGC and consecutive. False on the first violation. O(nodes of the level), sequential.
bool scan_level(const DagParts& p, std::uint64_t begin, std::uint64_t end, std::uint64_t declared,
                LevelScan& out) {
  namespace nl = node_layout;
  const bool prefix = p.index == IndexVariant::kPrefix;
  const std::uint32_t* words = std::span<const std::uint32_t>(p.words).data();
  const std::uint64_t big = p.big_counts.size();
  out.starts.reset(begin, end);
  std::uint64_t nodes = 0;
  for (std::uint64_t w = begin; w < end;) {
    if (nodes >= declared) return false;
    const std::uint32_t hdr = words[w];
    if (nl::mask(hdr) == 0 || (prefix && nl::prefix_unknown_flags(hdr))) return false;
    const std::uint32_t k = nl::child_count(hdr);
    const std::uint64_t size = prefix ? 1 + std::uint64_t{k} * nl::prefix_stride(hdr)
                                      : std::uint64_t{nl::counts_first_child(hdr)} + k;
    if (size > end - w) return false;
    if (!prefix && nl::count_escaped(hdr)) {
      const std::uint32_t bi = words[w + nl::kEscapeWord];
      if (bi >= big) return false;
      if (out.escape_count == 0) out.escape_first = bi;
      if (bi != out.escape_first + out.escape_count) return false;
      ++out.escape_count;
    }
    out.starts.mark(w);
    ++nodes;
    w += size;
  }
  out.starts.finish();
  return nodes == declared;
}

// Slots and voxels below one node, as computed from its children (never the stored counts), in
// T = uint32 for the nodes of levels whose cells hold fewer than 2^32 slots (narrow_level; 8 bytes
// a node, half the scratch) and uint64 above. No initializers: scratch arrays of them are written
// before they are read, and not zeroed first.
template <class T>
struct Below {
  T slots, voxels;
};
using Narrow = Below<std::uint32_t>;
using Wide = Below<std::uint64_t>;

// True when every node of level d (of L) has fewer than 2^32 slots whatever the file says: its
// cell holds 8^(L-d) voxels and at most (8^(L-d+1) - 1) / 7 slots with mips, which is below 2^32
// for L - d <= 10. (A computed sum is bounded by the structure: pointers go one level down.)
constexpr bool narrow_level(std::uint32_t L, std::uint32_t d) {
  return L - d <= 10;
}

// What the children pass of one inner level reads.
template <class BelowT>
struct LevelInput {
  const std::uint32_t* words;
  std::span<const std::uint64_t> big_counts;
  std::span<const std::uint16_t> brick_counts;  // slots | voxels << 8 per brick
  const LevelStarts* below_starts;              // node starts of the inner level below
  const BelowT* below;                          // per node of the inner level below
  std::uint64_t mip;                            // 1 with mips, else 0
};

// The children of the nodes of one level that start in blocks [first, last) of `starts`: each
// pointer lands on a node of the level below (a brick when kToBricks), prefixes (kPrefix) and
// counts add up; here[i] receives node i's slots and voxels. False when any node fails.
// Loop-invariant choices are template parameters, so that the inner loop has no branch on them.
template <bool kToBricks, bool kPrefix, class BelowT, class HereT>
bool check_children(const LevelInput<BelowT>& in, const LevelStarts& starts, std::size_t first,
                    std::size_t last, HereT* here) {
  using Value = decltype(HereT::slots);
  namespace nl = node_layout;
  const std::uint32_t* words = in.words;
  const std::uint16_t* brick_counts = in.brick_counts.data();
  const std::size_t bricks = in.brick_counts.size();
  bool all = true;
  for (std::size_t q = first; q < last; ++q) {
    const StartsBlock block = starts.block(q);
    std::uint64_t bits = block.bits;
    std::size_t i = block.rank;
    const std::uint64_t base = starts.begin() + 64 * q;
    for (; bits != 0; bits &= bits - 1, ++i) {
      const std::uint64_t w = base + static_cast<std::uint64_t>(std::countr_zero(bits));
      const std::uint32_t hdr = words[w];
      const std::uint32_t k = nl::child_count(hdr);
      std::uint64_t sum_v = in.mip, sum_n = 0;
      bool ok = true;
      for (std::uint32_t j = 0; j < k; ++j) {
        const std::uint64_t e =
            w + (kPrefix ? nl::prefix_entry(hdr, j) : nl::counts_first_child(hdr) + j);
        const std::uint32_t ptr = words[e];
        std::uint64_t c_slots, c_voxels;
        if constexpr (kToBricks) {
          if (ptr >= bricks) {
            ok = false;
            break;
          }
          const std::uint16_t bc = brick_counts[ptr];
          c_slots = bc & 0xff;
          c_voxels = bc >> 8;
        } else {
          const std::int64_t child = in.below_starts->find(ptr);
          if (child < 0) {
            ok = false;
            break;
          }
          const BelowT c = in.below[static_cast<std::size_t>(child)];
          c_slots = c.slots;
          c_voxels = c.voxels;
        }
        if constexpr (kPrefix) {
          if (nl::prefix_value(hdr, &words[e]) != sum_v - in.mip) ok = false;
        }
        sum_v += c_slots;
        sum_n += c_voxels;
      }
      if (ok) {
        if constexpr (kPrefix) {
          ok = nl::prefix_wide(hdr) == nl::prefix_needs_wide(sum_v);
        } else if (nl::count_escaped(hdr)) {
          const std::uint64_t stored = in.big_counts[words[w + nl::kEscapeWord]];
          ok = nl::count_needs_escape(stored) && stored == sum_v;
        } else {
          ok = nl::count_field(hdr) == sum_v;
        }
      }
      all &= ok;
      here[i] = {static_cast<Value>(sum_v), static_cast<Value>(sum_n)};  // exact: narrow_level
    }
  }
  return all;
}

constexpr std::size_t kGrain = 64;  // blocks of 64 words: 4096 words a task at least

}  // namespace

// True when `p` holds every invariant validate_reference checks. Decides only: the reference
// names the error. First the headers of every inner level (one sequential scan per level, the
// levels in parallel: node starts, sizes, escapes), then bottom-up per level a parallel pass
// over its nodes (pointers, counts, prefixes).
bool dag_structure_holds(const DagParts& p) {
  const std::uint32_t L = p.levels;
  if (L < kMinLevels || L > kMaxLevels) return false;
  if (p.index != IndexVariant::kCounts && p.index != IndexVariant::kPrefix) return false;
  if (p.level_nodes.size() != L - 1 || p.level_starts.size() != L - 2) return false;
  if (p.bricks.size() != p.level_nodes[L - 2]) return false;
  if (p.words.size() > 0xFFFFFFFFull) return false;
  if (p.voxel_count == 0 || p.level_nodes[0] != 1) return false;  // the reference decides these
  const bool prefix = p.index == IndexVariant::kPrefix;
  const std::uint64_t mip = p.mips ? 1 : 0;

  if (L == kMinLevels) {  // the root is the one brick
    return p.bricks.size() == 1 && brick_slot_count(p.bricks[0], p.mips) == p.slot_count &&
           static_cast<std::uint64_t>(std::popcount(p.bricks[0])) == p.voxel_count &&
           p.big_counts.empty();
  }
  // Level bounds: level d spans words [level_starts[d], level_starts[d + 1]), the last one up
  // to the end of the words.
  const std::size_t inner = L - 2;
  for (std::size_t d = 0; d < inner; ++d) {
    const std::uint64_t begin = p.level_starts[d];
    const std::uint64_t end = d + 1 == inner ? p.words.size() : p.level_starts[d + 1];
    if (begin > end || end > p.words.size() || (d == 0 && begin != 0)) return false;
  }
  std::atomic<bool> bad{false};
  // Headers of every inner level, the levels in parallel; bricks beside them: non-empty, their
  // slots and voxels (each at most 73) packed as slots | voxels << 8, 2 bytes a brick, so that
  // the parents' random reads stay in cache (the masks are 8).
  std::vector<LevelScan> scans(inner);
  const std::span<const std::uint64_t> bricks = p.bricks;
  HugePageVector<std::uint16_t> brick_counts(p.bricks.size());
  constexpr std::size_t kBrickTask = 1 << 16;
  const std::size_t brick_tasks = (bricks.size() + kBrickTask - 1) / kBrickTask;
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, inner + brick_tasks, 1),
      [&](auto r) {
        for (std::size_t t = r.begin(); t < r.end(); ++t) {
          if (t < inner) {
            const std::uint64_t end = t + 1 == inner ? p.words.size() : p.level_starts[t + 1];
            if (!scan_level(p, p.level_starts[t], end, p.level_nodes[t], scans[t]))
              bad.store(true, std::memory_order_relaxed);
            continue;
          }
          const std::size_t from = (t - inner) * kBrickTask;
          const std::size_t to = std::min(bricks.size(), from + kBrickTask);
          bool zero = false;
          for (std::size_t i = from; i < to; ++i) {
            const std::uint64_t mask = bricks[i];
            zero |= mask == 0;
            brick_counts[i] = static_cast<std::uint16_t>(brick_slot_count(mask, p.mips) |
                                                         std::popcount(mask) << 8);
          }
          if (zero) bad.store(true, std::memory_order_relaxed);
        }
      },
      tbb::simple_partitioner());
  if (bad.load()) return false;
  // Escapes: in word order (the levels top-down, each in word order) they index BIGC 0, 1, ...
  std::uint64_t escapes = 0;
  for (const LevelScan& s : scans) {
    if (s.escape_count != 0 && s.escape_first != escapes) return false;
    escapes += s.escape_count;
  }
  if (escapes != p.big_counts.size()) return false;
  if (prefix && !p.big_counts.empty()) return false;

  // Children, bottom-up. Per node of the inner level below (none for the brick level) and of
  // this level, narrow or wide; swapped after each level, so that their pages are allocated once.
  HugePageVector<Narrow> narrow_below, narrow_here;
  HugePageVector<Wide> wide_below, wide_here;
  const std::uint32_t* words = std::span<const std::uint32_t>(p.words).data();
  for (int d = static_cast<int>(inner) - 1; d >= 0; --d) {
    const bool to_bricks = d + 1 == static_cast<int>(inner);
    const LevelStarts& starts = scans[d].starts;
    const LevelStarts* below_starts = to_bricks ? nullptr : &scans[d + 1].starts;
    // One parallel pass over the level's nodes, with the loop-invariant choices (brick level,
    // prefix variant, entry widths) as template parameters.
    auto pass = [&](auto to_bricks_c, const auto* below, auto* here) {
      using BelowT = std::remove_cvref_t<decltype(*below)>;
      const LevelInput<BelowT> in{words, p.big_counts, brick_counts, below_starts, below, mip};
      auto run = [&](auto prefix_c) {
        tbb::parallel_for(
            tbb::blocked_range<std::size_t>(0, starts.block_count(), kGrain), [&](auto r) {
              if (!check_children<decltype(to_bricks_c)::value, decltype(prefix_c)::value>(
                      in, starts, r.begin(), r.end(), here))
                bad.store(true, std::memory_order_relaxed);
            });
      };
      prefix ? run(std::true_type{}) : run(std::false_type{});
    };
    const bool narrow = narrow_level(L, static_cast<std::uint32_t>(d));
    const bool narrow_below_level = narrow_level(L, static_cast<std::uint32_t>(d + 1));
    if (narrow) {
      narrow_here.resize(p.level_nodes[d]);  // every element is written by the pass
    } else {
      wide_here.resize(p.level_nodes[d]);
    }
    if (to_bricks) {  // the brick level's parents are narrow (L - d = 3)
      pass(std::true_type{}, narrow_below.data(), narrow_here.data());
    } else if (narrow) {
      pass(std::false_type{}, narrow_below.data(), narrow_here.data());
    } else if (narrow_below_level) {
      pass(std::false_type{}, narrow_below.data(), wide_here.data());
    } else {
      pass(std::false_type{}, wide_below.data(), wide_here.data());
    }
    if (bad.load()) return false;
    if (narrow) {
      narrow_below.swap(narrow_here);
    } else {
      wide_below.swap(wide_here);
    }
  }
  if (narrow_level(L, 0)) {
    return narrow_below.size() == 1 && narrow_below[0].slots == p.slot_count &&
           narrow_below[0].voxels == p.voxel_count;
  }
  return wide_below.size() == 1 && wide_below[0].slots == p.slot_count &&
         wide_below[0].voxels == p.voxel_count;
}

Result<void> Dag::validate() const {
  if (dag_structure_holds(p_)) return {};
  // Rare (a corrupt file or an empty DAG): the reference finds and names the first error.
  return dag_structure_reference(p_);
}

Result<void> Dag::validate_reference() const {
  return dag_structure_reference(p_);
}

}  // namespace voxdag
