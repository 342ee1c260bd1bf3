// encode_color_stream / EncodedPayload: a color stream encoded a block of colors at a time, the
// pieces stitched into the payload encode_colors() would give (see codec.hpp). The stitching
// knows the vbr and bc1 layouts (vbr_codec.hpp): each block of colors is encoded as a standalone
// payload of whole vbr macro blocks / bc1 blocks, whose sections are appended to the sections of
// the whole payload.
#include <algorithm>
#include <cstring>

#include <fmt/format.h>

#include "vbr_codec.hpp"
#include "voxdag/codec.hpp"

namespace voxdag {
namespace {

using codec_bytes::load;
using codec_bytes::store;

static_assert(ColorStream::kBlockColors % kVbrMacroSize == 0);

// A growing section of the payload: in memory, or appended to a temporary file through a
// bounded buffer.
class Section {
 public:
  Result<void> open(bool spill, const std::filesystem::path& dir) {
    if (!spill) return {};
    auto f = SpillFile::create(dir);
    if (!f) return tl::unexpected(f.error());
    file_ = std::move(*f);
    return {};
  }
  Result<void> append(const std::uint8_t* p, std::size_t n) {
    buf_.insert(buf_.end(), p, p + n);
    if (file_ && buf_.size() >= kFlush) return flush();
    return {};
  }
  Result<void> flush() {
    if (!file_ || buf_.empty()) return {};
    auto r = file_->append(buf_);
    buf_.clear();
    return r;
  }
  std::vector<std::uint8_t>& memory() { return buf_; }
  std::shared_ptr<SpillFile> file() { return file_; }

 private:
  static constexpr std::size_t kFlush = 4 << 20;
  std::vector<std::uint8_t> buf_;
  std::shared_ptr<SpillFile> file_;
};

// The weight bit stream of the vbr payload: batches' weights appended at any bit position.
class BitAppender {
 public:
  explicit BitAppender(Section& out) : out_(out) {}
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
  Section& out_;
  std::uint32_t acc_ = 0;
  unsigned acc_bits_ = 0;
};

// Adds one standalone payload's sections to the whole payload's; knows the codec's layout.
class Stitcher {
 public:
  virtual ~Stitcher() = default;
  virtual Result<void> add(std::span<const std::uint8_t> part, std::uint64_t colors) = 0;
  // Appends the finished pieces (header first) to `pieces`.
  virtual Result<void> finish(std::uint64_t count, std::vector<std::uint8_t>& header,
                              std::vector<Section*>& sections) = 0;
};

class Bc1Stitcher final : public Stitcher {
 public:
  Result<void> open(bool spill, const std::filesystem::path& dir) {
    return blocks_.open(spill, dir);
  }
  Result<void> add(std::span<const std::uint8_t> part, std::uint64_t) override {
    if (header_.empty()) header_.assign(part.begin(), part.begin() + kBc1HeaderBytes);
    return blocks_.append(part.data() + kBc1HeaderBytes, part.size() - kBc1HeaderBytes);
  }
  Result<void> finish(std::uint64_t count, std::vector<std::uint8_t>& header,
                      std::vector<Section*>& sections) override {
    header = header_;
    store<std::uint64_t>(header.data() + 8, count);
    if (auto r = blocks_.flush(); !r) return r;
    sections = {&blocks_};
    return {};
  }

 private:
  std::vector<std::uint8_t> header_;
  Section blocks_;
};

class VbrStitcher final : public Stitcher {
 public:
  Result<void> open(bool spill, const std::filesystem::path& dir) {
    for (Section* s : {&headers_, &colors_, &weights_})
      if (auto r = s->open(spill, dir); !r) return r;
    return {};
  }
  Result<void> add(std::span<const std::uint8_t> part, std::uint64_t colors) override {
    const std::uint8_t* p = part.data();
    if (header_.empty()) header_.assign(p, p + kVbrHeaderBytes);
    const std::uint64_t blocks = load<std::uint64_t>(p + 16);
    const std::uint64_t bits = load<std::uint64_t>(p + 24);
    const std::uint64_t macros = (colors + kVbrMacroSize - 1) / kVbrMacroSize;
    const std::uint8_t* mh = p + kVbrHeaderBytes;
    for (std::uint64_t m = 0; m < macros; ++m) {
      std::uint8_t e[16];
      store<std::uint64_t>(e, load<std::uint64_t>(mh + 16 * m) + blocks_);
      store<std::uint64_t>(e + 8, load<std::uint64_t>(mh + 16 * m + 8) + bits_);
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
                      std::vector<Section*>& sections) override {
    header = std::move(header_);
    store<std::uint64_t>(header.data() + 8, count);
    store<std::uint64_t>(header.data() + 16, blocks_);
    store<std::uint64_t>(header.data() + 24, bits_);
    header.insert(header.end(), macro_.begin(), macro_.end());
    if (auto r = weight_bits_.finish(); !r) return r;
    for (Section* s : {&headers_, &colors_, &weights_})
      if (auto r = s->flush(); !r) return r;
    sections = {&headers_, &colors_, &weights_};
    return {};
  }

 private:
  std::vector<std::uint8_t> header_, macro_;
  Section headers_, colors_, weights_;
  BitAppender weight_bits_{weights_};
  std::uint64_t blocks_ = 0, bits_ = 0;
};

}  // namespace

std::uint64_t EncodedPayload::size() const {
  std::uint64_t n = 0;
  for (const Piece& p : pieces_) {
    n += p.file ? p.file->size() : p.colors ? p.colors->size() * sizeof(Rgb8) : p.bytes.size();
  }
  return n;
}

std::uint64_t EncodedPayload::spilled_bytes() const {
  std::uint64_t n = 0;
  for (const Piece& p : pieces_) {
    if (p.file) n += p.file->size();
    if (p.colors) n += p.colors->spilled_bytes();
  }
  return n;
}

Result<void> EncodedPayload::read(const ByteSink& sink) const {
  for (const Piece& p : pieces_) {
    if (p.colors) {
      auto r = p.colors->for_each_block([&](std::uint64_t, std::span<const Rgb8> c) {
        return sink({reinterpret_cast<const std::uint8_t*>(c.data()), c.size() * sizeof(Rgb8)});
      });
      if (!r) return r;
    } else if (p.file) {
      std::vector<std::uint8_t> buf(std::min<std::uint64_t>(p.file->size(), 4 << 20));
      for (std::uint64_t at = 0; at < p.file->size(); at += buf.size()) {
        const std::span<std::uint8_t> b(buf.data(),
                                        std::min<std::uint64_t>(buf.size(), p.file->size() - at));
        if (auto r = p.file->read_at(at, b); !r) return r;
        if (auto r = sink(b); !r) return r;
      }
    } else if (!p.bytes.empty()) {
      if (auto r = sink(p.bytes); !r) return r;
    }
  }
  return {};
}

std::optional<std::vector<std::uint8_t>> EncodedPayload::take_buffer() {
  if (pieces_.size() != 1 || pieces_[0].file || pieces_[0].colors) return std::nullopt;
  std::vector<std::uint8_t> out = std::move(pieces_[0].bytes);
  pieces_.clear();
  return out;
}

Result<EncodedPayload> encode_color_stream(std::shared_ptr<const ColorStream> colors,
                                           const StreamEncodeSettings& settings) {
  const CodecSpec spec = parse_codec_spec(settings.spec);
  auto codec = find_codec(spec.name);
  if (!codec) return tl::unexpected(codec.error());
  EncodedPayload out;
  using Piece = EncodedPayload::Piece;
  auto compare = [&](std::span<const Rgb8> exact, std::span<const Rgb8> decoded) -> Result<void> {
    return settings.compare ? settings.compare(exact, decoded) : Result<void>{};
  };

  if (*codec == &raw_codec()) {
    if (!spec.options.empty()) {  // the codec's own message
      std::uint8_t none[1];
      auto r = raw_codec().encode({}, spec.options, none);
      return tl::unexpected(r.error());
    }
    auto r = colors->for_each_block(
        [&](std::uint64_t, std::span<const Rgb8> c) { return compare(c, c); });
    if (!r) return tl::unexpected(r.error());
    out.pieces_.push_back(Piece{{}, {}, std::move(colors)});
    return out;
  }

  const bool vbr = *codec == &vbr_codec();
  if (!vbr && *codec != &bc1_codec()) {  // image, block: the whole stream at once
    if (colors->spilled()) {
      return fail(ErrorCode::kInvalidArgument,
                  fmt::format("codec '{}' encodes the whole color stream at once, and the stream "
                              "({} colors) did not fit the memory budget; use raw, vbr or bc1, "
                              "or raise --memory",
                              spec.name, colors->size()));
    }
    auto all = colors->to_vector();
    if (!all) return tl::unexpected(all.error());
    auto payload = encode_colors(*all, settings.spec, settings.codes);
    if (!payload) return tl::unexpected(payload.error());
    if (settings.compare) {
      auto dec = (*codec)->open_with_codes(*payload, all->size(), settings.codes);
      if (!dec) return tl::unexpected(dec.error());
      std::vector<Rgb8> block;
      const std::uint64_t kBlock = colors->block_colors();
      for (std::uint64_t first = 0; first < all->size(); first += kBlock) {
        block.resize(std::min<std::uint64_t>(kBlock, all->size() - first));
        (*dec)->decode(first, block);
        auto r = compare(std::span<const Rgb8>(all->data() + first, block.size()), block);
        if (!r) return tl::unexpected(r.error());
      }
    }
    out.pieces_.push_back(Piece{std::move(*payload), {}, {}});
    return out;
  }

  VbrStitcher vs;
  Bc1Stitcher bs;
  Stitcher& st = vbr ? static_cast<Stitcher&>(vs) : bs;
  auto opened = vbr ? vs.open(settings.spill, settings.spill_dir)
                    : bs.open(settings.spill, settings.spill_dir);
  if (!opened) return tl::unexpected(opened.error());
  if (colors->block_colors() % kVbrMacroSize != 0)  // whole macro blocks (and bc1 blocks)
    return fail(ErrorCode::kInvalidArgument, "color stream blocks are not whole vbr macro blocks");
  std::vector<std::uint8_t> part((*codec)->encode_bound(colors->block_colors()));
  std::vector<Rgb8> decoded;
  auto encode_block = [&](std::span<const Rgb8> c) -> Result<void> {
    auto n = (*codec)->encode(c, spec.options, part);
    if (!n) return tl::unexpected(n.error());
    const std::span<const std::uint8_t> bytes(part.data(), *n);
    if (auto r = st.add(bytes, c.size()); !r) return r;
    if (!settings.compare) return {};
    auto dec = (*codec)->open(std::vector<std::uint8_t>(bytes.begin(), bytes.end()), c.size());
    if (!dec) return tl::unexpected(dec.error());
    decoded.resize(c.size());
    (*dec)->decode(0, decoded);
    return compare(c, decoded);
  };
  if (colors->size() == 0) {
    if (auto r = encode_block({}); !r) return tl::unexpected(r.error());
  } else {
    auto r = colors->for_each_block(
        [&](std::uint64_t, std::span<const Rgb8> c) { return encode_block(c); });
    if (!r) return tl::unexpected(r.error());
  }
  std::vector<std::uint8_t> header;
  std::vector<Section*> sections;
  if (auto r = st.finish(colors->size(), header, sections); !r) return tl::unexpected(r.error());
  if (!settings.spill) {  // one buffer, as encode_colors gives it
    std::size_t total = header.size();
    for (Section* s : sections) total += s->memory().size();
    header.reserve(total);
    for (Section* s : sections) {
      header.insert(header.end(), s->memory().begin(), s->memory().end());
      std::vector<std::uint8_t>().swap(s->memory());
    }
    out.pieces_.push_back(Piece{std::move(header), {}, {}});
    return out;
  }
  out.pieces_.push_back(Piece{std::move(header), {}, {}});
  for (Section* s : sections) out.pieces_.push_back(Piece{{}, s->file(), {}});
  return out;
}

}  // namespace voxdag
