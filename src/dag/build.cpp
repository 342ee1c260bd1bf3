// Dag::build — bottom-up construction of the minimal DAG, one hash table per level.
//
// Level by level from the bricks up: the voxels (sorted by Morton code) are grouped into 4x4x4
// brick masks; consecutive cells with the same parent are grouped into a candidate node (child mask
// + the ids of its children's unique nodes); candidates are hashed in parallel and deduplicated in
// first-seen order. Since each candidate refers to unique children by id, equal ids mean equal
// subtrees, so one table per level gives the exactly minimal DAG. The final layout is written
// top-down.
#include <bit>
#include <cstring>

#include <fmt/format.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tsl/robin_map.h>
#include <tsl/robin_set.h>
#include <xxhash.h>

#include "voxdag/dag.hpp"

namespace voxdag {
namespace {

// Candidate or unique nodes of one level, stored flat: content[offset[i] .. offset[i+1]) is
// (mask, child id...) of node i.
struct NodeList {
  std::vector<std::uint32_t> content;
  std::vector<std::uint64_t> offset{0};

  std::size_t size() const { return offset.size() - 1; }
  std::span<const std::uint32_t> node(std::size_t i) const {
    return {content.data() + offset[i], content.data() + offset[i + 1]};
  }
};

std::uint64_t hash_words(std::span<const std::uint32_t> w) {
  return XXH3_64bits(w.data(), w.size_bytes());
}

// Lookup key: a candidate node's words. The table stores unique node ids; both hash alike.
struct Key {
  std::span<const std::uint32_t> words;
};
struct Hash {
  using is_transparent = void;
  const std::vector<std::uint64_t>* hashes;
  std::size_t operator()(std::uint32_t id) const { return (*hashes)[id]; }
  std::size_t operator()(const Key& k) const { return hash_words(k.words); }
};
struct Equal {
  using is_transparent = void;
  const NodeList* unique;
  bool operator()(std::uint32_t a, std::uint32_t b) const { return a == b; }
  bool operator()(const Key& k, std::uint32_t id) const {
    const auto w = unique->node(id);
    return w.size() == k.words.size() && std::equal(w.begin(), w.end(), k.words.begin());
  }
  bool operator()(std::uint32_t id, const Key& k) const { return (*this)(k, id); }
};

// Deduplicates the nodes of one level. Returns, per candidate, the id of its unique node; fills
// `unique` with the distinct nodes in first-seen order.
std::vector<std::uint32_t> dedup_level(const NodeList& candidates, NodeList& unique) {
  const std::size_t n = candidates.size();
  std::vector<std::uint64_t> hashes(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) hashes[i] = hash_words(candidates.node(i));
  });

  std::vector<std::uint64_t> unique_hashes;
  tsl::robin_set<std::uint32_t, Hash, Equal> table(n / 2 + 16, Hash{&unique_hashes},
                                                   Equal{&unique});

  std::vector<std::uint32_t> ids(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto words = candidates.node(i);
    const auto it = table.find(Key{words}, hashes[i]);
    if (it != table.end()) {
      ids[i] = *it;
      continue;
    }
    const auto id = static_cast<std::uint32_t>(unique.size());
    unique.content.insert(unique.content.end(), words.begin(), words.end());
    unique.offset.push_back(unique.content.size());
    unique_hashes.push_back(hashes[i]);
    table.insert(id);
    ids[i] = id;
  }
  return ids;
}

}  // namespace

Result<Dag> Dag::build(const VoxelSet& voxels, const DagBuildSettings& settings) {
  if (!voxels.is_normalized()) {
    return fail(ErrorCode::kInvalidArgument,
                "voxel set is not normalized (sorted, unique, in grid)");
  }
  std::optional<tbb::global_control> threads;
  if (settings.threads > 0) {
    threads.emplace(tbb::global_control::max_allowed_parallelism, settings.threads);
  }
  const std::uint32_t L = voxels.levels;
  DagParts p;
  p.levels = L;
  p.index = settings.index;
  p.mips = settings.mips;
  p.voxel_count = voxels.size();
  p.level_nodes.assign(L - 1, 0);
  p.level_starts.assign(L - 2, 0);
  if (voxels.empty()) return Dag(std::move(p));

  const auto& codes = voxels.codes;
  const std::uint64_t total_steps = L;
  if (!report(settings.progress, "dag", 0, total_steps)) {
    return fail(ErrorCode::kInterrupted, "interrupted");
  }

  // Brick level: cell codes and masks, then unique masks.
  std::vector<std::uint64_t> cells;  // cell codes of the current level's items
  std::vector<std::uint64_t> masks;
  for (std::size_t i = 0; i < codes.size(); ++i) {
    const std::uint64_t cell = codes[i] >> 6;
    if (cells.empty() || cells.back() != cell) {
      cells.push_back(cell);
      masks.push_back(0);
    }
    masks.back() |= 1ull << (codes[i] & 63);
  }
  std::vector<std::uint32_t> ids(masks.size());
  {
    // std::hash of an integer is the identity, which clusters badly in a power-of-two table.
    struct MaskHash {
      std::size_t operator()(std::uint64_t m) const { return XXH3_64bits(&m, sizeof m); }
    };
    tsl::robin_map<std::uint64_t, std::uint32_t, MaskHash> table(masks.size() / 2 + 16);
    for (std::size_t i = 0; i < masks.size(); ++i) {
      const auto [it, inserted] =
          table.try_emplace(masks[i], static_cast<std::uint32_t>(p.bricks.size()));
      if (inserted) p.bricks.push_back(masks[i]);
      ids[i] = it->second;
    }
  }
  masks = {};
  p.level_nodes[L - 2] = p.bricks.size();
  std::vector<std::uint64_t> child_v(p.bricks.size());
  for (std::size_t i = 0; i < p.bricks.size(); ++i) {
    child_v[i] = brick_slot_count(p.bricks[i], settings.mips);
  }

  // Inner levels, bottom-up. unique[d] holds the distinct nodes of level d.
  std::vector<NodeList> unique(L - 2);
  std::vector<std::vector<std::uint64_t>> level_v(L - 1);
  level_v[L - 2] = std::move(child_v);
  for (int d = static_cast<int>(L) - 3; d >= 0; --d) {
    NodeList candidates;
    std::vector<std::uint64_t> parent_cells;
    candidates.content.reserve(cells.size() + cells.size() / 2);
    candidates.offset.reserve(cells.size() / 2 + 2);
    std::size_t mask_pos = 0;
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const std::uint64_t parent = cells[i] >> 3;
      if (parent_cells.empty() || parent_cells.back() != parent) {
        if (!parent_cells.empty()) candidates.offset.push_back(candidates.content.size());
        parent_cells.push_back(parent);
        mask_pos = candidates.content.size();
        candidates.content.push_back(0);
      }
      candidates.content[mask_pos] |= 1u << (cells[i] & 7);
      candidates.content.push_back(ids[i]);
    }
    candidates.offset.push_back(candidates.content.size());
    ids = dedup_level(candidates, unique[d]);
    cells = std::move(parent_cells);

    const NodeList& u = unique[d];
    std::vector<std::uint64_t>& v = level_v[d];
    v.resize(u.size());
    const auto& below = level_v[d + 1];
    for (std::size_t i = 0; i < u.size(); ++i) {
      const auto w = u.node(i);
      std::uint64_t sum = settings.mips ? 1 : 0;
      for (std::size_t k = 1; k < w.size(); ++k) sum += below[w[k]];
      v[i] = sum;
    }
    p.level_nodes[d] = u.size();
    if (!report(settings.progress, "dag", L - 1 - d, total_steps)) {
      return fail(ErrorCode::kInterrupted, "interrupted");
    }
  }
  p.slot_count = level_v[0][0];

  // Layout, top-down: node sizes give word offsets; then write headers, pointers and counts.
  const bool prefix = settings.index == IndexVariant::kPrefix;
  std::vector<std::vector<std::uint32_t>> offsets(L - 2);
  std::uint64_t pos = 0;
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    p.level_starts[d] = pos;
    const NodeList& u = unique[d];
    offsets[d].resize(u.size());
    for (std::size_t i = 0; i < u.size(); ++i) {
      if (pos > 0xFFFFFFFFull) {
        return fail(ErrorCode::kTooLarge, "DAG exceeds 2^32 words (16 GiB); 32-bit pointers");
      }
      offsets[d][i] = static_cast<std::uint32_t>(pos);
      const std::uint64_t children = u.node(i).size() - 1;
      const bool wide = level_v[d][i] > 0xFFFFFFFFull;
      if (prefix) {
        pos += 1 + children * (wide ? 3 : 2);
      } else {
        pos += 1 + (level_v[d][i] >= kCountEscape ? 1 : 0) + children;
      }
    }
  }
  p.words.reserve(pos);
  for (std::uint32_t d = 0; d + 2 < L; ++d) {
    const NodeList& u = unique[d];
    const bool last_inner = d + 3 == L;
    const auto& below = level_v[d + 1];
    for (std::size_t i = 0; i < u.size(); ++i) {
      const auto w = u.node(i);
      const std::uint32_t mask = w[0];
      const std::uint64_t v = level_v[d][i];
      auto pointer = [&](std::uint32_t child) {
        return last_inner ? child : offsets[d + 1][child];
      };
      if (prefix) {
        const bool wide = v > 0xFFFFFFFFull;
        p.words.push_back(mask | (wide ? 1u << 8 : 0u));
        std::uint64_t run = 0;
        for (std::size_t k = 1; k < w.size(); ++k) {
          p.words.push_back(pointer(w[k]));
          p.words.push_back(static_cast<std::uint32_t>(run));
          if (wide) p.words.push_back(static_cast<std::uint32_t>(run >> 32));
          run += below[w[k]];
        }
      } else {
        if (v >= kCountEscape) {
          p.words.push_back(mask | kCountEscape << 8);
          p.words.push_back(static_cast<std::uint32_t>(p.big_counts.size()));
          p.big_counts.push_back(v);
        } else {
          p.words.push_back(mask | static_cast<std::uint32_t>(v) << 8);
        }
        for (std::size_t k = 1; k < w.size(); ++k) p.words.push_back(pointer(w[k]));
      }
    }
  }
  report(settings.progress, "dag", total_steps, total_steps);
  return Dag(std::move(p));
}

}  // namespace voxdag
