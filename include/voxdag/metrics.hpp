// voxdag/metrics.hpp — error metrics between a color stream and its decoded version.
//
// All figures compare two equal-length streams of 8-bit sRGB colors, position by position.
// PSNR uses peak 255 and is +infinity when the streams are identical. Functions are pure,
// allocation-free and thread-safe.
#pragma once

#include <cstdint>
#include <span>

#include "voxdag/srgb.hpp"
#include "voxdag/error.hpp"

namespace voxdag {

struct ColorErrorStats {
  std::uint64_t count = 0;         // number of colors compared
  double mse = 0;                  // mean squared error over all channels (0–255 scale)
  double rgb_psnr = 0;             // 10·log10(255² / mse) over R, G and B together, dB
  double y_psnr = 0;               // PSNR of BT.709 luma Y' = .2126R' + .7152G' + .0722B', dB
  int max_abs_error = 0;           // largest |a − b| over all channels of all colors (0–255)
  double max_euclidean_error = 0;  // largest RGB distance, channels on a 0–1 scale (0–√3)
};

// Compares `reference` with `decoded`. Cost O(n), no allocation. Fails with kInvalidArgument when
// the lengths differ and kEmpty when both are empty.
Result<ColorErrorStats> compare_colors(std::span<const Rgb8> reference,
                                       std::span<const Rgb8> decoded);

// PSNR in dB of a mean squared error with peak 255: +infinity for mse == 0.
double psnr_from_mse(double mse);

// BT.709 luma of the sRGB (gamma-encoded) values, on the 0–255 scale. No allocation.
double luma709(Rgb8 c);

// Bits per color of a payload: payload_bytes · 8 / colors; 0 when colors == 0.
double bits_per_color(std::uint64_t payload_bytes, std::uint64_t colors);

}  // namespace voxdag
