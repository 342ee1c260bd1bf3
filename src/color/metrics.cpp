#include "voxdag/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

namespace voxdag {

double psnr_from_mse(double mse) {
  if (mse <= 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(255.0 * 255.0 / mse);
}

double luma709(Rgb8 c) {
  return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
}

double bits_per_color(std::uint64_t payload_bytes, std::uint64_t colors) {
  if (colors == 0) return 0;
  return static_cast<double>(payload_bytes) * 8.0 / static_cast<double>(colors);
}

Result<ColorErrorStats> compare_colors(std::span<const Rgb8> reference,
                                       std::span<const Rgb8> decoded) {
  if (reference.size() != decoded.size())
    return fail(ErrorCode::kInvalidArgument,
                "color streams differ in length: " + std::to_string(reference.size()) + " vs " +
                    std::to_string(decoded.size()));
  if (reference.empty()) return fail(ErrorCode::kEmpty, "no colors to compare");
  ColorErrorStats s;
  s.count = reference.size();
  // Integer sums of squared channel errors are exact (each term <= 3·255²).
  std::uint64_t sq_sum = 0;
  double y_sum = 0;
  std::int64_t max_sq = 0;
  int max_abs = 0;
  for (std::size_t i = 0; i < reference.size(); ++i) {
    const Rgb8 a = reference[i], b = decoded[i];
    const int dr = int(a.r) - int(b.r), dg = int(a.g) - int(b.g), db = int(a.b) - int(b.b);
    const std::int64_t sq = std::int64_t(dr) * dr + std::int64_t(dg) * dg + std::int64_t(db) * db;
    sq_sum += static_cast<std::uint64_t>(sq);
    max_sq = std::max(max_sq, sq);
    max_abs = std::max({max_abs, std::abs(dr), std::abs(dg), std::abs(db)});
    const double dy = luma709(a) - luma709(b);
    y_sum += dy * dy;
  }
  const double n = static_cast<double>(s.count);
  s.mse = static_cast<double>(sq_sum) / (3.0 * n);
  s.rgb_psnr = psnr_from_mse(s.mse);
  const double y_mse = y_sum / n;
  // Luma of identical colors is bit-identical, so y_mse is exactly 0 only for equal streams;
  // guard against rounding noise below 1e-12.
  s.y_psnr = psnr_from_mse(y_mse < 1e-12 ? 0.0 : y_mse);
  s.max_abs_error = max_abs;
  s.max_euclidean_error = std::sqrt(static_cast<double>(max_sq)) / 255.0;
  return s;
}

}  // namespace voxdag
