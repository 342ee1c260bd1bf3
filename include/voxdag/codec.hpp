// voxdag/codec.hpp — the color stream and the color codec interface.
//
// The color stream is one Rgb8 per color slot of a Dag, in depth-first pre-order (see dag.hpp).
// A ColorCodec turns a stream into a self-describing payload and opens a payload for random
// access. Codecs are chosen at run time by name ("raw", "vbr", "bc1", "image"; docs/codecs.md)
// and are stateless singletons: every member is const and thread-safe. Decoders never trust the
// payload.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "voxdag/color.hpp"
#include "voxdag/error.hpp"
#include "voxdag/voxels.hpp"

namespace voxdag {

// Builds the color stream of a normalized voxel set. Leaf colors: the voxels' colors in Morton
// order (a copy). mips: one color per node of the tree in pre-order (root, then each child subtree
// in increasing child index), an inner node's color being the linear-light mean of all voxel
// colors below it; the 2x2x2 sub-cubes of the last level get slots too. Cost O(n * L), one pass,
// allocates the output only. Precondition: voxels.is_normalized().
std::vector<Rgb8> build_color_stream(const VoxelSet& voxels, bool mips);

// build_color_stream() fed in pieces: voxels handed over in increasing Morton order, any number
// per call (e.g. one sub-volume at a time); finish() returns exactly what build_color_stream
// gives for all of them. Keeps one open node per level; O(1) amortized per voxel.
class ColorStreamBuilder {
 public:
  // levels: the grid's (VoxelSet::levels); mips as in build_color_stream.
  ColorStreamBuilder(std::uint32_t levels, bool mips);
  // Appends voxels; codes.size() == colors.size(), codes continuing the increasing order
  // (unchecked: the callers hand over a normalized set's codes).
  void add(std::span<const std::uint64_t> codes, std::span<const Rgb8> colors);
  // Colors so far (mips: including the slots of still-open nodes).
  std::uint64_t size() const { return out_.size(); }
  // Reserves room for `colors` colors, to avoid regrowing a large stream.
  void reserve(std::uint64_t colors) { out_.reserve(colors); }
  // Closes the open nodes and returns the stream. The builder is spent afterwards.
  std::vector<Rgb8> finish();

 private:
  struct Open {
    std::uint64_t slot = 0;
    LinearAccumulator acc;
  };
  void close_to(std::uint32_t d);
  std::uint32_t levels_;
  bool mips_;
  std::vector<Rgb8> out_;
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
  // Bytes this decoder keeps in memory (payload and tables).
  virtual std::size_t memory_bytes() const = 0;
};

class ColorCodec {
 public:
  virtual ~ColorCodec() = default;
  // Stable name used on the command line and in .vdag files, e.g. "raw".
  virtual std::string_view name() const = 0;
  // Upper bound of the payload size in bytes for `count` colors under any options.
  virtual std::size_t encode_bound(std::uint64_t count) const = 0;
  // Encodes `colors` into `out` (out.size() >= encode_bound(colors.size())); returns the bytes
  // written. `options` is the codec-specific part of a spec ("" for defaults), e.g. for
  // "vbr:threshold=0.05" the string "threshold=0.05"; kInvalidArgument when it does not parse.
  virtual Result<std::size_t> encode(std::span<const Rgb8> colors, std::string_view options,
                                     std::span<std::uint8_t> out) const = 0;
  // Opens a payload holding `count` colors. Takes ownership of the bytes. kCorrupt / kTruncated
  // when the payload is inconsistent with itself or with `count`.
  virtual Result<std::unique_ptr<ColorDecoder>> open(std::vector<std::uint8_t> payload,
                                                     std::uint64_t count) const = 0;
};

// A codec spec "name" or "name:options" split at the first ':'.
struct CodecSpec {
  std::string name;
  std::string options;
};
CodecSpec parse_codec_spec(std::string_view spec);

// The codec registered under `name`, or kInvalidArgument listing the known names.
Result<const ColorCodec*> find_codec(std::string_view name);
// All registered codecs, in a stable order.
std::span<const ColorCodec* const> all_codecs();

// Encodes with the codec named by `spec` into a new buffer sized to fit.
Result<std::vector<std::uint8_t>> encode_colors(std::span<const Rgb8> colors,
                                                std::string_view spec);

// The uncompressed codec: 3 bytes per color, r g b.
const ColorCodec& raw_codec();

// The 2D Morton layout image of a color stream, as the "image" codec encodes it (docs/codecs.md):
// width x height pixels, rows top to bottom; padding pixels repeat the pixel above. Empty
// streams give a 0 x 0 image. Cost O(n), allocates about 4 bytes per pixel.
struct ColorLayoutImage {
  std::uint32_t width = 0, height = 0;
  std::vector<Rgb8> pixels;
};
ColorLayoutImage color_layout_image(std::span<const Rgb8> colors);

}  // namespace voxdag
