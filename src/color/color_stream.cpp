// build_color_stream / ColorStreamBuilder — the depth-first color order, with optional mip colors.
#include "voxdag/codec.hpp"

namespace voxdag {

// One pass in Morton order with one open node per level 0..L-1 (L-1: the 2x2x2 sub-cube).
// Opening a node reserves its slot; closing it writes the mean and folds its sum into the parent.
ColorStreamBuilder::ColorStreamBuilder(std::uint32_t levels, bool mips)
    : levels_(levels), mips_(mips) {}

void ColorStreamBuilder::close_to(std::uint32_t d) {
  while (depth_ > d) {
    --depth_;
    out_[open_[depth_].slot] = open_[depth_].acc.mean();
    if (depth_ > 0) open_[depth_ - 1].acc.add(open_[depth_].acc);
  }
}

void ColorStreamBuilder::add(std::span<const std::uint64_t> codes, std::span<const Rgb8> colors) {
  if (!mips_) {
    out_.insert(out_.end(), colors.begin(), colors.end());
    return;
  }
  const std::uint32_t L = levels_;
  for (std::size_t i = 0; i < codes.size(); ++i) {
    const std::uint64_t code = codes[i];
    std::uint32_t keep = 0;  // levels shared with the previous voxel
    if (any_) {
      while (keep < L && (code >> 3 * (L - keep)) == (prev_ >> 3 * (L - keep))) ++keep;
    }
    close_to(keep);
    while (depth_ < L) {
      open_[depth_].slot = out_.size();
      open_[depth_].acc = {};
      out_.push_back({});
      ++depth_;
    }
    out_.push_back(colors[i]);
    open_[L - 1].acc.add(colors[i]);
    prev_ = code;
    any_ = true;
  }
}

std::vector<Rgb8> ColorStreamBuilder::finish() {
  close_to(0);
  return std::move(out_);
}

std::vector<Rgb8> build_color_stream(const VoxelSet& voxels, bool mips) {
  if (!mips) return voxels.colors;
  ColorStreamBuilder b(voxels.levels, mips);
  b.add(voxels.codes, voxels.colors);
  return b.finish();
}

}  // namespace voxdag
