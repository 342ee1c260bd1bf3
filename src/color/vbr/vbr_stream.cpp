// vbr_encode_stream: the vbr payload of a ColorStream, one standalone payload per block stitched
// into the sections of the whole payload (block_stitch.hpp; layouts v1 and v2 in docs/codecs.md).
#include <algorithm>

#include "color/block_stitch.hpp"
#include "vbr_codec.hpp"

namespace voxdag {
namespace {

using bytes::load_le;
using bytes::store_le;
using detail::PayloadSection;

static_assert(ColorStream::kMinBlockColors % kVbrMacroSize == 0);

// The weight bit stream of the vbr payload: batches' weights appended at any bit position.
class BitAppender {
 public:
  explicit BitAppender(PayloadSection& out) : out_(out) {}
  Result<void> append(const std::uint8_t* src, std::uint64_t bits) {
    if (acc_bits_ == 0) {  // byte aligned: whole bytes, then the tail
      if (auto r = out_.append(src, bits / 8); !r) return r;
      acc_ = bits % 8 ? src[bits / 8] & ((1u << bits % 8) - 1) : 0;
      acc_bits_ = bits % 8;
      return {};
    }
    std::uint8_t tmp[4096];
    std::size_t t = 0;
    for (std::uint64_t i = 0; i < (bits + 7) / 8; ++i) {
      const unsigned take = static_cast<unsigned>(std::min<std::uint64_t>(8, bits - 8 * i));
      acc_ |= static_cast<std::uint32_t>(src[i] & ((1u << take) - 1)) << acc_bits_;
      acc_bits_ += take;
      if (acc_bits_ >= 8) {
        tmp[t++] = static_cast<std::uint8_t>(acc_);
        acc_ >>= 8;
        acc_bits_ -= 8;
        if (t == sizeof tmp) {
          if (auto r = out_.append(tmp, t); !r) return r;
          t = 0;
        }
      }
    }
    return out_.append(tmp, t);
  }
  // The last partial byte and the zero padding.
  Result<void> finish() {
    std::uint8_t tail[1 + kVbrWeightPadding] = {};
    tail[0] = static_cast<std::uint8_t>(acc_);
    return out_.append(acc_bits_ ? tail : tail + 1, kVbrWeightPadding + (acc_bits_ ? 1 : 0));
  }

 private:
  PayloadSection& out_;
  std::uint32_t acc_ = 0;
  unsigned acc_bits_ = 0;
};

class VbrStitcher final : public detail::Stitcher {
 public:
  Result<void> open(bool spill, const std::filesystem::path& dir) override {
    for (PayloadSection* s : {&headers_, &colors_, &weights_})
      if (auto r = s->open(spill, dir); !r) return r;
    return {};
  }
  Result<void> add(std::span<const std::uint8_t> part, std::uint64_t colors) override {
    const std::uint8_t* p = part.data();
    if (header_.empty()) header_.assign(p, p + kVbrHeaderBytes);
    const std::uint64_t blocks = load_le<std::uint64_t>(p + 16);
    const std::uint64_t bits = load_le<std::uint64_t>(p + 24);
    const std::uint64_t macros = (colors + kVbrMacroSize - 1) / kVbrMacroSize;
    const std::uint8_t* mh = p + kVbrHeaderBytes;
    for (std::uint64_t m = 0; m < macros; ++m) {
      std::uint8_t e[16];
      store_le<std::uint64_t>(e, load_le<std::uint64_t>(mh + 16 * m) + blocks_);
      store_le<std::uint64_t>(e + 8, load_le<std::uint64_t>(mh + 16 * m + 8) + bits_);
      macro_.insert(macro_.end(), e, e + 16);
    }
    const std::uint8_t* hd = mh + 16 * macros;
    if (auto r = headers_.append(hd, 4 * blocks); !r) return r;
    if (auto r = colors_.append(hd + 4 * blocks, 4 * blocks); !r) return r;
    if (auto r = weight_bits_.append(hd + 8 * blocks, bits); !r) return r;
    blocks_ += blocks;
    bits_ += bits;
    return {};
  }
  Result<void> finish(std::uint64_t count, std::vector<std::uint8_t>& header,
                      std::vector<PayloadSection*>& sections) override {
    header = std::move(header_);
    store_le<std::uint64_t>(header.data() + 8, count);
    store_le<std::uint64_t>(header.data() + 16, blocks_);
    store_le<std::uint64_t>(header.data() + 24, bits_);
    header.insert(header.end(), macro_.begin(), macro_.end());
    if (auto r = weight_bits_.finish(); !r) return r;
    for (PayloadSection* s : {&headers_, &colors_, &weights_})
      if (auto r = s->flush(); !r) return r;
    sections = {&headers_, &colors_, &weights_};
    return {};
  }

 private:
  std::vector<std::uint8_t> header_, macro_;
  PayloadSection headers_, colors_, weights_;
  BitAppender weight_bits_{weights_};
  std::uint64_t blocks_ = 0, bits_ = 0;
};

// Versions 2 and 3 (the same header and directory): the parts' chunks are appended as they are
// (each is self-contained); the directory entries are rebased onto the whole payload's directory,
// whose size is known at finish.
class VbrStitcherV2 final : public detail::Stitcher {
 public:
  Result<void> open(bool spill, const std::filesystem::path& dir) override {
    return chunks_.open(spill, dir);
  }
  Result<void> add(std::span<const std::uint8_t> part, std::uint64_t colors) override {
    const std::uint8_t* p = part.data();
    if (header_.empty()) header_.assign(p, p + kVbr2HeaderBytes);
    const std::uint64_t macros = (colors + kVbrMacroSize - 1) / kVbrMacroSize;
    const std::uint64_t first = kVbr2HeaderBytes + 8 * macros;
    for (std::uint64_t m = 0; m < macros; ++m)
      dir_.push_back(load_le<std::uint64_t>(p + kVbr2HeaderBytes + 8 * m) - first + bytes_);
    const std::uint64_t n = part.size() - first - kVbrWeightPadding;
    if (auto r = chunks_.append(p + first, n); !r) return r;
    bytes_ += n;
    blocks_ += load_le<std::uint64_t>(p + 24);
    return {};
  }
  Result<void> finish(std::uint64_t count, std::vector<std::uint8_t>& header,
                      std::vector<PayloadSection*>& sections) override {
    header = std::move(header_);
    header.resize(kVbr2HeaderBytes + 8 * dir_.size());
    store_le<std::uint64_t>(header.data() + 8, count);
    store_le<std::uint64_t>(header.data() + 24, blocks_);
    for (std::size_t m = 0; m < dir_.size(); ++m)
      store_le<std::uint64_t>(header.data() + kVbr2HeaderBytes + 8 * m,
                              dir_[m] + kVbr2HeaderBytes + 8 * dir_.size());
    const std::uint8_t pad[kVbrWeightPadding] = {};
    if (auto r = chunks_.append(pad, sizeof pad); !r) return r;
    if (auto r = chunks_.flush(); !r) return r;
    sections = {&chunks_};
    return {};
  }

 private:
  std::vector<std::uint8_t> header_;
  std::vector<std::uint64_t> dir_;  // chunk offsets within the chunk section
  PayloadSection chunks_;
  std::uint64_t bytes_ = 0, blocks_ = 0;
};

// f(stitcher) with the stitcher of the payload version `options` asks for (v1 sections, or v2 /
// v3 chunks).
template <class F>
Result<EncodedPayload> with_stitcher(std::string_view options, F&& f) {
  auto parsed = parse_vbr_options(options);
  VOXDAG_RETURN_IF_ERROR(parsed);
  if (parsed->version >= 2) {
    VbrStitcherV2 stitcher;
    return f(stitcher);
  }
  VbrStitcher stitcher;
  return f(stitcher);
}

}  // namespace

Result<EncodedPayload> vbr_encode_stream(const ColorCodec& vbr,
                                         std::shared_ptr<const ColorStream> colors,
                                         std::string_view options,
                                         const StreamEncodeSettings& settings) {
  return with_stitcher(options, [&](detail::Stitcher& stitcher) {
    return detail::encode_blocks_stitched(vbr, std::move(colors), options, settings, stitcher);
  });
}

Result<EncodedPayload> vbr_encode_range(const ColorCodec& vbr,
                                        std::shared_ptr<const ColorStream> range,
                                        std::uint64_t total, std::string_view options,
                                        const StreamEncodeSettings& settings,
                                        const RangeCollective& collective) {
  return with_stitcher(options, [&](detail::Stitcher& stitcher) {
    return detail::encode_range_stitched(vbr, std::move(range), total, options, settings,
                                         collective, stitcher);
  });
}

}  // namespace voxdag
