// Batch color lookup and the chunked voxel cursor (voxdag/batch.hpp).
#include "voxdag/batch.hpp"

#include <array>
#include <bit>
#include <cassert>

#include <fmt/format.h>

#include "voxdag/morton.hpp"
#include "voxdag/dag_view.hpp"

namespace voxdag {
namespace {

template <class T>
Result<std::uint64_t> lookup_impl(const Scene& scene, std::span<const T> xyz,
                                  std::optional<std::uint32_t> level, std::span<Rgb8> colors,
                                  std::span<std::uint8_t> occupied) {
  const std::size_t n = occupied.size();
  if (xyz.size() != 3 * n) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("lookup: {} coordinates for {} cells (3 per cell)", xyz.size(), n));
  }
  if (!colors.empty() && colors.size() != n) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("lookup: room for {} colors for {} cells", colors.size(), n));
  }
  const Dag& dag = scene.dag();
  const std::uint32_t levels = dag.levels();
  const std::uint32_t lv = level.value_or(levels);
  if (lv > levels) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("lookup: level {} above the scene's {} levels", lv, levels));
  }
  if (lv < levels && !dag.mips()) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("lookup: level {} is an inner level; node colors need a scene built "
                            "with mips",
                            lv));
  }
  const auto limit = static_cast<std::int64_t>(1) << lv;
  const ColorDecoder& decoder = scene.colors();
  const bool want_colors = !colors.empty();
  std::uint64_t found = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto x = static_cast<std::int64_t>(xyz[3 * i]);
    const auto y = static_cast<std::int64_t>(xyz[3 * i + 1]);
    const auto z = static_cast<std::int64_t>(xyz[3 * i + 2]);
    std::optional<std::uint64_t> slot;
    if (x >= 0 && y >= 0 && z >= 0 && x < limit && y < limit && z < limit) {
      slot = dag.node_index(lv, static_cast<std::uint32_t>(x), static_cast<std::uint32_t>(y),
                            static_cast<std::uint32_t>(z));
    }
    occupied[i] = slot.has_value();
    found += slot.has_value();
    if (want_colors) colors[i] = slot ? decoder.at(*slot) : Rgb8{0, 0, 0};
  }
  return found;
}

// Coordinates of the 64 voxels of a brick, by Morton index inside it.
constexpr std::array<std::array<std::uint8_t, 3>, 64> kBrickOffsets = [] {
  std::array<std::array<std::uint8_t, 3>, 64> t{};
  for (std::uint32_t i = 0; i < 64; ++i) {
    const auto c = morton_decode3(i);
    t[i] = {static_cast<std::uint8_t>(c.x), static_cast<std::uint8_t>(c.y),
            static_cast<std::uint8_t>(c.z)};
  }
  return t;
}();

}  // namespace

Result<std::uint64_t> lookup_colors(const Scene& scene, std::span<const std::int64_t> xyz,
                                    std::optional<std::uint32_t> level, std::span<Rgb8> colors,
                                    std::span<std::uint8_t> occupied) {
  return lookup_impl(scene, xyz, level, colors, occupied);
}

Result<std::uint64_t> lookup_colors(const Scene& scene, std::span<const std::int32_t> xyz,
                                    std::optional<std::uint32_t> level, std::span<Rgb8> colors,
                                    std::span<std::uint8_t> occupied) {
  return lookup_impl(scene, xyz, level, colors, occupied);
}

VoxelCursor::VoxelCursor(const Scene& scene) : scene_(&scene), total_(scene.dag().voxel_count()) {
  stack_.reserve(scene.dag().levels());
}

template <class View>
std::size_t VoxelCursor::walk(const View& view, std::size_t max, std::uint32_t* xyz,
                              std::uint64_t* slots) {
  const std::uint32_t levels = view.levels();
  const std::uint64_t mip = view.mips() ? 1 : 0;
  auto start_brick = [&](std::uint64_t mask, std::uint64_t prefix) {
    brick_bits_ = mask;
    brick_sub_ = 8;
    slot_ += mip;  // the brick's own slot
    const auto c = morton_decode3(prefix << 6);
    brick_xyz_[0] = c.x;
    brick_xyz_[1] = c.y;
    brick_xyz_[2] = c.z;
  };
  if (!started_) {
    started_ = true;
    if (total_ == 0) return 0;
    if (levels == 2) {
      start_brick(view.brick(view.root()), 0);
    } else {
      stack_.push_back({view.root(), 0, 0, view.child_mask(view.root())});
      slot_ += mip;
    }
  }
  std::size_t n = 0;
  while (n < max) {
    if (brick_bits_ != 0) {
      while (brick_bits_ != 0 && n < max) {
        const auto bit = static_cast<std::uint32_t>(std::countr_zero(brick_bits_));
        brick_bits_ &= brick_bits_ - 1;
        const std::uint32_t sub = bit >> 3;
        if (sub != brick_sub_) {
          slot_ += mip;  // the 2x2x2 sub-cube's slot
          brick_sub_ = sub;
        }
        if (xyz) {
          const auto& o = kBrickOffsets[bit];
          xyz[3 * n] = brick_xyz_[0] + o[0];
          xyz[3 * n + 1] = brick_xyz_[1] + o[1];
          xyz[3 * n + 2] = brick_xyz_[2] + o[2];
        }
        if (slots) slots[n] = slot_;
        ++slot_;
        ++n;
      }
      continue;
    }
    if (stack_.empty()) break;
    Frame& f = stack_.back();
    if (f.remaining == 0) {
      stack_.pop_back();
      continue;
    }
    const auto c = static_cast<std::uint32_t>(std::countr_zero(f.remaining));
    f.remaining &= f.remaining - 1;
    const auto child = view.child_at(f.node, view.child_mask(f.node), c);
    const std::uint64_t prefix = f.prefix << 3 | c;
    const std::uint32_t depth = f.depth + 1;
    if (depth + 2 == levels) {
      start_brick(view.brick(child), prefix);
    } else {
      stack_.push_back({child, depth, prefix, view.child_mask(child)});
      slot_ += mip;
    }
  }
  done_ += n;
  return n;
}

std::size_t VoxelCursor::next(std::size_t max, std::span<std::uint32_t> xyz,
                              std::span<Rgb8> colors) {
  assert(xyz.empty() || xyz.size() >= 3 * max);
  assert(colors.empty() || colors.size() >= max);
  const Dag& dag = scene_->dag();
  const bool want_colors = !colors.empty();
  const bool mips = dag.mips();
  if (want_colors && mips && slots_.size() < max) slots_.resize(max);
  std::uint64_t* slots = want_colors && mips ? slots_.data() : nullptr;
  const std::uint64_t first_slot = slot_;  // leaf colors: the piece's slots start here
  std::uint32_t* out = xyz.empty() ? nullptr : xyz.data();
  const std::size_t n =
      visit_view(dag, [&](const auto& view) { return walk(view, max, out, slots); });
  if (!want_colors || n == 0) return n;
  const ColorDecoder& decoder = scene_->colors();
  if (!mips) {
    decoder.decode(first_slot, colors.first(n));
    return n;
  }
  // mips: increasing slots with the inner nodes' slots between them. Decode the range when it is
  // not much longer than the piece, else one color at a time.
  const std::uint64_t lo = slots_[0], span = slots_[n - 1] - lo + 1;
  if (span <= 4 * static_cast<std::uint64_t>(n) + 64) {
    range_.resize(span);
    decoder.decode(lo, range_);
    for (std::size_t i = 0; i < n; ++i) colors[i] = range_[slots_[i] - lo];
  } else {
    for (std::size_t i = 0; i < n; ++i) colors[i] = decoder.at(slots_[i]);
  }
  return n;
}

}  // namespace voxdag
