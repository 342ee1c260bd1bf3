// EncodedPayload, the streaming encoders' shared parts (block_stitch.hpp), the whole-stream
// encoder of codecs that cannot stream, and encode_color_stream (see voxdag/color_stream.hpp).
#include <algorithm>

#include <fmt/format.h>

#include "block_stitch.hpp"
#include "core/bytes.hpp"
#include "voxdag/color_stream.hpp"

namespace voxdag {

// ---- EncodedPayload ----------------------------------------------------------------------------

void EncodedPayload::append(std::vector<std::uint8_t> bytes) {
  pieces_.push_back(Piece{std::move(bytes), {}, {}});
}
void EncodedPayload::append(std::shared_ptr<SpillFile> file) {
  pieces_.push_back(Piece{{}, std::move(file), {}});
}
void EncodedPayload::append(std::shared_ptr<const ColorStream> colors) {
  pieces_.push_back(Piece{{}, {}, std::move(colors)});
}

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

bool EncodedPayload::borrows(const ColorStream& colors) const {
  return std::any_of(pieces_.begin(), pieces_.end(),
                     [&](const Piece& p) { return p.colors.get() == &colors; });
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

// ---- block codecs: encode a block, stitch it
// -----------------------------------------------------

namespace detail {

Result<void> PayloadSection::open(bool spill, const std::filesystem::path& dir) {
  if (!spill) return {};
  auto f = SpillFile::create(dir);
  VOXDAG_RETURN_IF_ERROR(f);
  file_ = std::move(*f);
  return {};
}

Result<void> PayloadSection::append(const std::uint8_t* p, std::size_t n) {
  buf_.insert(buf_.end(), p, p + n);
  if (file_ && buf_.size() >= kFlush) return flush();
  return {};
}

Result<void> PayloadSection::flush() {
  if (!file_ || buf_.empty()) return {};
  auto r = file_->append(buf_);
  buf_.clear();
  return r;
}

Result<EncodedPayload> encode_blocks_stitched(const ColorCodec& codec,
                                              std::shared_ptr<const ColorStream> colors,
                                              std::string_view options,
                                              const StreamEncodeSettings& settings,
                                              Stitcher& stitcher) {
  VOXDAG_RETURN_IF_ERROR(stitcher.open(settings.spill, settings.spill_dir));
  if (colors->block_colors() % ColorStream::kMinBlockColors != 0)
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("color stream blocks of {} colors are not whole codec blocks",
                            colors->block_colors()));
  std::vector<std::uint8_t> part(codec.encode_bound(colors->block_colors()));
  std::vector<Rgb8> decoded;
  auto encode_block = [&](std::span<const Rgb8> c) -> Result<void> {
    auto n = codec.encode(c, options, part);
    VOXDAG_RETURN_IF_ERROR(n);
    const std::span<const std::uint8_t> bytes(part.data(), *n);
    if (auto r = stitcher.add(bytes, c.size()); !r) return r;
    if (!settings.compare) return {};
    auto dec = codec.open(bytes, c.size());
    VOXDAG_RETURN_IF_ERROR(dec);
    decoded.resize(c.size());
    (*dec)->decode(0, decoded);
    return settings.compare(c, decoded);
  };
  if (colors->size() == 0) {
    VOXDAG_RETURN_IF_ERROR(encode_block({}));
  } else {
    auto r = colors->for_each_block(
        [&](std::uint64_t, std::span<const Rgb8> c) { return encode_block(c); });
    VOXDAG_RETURN_IF_ERROR(r);
  }
  return finish_stitched(stitcher, colors->size(), settings.spill);
}

Result<EncodedPayload> finish_stitched(Stitcher& stitcher, std::uint64_t count, bool spill) {
  std::vector<std::uint8_t> header;
  std::vector<PayloadSection*> sections;
  VOXDAG_RETURN_IF_ERROR(stitcher.finish(count, header, sections));
  EncodedPayload out;
  if (!spill) {  // one buffer, as encode_colors gives it
    std::size_t total = header.size();
    for (PayloadSection* s : sections) total += s->memory().size();
    header.reserve(total);
    for (PayloadSection* s : sections) {
      header.insert(header.end(), s->memory().begin(), s->memory().end());
      std::vector<std::uint8_t>().swap(s->memory());
    }
    out.append(std::move(header));
    return out;
  }
  out.append(std::move(header));
  for (PayloadSection* s : sections) out.append(s->file());
  return out;
}

Result<std::vector<std::uint8_t>> payload_bytes(const EncodedPayload& payload) {
  std::vector<std::uint8_t> out;
  out.reserve(payload.size());
  auto r = payload.read([&](std::span<const std::uint8_t> b) -> Result<void> {
    out.insert(out.end(), b.begin(), b.end());
    return {};
  });
  VOXDAG_RETURN_IF_ERROR(r);
  return out;
}

Result<EncodedPayload> encode_range_stitched(const ColorCodec& codec,
                                             std::shared_ptr<const ColorStream> range,
                                             std::uint64_t total, std::string_view options,
                                             const StreamEncodeSettings& settings,
                                             const RangeCollective& collective,
                                             Stitcher& stitcher) {
  // This range's standalone payload, after its color count (nothing for an empty range).
  std::vector<std::uint8_t> mine;
  if (range->size() > 0) {
    auto p = codec.encode_stream(range, options, settings);
    VOXDAG_RETURN_IF_ERROR(p);
    mine.resize(8);
    bytes::store_le<std::uint64_t>(mine.data(), range->size());
    VOXDAG_ASSIGN_OR_RETURN(const std::vector<std::uint8_t> b, payload_bytes(*p));
    mine.insert(mine.end(), b.begin(), b.end());
  }
  if (!collective.root || total == 0) {
    auto r = collective.gather(std::move(mine),
                               [](int, std::vector<std::uint8_t>) { return Result<void>{}; });
    VOXDAG_RETURN_IF_ERROR(r);
    if (!collective.root) return EncodedPayload{};
    return codec.encode_stream(std::move(range), options, settings);  // the empty stream's
  }
  VOXDAG_RETURN_IF_ERROR(stitcher.open(settings.spill, settings.spill_dir));
  std::uint64_t stitched = 0;
  auto r = collective.gather(
      std::move(mine), [&](int process, std::vector<std::uint8_t> b) -> Result<void> {
        if (b.empty()) return {};
        if (b.size() < 8)
          return fail(ErrorCode::kCorrupt,
                      fmt::format("process {}: a range payload of {} bytes", process, b.size()));
        const std::uint64_t n = bytes::load_le<std::uint64_t>(b.data());
        stitched += n;
        return stitcher.add(std::span<const std::uint8_t>(b).subspan(8), n);
      });
  VOXDAG_RETURN_IF_ERROR(r);
  if (stitched != total)
    return fail(ErrorCode::kCorrupt,
                fmt::format("the ranges hold {} colors, the stream {}", stitched, total));
  return finish_stitched(stitcher, total, settings.spill);
}

}  // namespace detail

Result<EncodedPayload> ColorCodec::encode_range(std::shared_ptr<const ColorStream>, std::uint64_t,
                                                std::uint64_t, std::string_view options,
                                                const StreamEncodeSettings&,
                                                const RangeCollective&) const {
  return fail(ErrorCode::kUnsupported,
              fmt::format("codec '{}' with options '{}' cannot encode a stream in ranges", name(),
                          options));
}

// ---- codecs that encode the whole stream at once
// ---------------------------------------------------

Result<EncodedPayload> ColorCodec::encode_stream(std::shared_ptr<const ColorStream> colors,
                                                 std::string_view options,
                                                 const StreamEncodeSettings& settings) const {
  if (colors->spilled()) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("codec '{}' encodes the whole color stream at once, and the stream "
                            "({} colors) did not fit the memory budget; use a codec that streams "
                            "(voxdag --help lists them), or raise --memory",
                            name(), colors->size()));
  }
  auto all = colors->to_vector();
  VOXDAG_RETURN_IF_ERROR(all);
  std::vector<std::uint8_t> payload(encode_bound(all->size()));
  auto n = encode_with_codes(*all, options, settings.codes, payload);
  VOXDAG_RETURN_IF_ERROR(n);
  payload.resize(*n);
  payload.shrink_to_fit();
  if (settings.compare) {
    auto dec = open_with_codes(payload, all->size(), settings.codes);
    VOXDAG_RETURN_IF_ERROR(dec);
    std::vector<Rgb8> block;
    const std::uint64_t kBlock = colors->block_colors();
    for (std::uint64_t first = 0; first < all->size(); first += kBlock) {
      block.resize(std::min<std::uint64_t>(kBlock, all->size() - first));
      (*dec)->decode(first, block);
      auto r = settings.compare(std::span<const Rgb8>(all->data() + first, block.size()), block);
      VOXDAG_RETURN_IF_ERROR(r);
    }
  }
  EncodedPayload out;
  out.append(std::move(payload));
  return out;
}

Result<EncodedPayload> encode_color_stream(std::shared_ptr<const ColorStream> colors,
                                           const StreamEncodeSettings& settings) {
  const CodecSpec spec = parse_codec_spec(settings.spec);
  auto codec = find_codec(spec.name);
  VOXDAG_RETURN_IF_ERROR(codec);
  return (*codec)->encode_stream(std::move(colors), spec.options, settings);
}

}  // namespace voxdag
