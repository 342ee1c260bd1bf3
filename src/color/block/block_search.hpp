// block_search.hpp (private) — the block codec's quantizer-step search for a PSNR target.
#pragma once

#include <cstdint>

#include "block_encoder.hpp"

namespace voxdag::block {

// The largest luma step whose sampled PSNR (blocks 0, stride, 2·stride, … of the job) reaches
// `psnr` (within 0.02 dB above it, or the best of 10 evaluations): PSNR is close to linear in
// log step, so a bracket of two evaluations (steps 3 and 24, widened by 4× until they bracket
// the target, within [0.05, 512]) and regula falsi (Illinois) in log step converge in a few
// passes over the sample. `stats` gets the sample's pass at the returned step (its context
// counts make the file's table). Cost: 3–12 sampled passes. Thread-safe (parallel passes).
double search_step(const EncodeJob& job, double psnr, std::uint64_t stride, PassStats& stats);

}  // namespace voxdag::block
