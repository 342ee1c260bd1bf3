// voxdag/color_stream.hpp — the color stream (its order, ColorStream and its spilling), the
// color codec interface and the codec registry. (Named codec.hpp before.)
//
// The color stream is one Rgb8 per color slot of a Dag, in depth-first pre-order (see dag.hpp).
// A ColorCodec turns a stream into a self-describing payload (encode, or encode_stream for a
// ColorStream block by block) and opens a payload for random access, borrowing its bytes.
// Codecs are chosen at run time by name ("raw", "vbr", "bc1", "image", "block"; docs/codecs.md
// specifies every payload layout) and are stateless singletons: every member is const and
// thread-safe. Callers ask a codec what it can do (capabilities()), never which codec it is.
// Decoders never trust the payload. Adding a codec: a folder under src/color/ with its ColorCodec,
// one line in src/color/codec_registry.cpp, its tests, and its layout in docs/codecs.md.
// voxdag::core holds raw, vbr, bc1, palette and block; the image codec is the component
// voxdag::image_codec (voxdag/image_codec.hpp), registered by register_image_codec() or by linking
// the all-in-one voxdag::voxdag.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "voxdag/error.hpp"
#include "voxdag/io.hpp"
#include "voxdag/spill.hpp"
#include "voxdag/srgb.hpp"
#include "voxdag/voxels.hpp"

namespace voxdag {

// Builds the color stream of a normalized voxel set. Leaf colors: the voxels' colors in Morton
// order (a copy). mips: one color per node of the tree in pre-order (root, then each child subtree
// in increasing child index), an inner node's color being the linear-light mean of all voxel
// colors below it; the 2x2x2 sub-cubes of the last level get slots too. Cost O(n * L), one pass,
// allocates the output only. Precondition: voxels.is_normalized().
std::vector<Rgb8> build_color_stream(const VoxelSet& voxels, bool mips);

// A color stream as a build produces it: in memory as blocks of kBlockColors colors (so that a
// multi-GiB stream never needs one contiguous buffer or a regrowth copy), or spilled to an
// unnamed temporary file (SpillFile) when a memory budget asked for it; or, for a merge of
// partitioned builds, borrowed in place from byte ranges of other files (the parts' COLS
// sections, mapped), one after another, never copied whole. Copies share the data; reads are
// const and thread-safe.
class ColorStream {
 public:
  // Colors borrowed in place: 3 bytes per color (r g b) that `owner` keeps alive and unchanged,
  // with the XXH3-64 of those bytes, checked on every pass over them.
  struct Borrowed {
    std::span<const std::uint8_t> bytes;  // size a multiple of 3
    std::shared_ptr<const void> owner;
    // When the bytes lie in this mapped file (kept alive by owner), the pages of each piece read
    // leave resident memory after use (FileBytes::release); may be null.
    const FileBytes* file = nullptr;
    std::uint64_t checksum = 0;   // XXH3-64 of `bytes`
    std::string name;             // for messages: the file
    std::string what = "colors";  // and what the bytes are there (e.g. "COLS section")
    std::uint64_t offset = 0;     // of the bytes in that file, for messages
    std::uint64_t colors() const { return bytes.size() / 3; }
  };
  // The stream that concatenates `ranges` in order (none copied), read in pieces of
  // block_colors (rounded up to a multiple of kMinBlockColors; tests use small ones). O(ranges).
  static ColorStream borrow(std::vector<Borrowed> ranges,
                            std::uint64_t block_colors = kBlockColors);
  static constexpr std::uint64_t kBlockColors = std::uint64_t{1} << 20;
  // Every block size is a multiple of this (block codecs' blocks divide it: vbr macro blocks of
  // 16384 colors, bc1 blocks of 16), so blocks encode as whole codec blocks.
  static constexpr std::uint64_t kMinBlockColors = 16384;
  ColorStream() = default;
  explicit ColorStream(std::vector<Rgb8> colors);  // in memory
  std::uint64_t size() const { return size_; }
  bool spilled() const { return file_ != nullptr; }
  // Colors per block (kBlockColors unless a builder was given another size).
  std::uint64_t block_colors() const { return block_; }
  // Whether the colors are borrowed from other files (borrow()): like a spilled stream, not in
  // this process's memory.
  bool borrowed() const { return !borrowed_.empty(); }
  // Bytes of the stream in its temporary file (0 when in memory or borrowed).
  std::uint64_t spilled_bytes() const;
  // Calls fn(first, colors) for consecutive pieces of block_colors() colors (the last shorter)
  // covering the stream. In memory the pieces are the stream's own blocks (no copy); spilled,
  // each is read into one reused buffer; borrowed, a piece inside one range is that range's
  // bytes (no copy) and a piece across ranges is gathered into one reused buffer, and each
  // range's checksum is checked when the pass has read it whole. Errors: fn's, kIo reading the
  // file, kChecksum naming a borrowed range whose bytes do not match (after fn saw them).
  Result<void> for_each_block(
      const std::function<Result<void>(std::uint64_t first, std::span<const Rgb8>)>& fn) const;
  // Colors [first, first + out.size()) into out (precondition: within size()): random access,
  // e.g. to a sample of blocks. Borrowed ranges are not checksummed here. kIo reading the file.
  Result<void> read(std::uint64_t first, std::span<Rgb8> out) const;
  // The whole stream in one vector (reads the file when spilled). Cost O(size), allocates it.
  Result<std::vector<Rgb8>> to_vector() const;

 private:
  friend class ColorStreamBuilder;
  Result<void> for_each_borrowed_block(
      const std::function<Result<void>(std::uint64_t first, std::span<const Rgb8>)>& fn) const;
  std::vector<std::vector<Rgb8>> blocks_;      // in memory; each full but the last
  std::shared_ptr<SpillFile> file_;            // spilled: 3 bytes per color, in order
  std::vector<Borrowed> borrowed_;             // borrowed: the ranges in order
  std::vector<std::uint64_t> borrowed_first_;  // first color of each range
  std::uint64_t size_ = 0, block_ = kBlockColors;
};

// build_color_stream() fed in pieces: voxels handed over in increasing Morton order, any number
// per call (e.g. one sub-volume at a time); finish() returns exactly what build_color_stream
// gives for all of them. Keeps one open node per level; O(1) amortized per voxel.
//
// spill() moves the stream to a temporary file: from then on the builder holds one block of
// ColorStream::kBlockColors colors in memory and appends each full block to the file; a mip slot
// of a still-open node (at most `levels` of them) that is already in the file is written in place
// when the node closes. The bytes are the same as in memory (tests/color/color_stream_test.cpp).
class ColorStreamBuilder {
 public:
  // levels: the grid's (VoxelSet::levels); mips as in build_color_stream. block_colors: colors
  // per block of the stream, rounded up to a multiple of ColorStream::kMinBlockColors (tests use
  // small blocks).
  ColorStreamBuilder(std::uint32_t levels, bool mips,
                     std::uint64_t block_colors = ColorStream::kBlockColors);
  // Appends voxels; codes.size() == colors.size(), codes continuing the increasing order
  // (unchecked: the callers hand over a normalized set's codes). kIo only when spilled and a
  // write to the temporary file failed (then the builder is unusable).
  Result<void> add(std::span<const std::uint64_t> codes, std::span<const Rgb8> colors);
  // Colors so far (mips: including the slots of still-open nodes).
  std::uint64_t size() const { return size_; }
  // From now on keeps the stream in an unnamed temporary file in `dir` ("" : $TMPDIR or /tmp).
  // kIo when the file cannot be created or written. No-op when already spilled.
  Result<void> spill(const std::filesystem::path& dir);
  bool spilled() const { return file_ != nullptr; }
  // Bytes the builder holds in memory for the stream.
  std::uint64_t memory_bytes() const;
  // Closes the open nodes and returns the stream, in memory or spilled. The builder is spent
  // afterwards. kIo when spilled and a write failed.
  Result<ColorStream> finish_stream();
  // finish_stream() for a builder that never spilled, as one vector.
  std::vector<Rgb8> finish();

 private:
  struct Open {
    std::uint64_t slot = 0;
    LinearAccumulator acc;
  };
  void close_to(std::uint32_t d);
  void push(Rgb8 c);
  void set(std::uint64_t slot, Rgb8 c);
  Result<void> flush_full_blocks();
  std::uint32_t levels_;
  bool mips_;
  std::uint64_t block_;
  std::vector<std::vector<Rgb8>> blocks_;  // blocks [0, flushed_) are in file_ (and empty here)
  std::uint64_t size_ = 0, flushed_ = 0;
  std::shared_ptr<SpillFile> file_;
  Error error_;  // the first failed write, when spilled
  std::array<Open, kMaxLevels + 1> open_{};
  std::uint32_t depth_ = 0;  // levels 0 .. depth_-1 are open
  std::uint64_t prev_ = 0;
  bool any_ = false;
};

// Random access to a decoded or decodable color stream. Thread-safe for concurrent reads.
class ColorDecoder {
 public:
  virtual ~ColorDecoder() = default;
  // Number of colors.
  virtual std::uint64_t size() const = 0;
  // Color at slot i; precondition i < size(). No allocation.
  virtual Rgb8 at(std::uint64_t i) const = 0;
  // Colors [first, first + out.size()) into out; precondition first + out.size() <= size().
  // The default calls at() per color; codecs override it with a sequential decoder.
  virtual void decode(std::uint64_t first, std::span<Rgb8> out) const;
  // Colors at the slots `slots` (any order) into out, out[k] = at(slots[k]); precondition
  // out.size() == slots.size() and every slot < size(). No allocation. The default calls at()
  // per slot; codecs override it to save the per-lookup call and prefetch the next slots' data
  // (vbr version 3).
  virtual void at_many(std::span<const std::uint64_t> slots, std::span<Rgb8> out) const;
  // Bytes this decoder reads: the borrowed payload plus the tables or decoded colors it owns.
  virtual std::size_t memory_bytes() const = 0;
};

// An encoded payload as consecutive pieces, each in memory, borrowed from a ColorStream (the raw
// codec's payload is the stream itself) or in a temporary file. A ByteSource for write_vdag.
class EncodedPayload final : public ByteSource {
 public:
  // Appends a piece: owned bytes, a whole temporary file, or a stream's colors as bytes (3 per
  // color, shared, not copied). For the codecs' encode_stream.
  void append(std::vector<std::uint8_t> bytes);
  void append(std::shared_ptr<SpillFile> file);
  void append(std::shared_ptr<const ColorStream> colors);
  std::uint64_t size() const override;
  Result<void> read(const ByteSink& sink) const override;
  // Bytes held in temporary files (a spilled stream borrowed by raw included).
  std::uint64_t spilled_bytes() const;
  // Whether a piece is `colors` itself (borrowed, not copied).
  bool borrows(const ColorStream& colors) const;
  // The payload in one vector when it is a single owned in-memory piece (moved out; the payload
  // is then empty), else nullopt.
  std::optional<std::vector<std::uint8_t>> take_buffer();

 private:
  struct Piece {
    std::vector<std::uint8_t> bytes;            // owned bytes, or
    std::shared_ptr<SpillFile> file;            // a whole temporary file, or
    std::shared_ptr<const ColorStream> colors;  // a stream's colors as bytes
  };
  std::vector<Piece> pieces_;
};

// How encode_stream runs: the codec spec, where the payload may spill, and an observer of the
// decoded colors.
struct StreamEncodeSettings {
  std::string spec = "raw";  // codec spec as encode_colors takes it (encode_color_stream only)
  // Spill policy: keep the payload in temporary files in `spill_dir` ("" : $TMPDIR or /tmp)
  // instead of memory. Only codecs with capabilities().streams honour it.
  bool spill = false;
  std::filesystem::path spill_dir;
  // Called in stream order for each block of the stream (ColorStream::for_each_block) with the
  // exact colors and the colors the payload decodes to, e.g. to measure the error block by block.
  // Optional; its error stops the encoding. Lossless codecs may pass the same span twice.
  std::function<Result<void>(std::span<const Rgb8> exact, std::span<const Rgb8> decoded)> compare;
  // The slots' voxel codes for codecs with capabilities().uses_geometry (empty: none).
  std::function<void(std::uint64_t first, std::span<std::uint64_t> codes)> codes;
};

// The 3D Morton codes of the voxels of the stream's slots [first, first + codes.size()), in slot
// order: the geometry a geometry-keyed codec (block, keys=morton) transforms over. Made from a
// leaf-color Dag by slot_codes_of() (scene.hpp); empty where no geometry is known (mip streams).
// Must be thread-safe: decoders call it from any thread.
using SlotCodes = std::function<void(std::uint64_t first, std::span<std::uint64_t> codes)>;

// What a codec can do; callers decide on these, never on a codec's name.
struct CodecCapabilities {
  // at(i) decodes one color from the payload in O(1) or O(log) without decoding the stream at
  // open: the decoder's memory is the borrowed payload plus small tables.
  bool random_access = false;
  // encode_stream holds one block of colors at a time and can spill its payload to temporary
  // files, so it encodes a spilled stream under a memory budget.
  bool streams = false;
  // Decodes to exactly the encoded colors under every option (a lossy codec may still be
  // lossless under some options, e.g. vbr:threshold=0).
  bool lossless = false;
  // The payload can be uploaded as it is and decoded per color on a GPU (the viewer must
  // transcode the others).
  bool gpu_decodable = false;
  // encode_with_codes / open_with_codes use the slots' voxel codes when given (the block codec's
  // Morton keys): a payload encoded with them opens only with the same codes.
  bool uses_geometry = false;
  // open() decodes the whole stream into memory (3 bytes per color): lookups never touch the
  // payload (image). Codecs without it read the payload in place, at most a block per lookup;
  // the `auto` specs (docs/codecs.md) choose among those.
  bool decodes_at_open = false;
};

// The collective operations of a distributed encoding (encode_range): the processes (e.g. MPI
// ranks) each encode one consecutive range of one stream, in process order, and process 0 (the
// root) ends with the whole payload. Every process calls each operation in the same order. The
// default object is a single process (the root). voxdag/mpi_build.hpp implements it over MPI.
struct RangeCollective {
  bool root = true;
  // On the root: sink(p, bytes of process p) for every process p in order (its own first); the
  // others send `mine` to the root and return {}. Errors: the sink's (the other processes' bytes
  // are still received).
  std::function<Result<void>(
      std::vector<std::uint8_t> mine,
      const std::function<Result<void>(int process, std::vector<std::uint8_t> bytes)>& sink)>
      gather =
          [](std::vector<std::uint8_t> mine, const auto& sink) { return sink(0, std::move(mine)); };
  // The root's bytes to every process (in place).
  std::function<void(std::vector<std::uint8_t>& bytes)> broadcast = [](auto&) {};
  // The sum of x over the processes, on every process (the same double everywhere).
  std::function<double(double x)> sum = [](double x) { return x; };
};

class ColorCodec {
 public:
  virtual ~ColorCodec() = default;
  // Stable name used on the command line and in .vdag files, e.g. "raw".
  virtual std::string_view name() const = 0;
  // What this codec can do (the same answer every call).
  virtual CodecCapabilities capabilities() const = 0;
  // Whether the viewer's shader decodes this payload as it is: capabilities().gpu_decodable by
  // default; a codec whose newer payload versions have no shader yet says false for those (vbr
  // version 2). No allocation.
  virtual bool gpu_decodes(std::span<const std::uint8_t> payload) const {
    (void)payload;
    return capabilities().gpu_decodable;
  }
  // Upper bound of the payload size in bytes for `count` colors under any options.
  virtual std::size_t encode_bound(std::uint64_t count) const = 0;
  // Encodes `colors` into `out` (out.size() >= encode_bound(colors.size())); returns the bytes
  // written. `options` is the codec-specific part of a spec ("" for defaults), e.g. for
  // "vbr:threshold=0.03" the string "threshold=0.03"; kInvalidArgument when it does not parse.
  virtual Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                                     std::span<std::uint8_t> out) const = 0;
  // Encodes a whole ColorStream (in memory or spilled) into the payload encode() gives for the
  // same colors, byte for byte, calling settings.compare per block. Codecs that stream
  // (capabilities().streams) hold one block at a time and honour settings.spill; the default
  // gathers the stream into one vector and calls encode(), and fails with kInvalidArgument for
  // a spilled stream. Errors: the codec's, kIo from temporary files, compare's.
  virtual Result<EncodedPayload> encode_stream(std::shared_ptr<const ColorStream> colors,
                                               std::string_view options,
                                               const StreamEncodeSettings& settings) const;
  // Distributed encoding. range_unit: 0 when a stream encoded under `options` cannot be cut into
  // ranges encoded apart (image, palette: one image or palette of the whole stream; vbr psnr=: one
  // threshold searched on the whole stream), else the colors every range but the last must be a
  // multiple of (a codec block). Default 0.
  virtual std::uint64_t range_unit(std::string_view options) const {
    (void)options;
    return 0;
  }
  // Encodes `range`, the colors [first, first + range->size()) of a stream of `total` colors
  // (first a multiple of range_unit(options)), as one process of `collective`: on the root, the
  // payload encode_stream gives for the whole stream, byte for byte; elsewhere an empty payload.
  // settings.codes and settings.compare see the range's slots (codes(0, ..) is slot `first`);
  // settings.spill as encode_stream. Errors: the codec's, kIo, the collective's;
  // kUnsupported when range_unit(options) is 0 (the default). A process that fails mid-protocol
  // leaves the others waiting: the collective's owner must abort the group (mpi_build does).
  virtual Result<EncodedPayload> encode_range(std::shared_ptr<const ColorStream> range,
                                              std::uint64_t first, std::uint64_t total,
                                              std::string_view options,
                                              const StreamEncodeSettings& settings,
                                              const RangeCollective& collective) const;
  // Opens a payload holding `count` colors. Borrows the bytes: the caller keeps them alive and
  // unchanged while the decoder lives (a Scene keeps its file mapping or buffer). Checks the
  // payload's own structure (headers, sizes, tables) before returning, so that every later
  // at()/decode() stays inside it; kCorrupt / kTruncated when the payload is inconsistent with
  // itself or with `count`. Cost and memory: the codec's (docs/codecs.md).
  virtual Result<std::unique_ptr<ColorDecoder>> open(std::span<const std::uint8_t> payload,
                                                     std::uint64_t count) const = 0;
  // The options under which this codec is lossless ("" when it always is, e.g. raw), or nullopt
  // when none is. Default: "" for capabilities().lossless, else nullopt.
  virtual std::optional<std::string> lossless_options() const;
  // The options asking this codec for the fewest bits whose RGB-PSNR against the exact colors
  // reaches `psnr` dB (the codec searches its own knob), or nullopt when it has no knob (a
  // lossless or fixed-rate codec). Default: "psnr=<psnr>" for lossy codecs, nullopt for
  // lossless ones.
  virtual std::optional<std::string> psnr_options(double psnr) const;
  // A temporary buffer would be freed while the decoder borrows it.
  Result<std::unique_ptr<ColorDecoder>> open(std::vector<std::uint8_t>&&,
                                             std::uint64_t) const = delete;
  // encode() and open() given the slots' voxel codes (`codes` may be empty). Codecs with
  // capabilities().uses_geometry override both; the defaults ignore `codes`. A decoder keeps
  // `codes` and may call it on any lookup: what it refers to must outlive the decoder.
  virtual Result<std::size_t> encode_with_codes(std::span<const Rgb8> colors,
                                                std::string_view options, const SlotCodes& codes,
                                                std::span<std::uint8_t> out) const {
    (void)codes;
    return encode(colors, options, out);
  }
  virtual Result<std::unique_ptr<ColorDecoder>> open_with_codes(
      std::span<const std::uint8_t> payload, std::uint64_t count, SlotCodes codes) const {
    (void)codes;
    return open(payload, count);
  }
};

// A codec spec "name" or "name:options" split at the first ':'.
struct CodecSpec {
  std::string name;
  std::string options;
};
CodecSpec parse_codec_spec(std::string_view spec);

// The codec registered under `name`, or kInvalidArgument listing the known names.
Result<const ColorCodec*> find_codec(std::string_view name);
// All registered codecs, in a stable order (raw, vbr, bc1, palette, image, block; others after).
// The span is valid until the next register_codec.
std::span<const ColorCodec* const> all_codecs();
// Adds `codec` (a singleton that outlives every use) to the registry that find_codec and
// all_codecs read; registering the same object again does nothing. Call it at start-up, before
// other threads look codecs up (registration is serialized, lookups do not lock). No allocation.
// kInvalidArgument when another codec has the same name or 32 codecs are registered.
Result<void> register_codec(const ColorCodec& codec);

// Encodes with the codec named by `spec` into a new buffer sized to fit; `codes` as for
// ColorCodec::encode_with_codes (empty: none).
Result<std::vector<std::uint8_t>> encode_colors(std::span<const Rgb8> colors, std::string_view spec,
                                                const SlotCodes& codes = {});

// Encodes a color stream, in memory or spilled, with the codec named by settings.spec
// (ColorCodec::encode_stream): the payload is byte-identical to encode_colors() on the same
// colors. raw: the stream itself (no copy); vbr, bc1: block by block, in memory or in temporary
// files when settings.spill; image: needs the stream in memory. Memory: one block of colors and
// its encoding plus the codec's per-block tables and, unless spilled, the payload.
Result<EncodedPayload> encode_color_stream(std::shared_ptr<const ColorStream> colors,
                                           const StreamEncodeSettings& settings);

// The uncompressed codec: 3 bytes per color, r g b.
const ColorCodec& raw_codec();

}  // namespace voxdag
