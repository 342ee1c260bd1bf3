// The "color_quality" metadata object: accumulated block by block.
#include "color/color_quality.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace voxdag {

Result<void> ColorQualityAccumulator::add(std::span<const Rgb8> reference,
                                          std::span<const Rgb8> decoded) {
  if (reference.empty()) return {};
  if (reference.data() == decoded.data() && reference.size() == decoded.size()) {
    count_ += reference.size();  // the same colors (a lossless stream): no error, nothing to add
    return {};
  }
  auto e = compare_colors(reference, decoded);
  VOXDAG_RETURN_IF_ERROR(e);
  const auto n = static_cast<double>(reference.size());
  sq_ += e->mse * n;
  // compare_colors reports luma as a PSNR; its mean squared error comes back from it.
  if (std::isfinite(e->y_psnr)) y_sq_ += 255.0 * 255.0 / std::pow(10.0, e->y_psnr / 10) * n;
  total_.max_abs_error = std::max(total_.max_abs_error, e->max_abs_error);
  total_.max_euclidean_error = std::max(total_.max_euclidean_error, e->max_euclidean_error);
  count_ += reference.size();
  return {};
}

std::array<double, 5> ColorQualityAccumulator::sums() const {
  return {static_cast<double>(count_), sq_, y_sq_, static_cast<double>(total_.max_abs_error),
          total_.max_euclidean_error};
}

void ColorQualityAccumulator::merge(const std::array<double, 5>& s) {
  count_ += static_cast<std::uint64_t>(s[0]);
  sq_ += s[1];
  y_sq_ += s[2];
  total_.max_abs_error = std::max(total_.max_abs_error, static_cast<int>(s[3]));
  total_.max_euclidean_error = std::max(total_.max_euclidean_error, s[4]);
}

MetaColorQuality ColorQualityAccumulator::result(std::string_view reference_kind,
                                                 std::uint64_t payload_bytes) const {
  MetaColorQuality q;
  q.reference = std::string(reference_kind);
  if (count_ == 0) return q;
  ColorErrorStats total = total_;
  const auto count = static_cast<double>(count_);
  total.mse = sq_ / count;
  total.rgb_psnr = psnr_from_mse(total.mse);
  total.y_psnr = psnr_from_mse(y_sq_ / count);
  total.count = count_;
  q.error = total;
  q.bits_per_color = bits_per_color(payload_bytes, count_);
  return q;
}

Result<MetaColorQuality> measure_color_quality(std::span<const Rgb8> reference,
                                               const ColorDecoder& decoder,
                                               std::uint64_t payload_bytes,
                                               std::string_view reference_kind) {
  constexpr std::size_t kBlock = ColorStream::kBlockColors;
  std::vector<Rgb8> decoded(std::min<std::size_t>(kBlock, reference.size()));
  ColorQualityAccumulator acc;
  for (std::size_t first = 0; first < reference.size(); first += kBlock) {
    const std::span<Rgb8> block(decoded.data(), std::min(kBlock, reference.size() - first));
    decoder.decode(first, block);
    VOXDAG_RETURN_IF_ERROR(acc.add(reference.subspan(first, block.size()), block));
  }
  return acc.result(reference_kind, payload_bytes);
}

}  // namespace voxdag
