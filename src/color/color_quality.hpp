// color_quality.hpp (private) — the "color_quality" object of the .vdag metadata
// (MetaColorQuality, voxdag/metadata.hpp): the error of the stored colors against a reference,
// measured by builds (through encode_stream's compare) and Scene::recode.
#pragma once

#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "voxdag/color_stream.hpp"
#include "voxdag/metadata.hpp"
#include "voxdag/metrics.hpp"

namespace voxdag {

// The error figures accumulated block by block (blocks in stream order; the same blocks give the
// same JSON whoever cuts them).
class ColorQualityAccumulator {
 public:
  // Adds one block; reference.size() == decoded.size(). Errors: compare_colors'. The same span
  // twice (a lossless codec's encode_stream passes the exact colors as decoded) counts as
  // identical without comparing.
  Result<void> add(std::span<const Rgb8> reference, std::span<const Rgb8> decoded);
  // The figures so far for `payload_bytes` of payload (PSNRs infinite when the colors are
  // identical); an empty stream gives the reference only (error nullopt).
  MetaColorQuality result(std::string_view reference_kind, std::uint64_t payload_bytes) const;
  // The figures as five numbers (colors, summed squared errors of all channels and of luma,
  // largest absolute and Euclidean errors), for another process's merge(); merge() adds them
  // (the accumulators of a stream's ranges, e.g. MPI ranks': sums and maxima).
  std::array<double, 5> sums() const;
  void merge(const std::array<double, 5>& sums);

 private:
  std::uint64_t count_ = 0;
  ColorErrorStats total_;
  double sq_ = 0, y_sq_ = 0;  // summed squared errors (all channels / luma)
};

// The "color_quality" of `reference` against what `decoder` decodes, compared in blocks of
// ColorStream::kBlockColors colors (never the whole stream at once); payload_bytes gives
// bits_per_color. decoder.size() == reference.size(). Errors: compare_colors'.
Result<MetaColorQuality> measure_color_quality(std::span<const Rgb8> reference,
                                               const ColorDecoder& decoder,
                                               std::uint64_t payload_bytes,
                                               std::string_view reference_kind);

}  // namespace voxdag
