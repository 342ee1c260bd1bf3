// build_color_stream / ColorStreamBuilder / ColorStream — the depth-first color order, with
// optional mip colors, in memory blocks or spilled to a temporary file.
#include <algorithm>
#include <cstring>

#include <fmt/format.h>
#include <xxhash.h>

#include "voxdag/color_stream.hpp"

namespace voxdag {
namespace {

std::span<const std::uint8_t> as_bytes(std::span<const Rgb8> c) {
  static_assert(sizeof(Rgb8) == 3);
  return {reinterpret_cast<const std::uint8_t*>(c.data()), c.size() * sizeof(Rgb8)};
}

}  // namespace

// ---- ColorStream ------------------------------------------------------------------------------

ColorStream::ColorStream(std::vector<Rgb8> colors) : size_(colors.size()) {
  constexpr std::uint64_t kB = kBlockColors;
  if (colors.size() <= kB) {
    if (!colors.empty()) blocks_.push_back(std::move(colors));
    return;
  }
  for (std::uint64_t first = 0; first < colors.size(); first += kB) {
    const auto n = std::min<std::uint64_t>(kB, colors.size() - first);
    blocks_.emplace_back(colors.begin() + first, colors.begin() + first + n);
  }
}

std::uint64_t ColorStream::spilled_bytes() const {
  return file_ ? file_->size() : 0;
}

ColorStream ColorStream::borrow(std::vector<Borrowed> ranges, std::uint64_t block_colors) {
  ColorStream s;
  s.block_ = std::max<std::uint64_t>(1, (block_colors + kMinBlockColors - 1) / kMinBlockColors) *
             kMinBlockColors;
  for (const Borrowed& b : ranges) {
    s.borrowed_first_.push_back(s.size_);
    s.size_ += b.colors();
  }
  s.borrowed_ = std::move(ranges);
  return s;
}

Result<void> ColorStream::for_each_borrowed_block(
    const std::function<Result<void>(std::uint64_t, std::span<const Rgb8>)>& fn) const {
  std::unique_ptr<XXH3_state_t, decltype(&XXH3_freeState)> state(XXH3_createState(),
                                                                 &XXH3_freeState);
  XXH3_64bits_reset(state.get());
  std::size_t r = 0;     // the range being read
  std::uint64_t at = 0;  // its colors read so far
  // Checks and leaves every range read whole (empty ones included).
  auto close_ranges = [&]() -> Result<void> {
    while (r < borrowed_.size() && at == borrowed_[r].colors()) {
      const Borrowed& b = borrowed_[r];
      if (XXH3_64bits_digest(state.get()) != b.checksum)
        return fail(ErrorCode::kChecksum,
                    fmt::format("{} checksum mismatch ({} colors at byte {})", b.what, b.colors(),
                                b.offset),
                    b.name, static_cast<std::int64_t>(b.offset));
      ++r;
      at = 0;
      XXH3_64bits_reset(state.get());
    }
    return {};
  };
  // Takes n colors of range r from `at` (hashed); returns their bytes.
  auto take = [&](std::uint64_t n) {
    const Borrowed& b = borrowed_[r];
    const std::uint8_t* p = b.bytes.data() + 3 * at;
    XXH3_64bits_update(state.get(), p, 3 * n);
    at += n;
    return p;
  };
  auto release = [&](const Borrowed& b, const std::uint8_t* p, std::uint64_t n) {
    if (b.file) b.file->release(static_cast<std::uint64_t>(p - b.file->bytes().data()), 3 * n);
  };
  VOXDAG_RETURN_IF_ERROR(close_ranges());
  std::vector<Rgb8> buf;
  for (std::uint64_t first = 0; first < size_; first += block_) {
    const std::uint64_t n = std::min(block_, size_ - first);
    if (borrowed_[r].colors() - at >= n) {  // inside one range: its own bytes
      const Borrowed& b = borrowed_[r];
      const std::uint8_t* p = take(n);
      auto res = fn(first, std::span<const Rgb8>(reinterpret_cast<const Rgb8*>(p), n));
      release(b, p, n);
      VOXDAG_RETURN_IF_ERROR(res);
    } else {  // across ranges: gathered
      buf.resize(n);
      for (std::uint64_t got = 0; got < n;) {
        const Borrowed& b = borrowed_[r];
        const std::uint64_t k = std::min(n - got, b.colors() - at);
        const std::uint8_t* p = take(k);
        std::memcpy(buf.data() + got, p, 3 * k);
        release(b, p, k);
        got += k;
        VOXDAG_RETURN_IF_ERROR(close_ranges());
      }
      VOXDAG_RETURN_IF_ERROR(fn(first, buf));
    }
    VOXDAG_RETURN_IF_ERROR(close_ranges());
  }
  return {};
}

Result<void> ColorStream::read(std::uint64_t first, std::span<Rgb8> out) const {
  if (file_) {
    return file_->read_at(first * sizeof(Rgb8),
                          {reinterpret_cast<std::uint8_t*>(out.data()), out.size() * sizeof(Rgb8)});
  }
  std::uint64_t done = 0;
  while (done < out.size()) {
    const std::uint64_t i = first + done;
    std::span<const Rgb8> src;
    if (!borrowed_.empty()) {
      const std::size_t r = static_cast<std::size_t>(
          std::upper_bound(borrowed_first_.begin(), borrowed_first_.end(), i) -
          borrowed_first_.begin() - 1);
      const Borrowed& b = borrowed_[r];
      src = std::span<const Rgb8>(reinterpret_cast<const Rgb8*>(b.bytes.data()), b.colors())
                .subspan(i - borrowed_first_[r]);
    } else {
      src = std::span<const Rgb8>(blocks_[i / block_]).subspan(i % block_);
    }
    const std::uint64_t k = std::min<std::uint64_t>(src.size(), out.size() - done);
    std::copy_n(src.begin(), k, out.begin() + done);
    done += k;
  }
  return {};
}

Result<void> ColorStream::for_each_block(
    const std::function<Result<void>(std::uint64_t, std::span<const Rgb8>)>& fn) const {
  if (!borrowed_.empty()) return for_each_borrowed_block(fn);
  if (!file_) {
    std::uint64_t first = 0;
    for (const auto& b : blocks_) {
      if (auto r = fn(first, b); !r) return r;
      first += b.size();
    }
    return {};
  }
  std::vector<Rgb8> buf(std::min(block_, size_));
  for (std::uint64_t first = 0; first < size_; first += block_) {
    const auto n = std::min(block_, size_ - first);
    std::span<std::uint8_t> bytes(reinterpret_cast<std::uint8_t*>(buf.data()), n * sizeof(Rgb8));
    if (auto r = file_->read_at(first * sizeof(Rgb8), bytes); !r) return r;
    if (auto r = fn(first, std::span<const Rgb8>(buf.data(), n)); !r) return r;
  }
  return {};
}

Result<std::vector<Rgb8>> ColorStream::to_vector() const {
  std::vector<Rgb8> out;
  out.reserve(size_);
  auto r = for_each_block([&](std::uint64_t, std::span<const Rgb8> c) -> Result<void> {
    out.insert(out.end(), c.begin(), c.end());
    return {};
  });
  VOXDAG_RETURN_IF_ERROR(r);
  return out;
}

// ---- ColorStreamBuilder -----------------------------------------------------------------------

// One pass in Morton order with one open node per level 0..L-1 (L-1: the 2x2x2 sub-cube).
// Opening a node reserves its slot; closing it writes the mean and folds its sum into the parent.
ColorStreamBuilder::ColorStreamBuilder(std::uint32_t levels, bool mips, std::uint64_t block_colors)
    : levels_(levels),
      mips_(mips),
      block_(std::max<std::uint64_t>(1, (block_colors + ColorStream::kMinBlockColors - 1) /
                                            ColorStream::kMinBlockColors) *
             ColorStream::kMinBlockColors) {}

void ColorStreamBuilder::push(Rgb8 c) {
  if (blocks_.empty() || blocks_.back().size() == block_) {
    blocks_.emplace_back();
    blocks_.back().reserve(block_);
  }
  blocks_.back().push_back(c);
  ++size_;
}

void ColorStreamBuilder::set(std::uint64_t slot, Rgb8 c) {
  const std::uint64_t b = slot / block_;
  if (b >= flushed_) {
    blocks_[b][slot % block_] = c;
    return;
  }
  if (error_.code != ErrorCode::kOk) return;
  const std::uint8_t bytes[3] = {c.r, c.g, c.b};
  if (auto r = file_->write_at(slot * sizeof(Rgb8), bytes); !r) error_ = r.error();
}

// Appends every block before the last one not yet in the file and frees it (spilled builders
// only). The last block, full or not, stays: appends go there or after it.
Result<void> ColorStreamBuilder::flush_full_blocks() {
  while (flushed_ + 1 < blocks_.size()) {
    if (auto r = file_->append(as_bytes(blocks_[flushed_])); !r) {
      error_ = r.error();
      return r;
    }
    std::vector<Rgb8>().swap(blocks_[flushed_]);
    ++flushed_;
  }
  return {};
}

Result<void> ColorStreamBuilder::spill(const std::filesystem::path& dir) {
  if (file_) return {};
  auto f = SpillFile::create(dir);
  VOXDAG_RETURN_IF_ERROR(f);
  file_ = std::move(*f);
  return flush_full_blocks();
}

std::uint64_t ColorStreamBuilder::memory_bytes() const {
  std::uint64_t n = 0;
  for (std::uint64_t b = flushed_; b < blocks_.size(); ++b)
    n += blocks_[b].capacity() * sizeof(Rgb8);
  return n;
}

void ColorStreamBuilder::close_to(std::uint32_t d) {
  while (depth_ > d) {
    --depth_;
    set(open_[depth_].slot, open_[depth_].acc.mean());
    if (depth_ > 0) open_[depth_ - 1].acc.add(open_[depth_].acc);
  }
}

Result<void> ColorStreamBuilder::add(std::span<const std::uint64_t> codes,
                                     std::span<const Rgb8> colors) {
  if (!mips_) {
    for (std::size_t i = 0; i < colors.size();) {
      if (blocks_.empty() || blocks_.back().size() == block_) {
        blocks_.emplace_back();
        blocks_.back().reserve(block_);
        if (file_) {  // the full blocks before the new one
          if (auto r = flush_full_blocks(); !r) return r;
        }
      }
      auto& b = blocks_.back();
      const std::size_t n = std::min<std::size_t>(block_ - b.size(), colors.size() - i);
      b.insert(b.end(), colors.begin() + i, colors.begin() + i + n);
      size_ += n;
      i += n;
    }
  } else {
    const std::uint32_t L = levels_;
    for (std::size_t i = 0; i < codes.size(); ++i) {
      const std::uint64_t code = codes[i];
      std::uint32_t keep = 0;  // levels shared with the previous voxel
      if (any_) {
        while (keep < L && (code >> 3 * (L - keep)) == (prev_ >> 3 * (L - keep))) ++keep;
      }
      close_to(keep);
      while (depth_ < L) {
        open_[depth_].slot = size_;
        open_[depth_].acc = {};
        push({});
        ++depth_;
      }
      push(colors[i]);
      open_[L - 1].acc.add(colors[i]);
      prev_ = code;
      any_ = true;
    }
  }
  if (file_) {
    if (auto r = flush_full_blocks(); !r) return r;
  }
  if (error_.code != ErrorCode::kOk) return tl::unexpected(error_);
  return {};
}

Result<ColorStream> ColorStreamBuilder::finish_stream() {
  close_to(0);
  if (error_.code != ErrorCode::kOk) return tl::unexpected(error_);
  ColorStream s;
  s.size_ = size_;
  s.block_ = block_;
  if (file_) {
    VOXDAG_RETURN_IF_ERROR(flush_full_blocks());
    if (flushed_ < blocks_.size()) {  // the last block
      VOXDAG_RETURN_IF_ERROR(file_->append(as_bytes(blocks_.back())));
    }
    blocks_.clear();
    s.file_ = std::move(file_);
  } else {
    s.blocks_ = std::move(blocks_);
  }
  return s;
}

std::vector<Rgb8> ColorStreamBuilder::finish() {
  close_to(0);
  std::vector<Rgb8> out;
  if (blocks_.size() == 1) return std::move(blocks_[0]);
  out.reserve(size_);
  for (auto& b : blocks_) {
    out.insert(out.end(), b.begin(), b.end());
    std::vector<Rgb8>().swap(b);
  }
  return out;
}

std::vector<Rgb8> build_color_stream(const VoxelSet& voxels, bool mips) {
  if (!mips) return voxels.colors;
  ColorStreamBuilder b(voxels.levels, mips);
  (void)b.add(voxels.codes, voxels.colors);  // cannot fail in memory
  return b.finish();
}

}  // namespace voxdag
