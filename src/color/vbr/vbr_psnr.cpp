// vbr's psnr= option: the threshold search of vbr_resolve_psnr (vbr_codec.hpp) over the shared
// knob search of color/quality_search.hpp.
#include <algorithm>
#include <cmath>

#include "color/quality_search.hpp"
#include "vbr_codec.hpp"

namespace voxdag {
namespace {

// Sample: 32 runs of one macro block each (at most 512 Ki colors).
constexpr detail::SampleShape kVbrSample{kVbrMacroSize, 32};

// The payload of `colors` through vbr at threshold t (the other options from `o`).
Result<std::vector<std::uint8_t>> vbr_encode_at(std::span<const Rgb8> colors, VbrOptions o,
                                                double t) {
  o.psnr = 0;
  o.threshold = t;
  const ColorCodec& vbr = vbr_codec();
  std::vector<std::uint8_t> payload(vbr.encode_bound(colors.size()));
  VOXDAG_ASSIGN_OR_RETURN(const std::size_t n, vbr.encode(colors, vbr_options_string(o), payload));
  payload.resize(n);
  return payload;
}

// Squared error of `colors` through vbr at threshold t (the other options from `o`).
Result<double> vbr_sse(std::span<const Rgb8> colors, const VbrOptions& o, double t) {
  VOXDAG_ASSIGN_OR_RETURN(const std::vector<std::uint8_t> payload, vbr_encode_at(colors, o, t));
  auto dec = vbr_codec().open(payload, colors.size());
  VOXDAG_RETURN_IF_ERROR(dec);
  std::vector<Rgb8> decoded(colors.size());
  (*dec)->decode(0, decoded);
  return detail::rgb_sse(colors, decoded);
}

// The threshold that always reaches `psnr` (see vbr_codec.hpp).
double safe_threshold(double psnr) {
  return std::sqrt(3.0) * std::pow(10.0, -psnr / 20.0);
}

// The search and the whole-stream check; `whole_sse(t)` measures the whole stream.
Result<VbrOptions> resolve(const std::vector<Rgb8>& sample, bool sample_is_whole,
                           std::uint64_t count, const VbrOptions& o,
                           const std::function<Result<double>(double)>& whole_sse) {
  if (o.psnr == 0) return o;
  const double safe = safe_threshold(o.psnr);
  VbrOptions out = o;
  out.psnr = 0;
  out.threshold = safe;
  if (count == 0 || safe >= 0.5) return out;
  const detail::KnobRange range{.cheap = 0.5, .dear = safe, .log_scale = true, .iterations = 8};
  auto t = detail::search_knob(sample, o.psnr, range,
                               [&](double k, std::span<const Rgb8> c) { return vbr_sse(c, o, k); });
  VOXDAG_RETURN_IF_ERROR(t);
  if (!sample_is_whole) {
    // While the whole stream misses, the threshold scaled by the measured error: the RMS error
    // grows about linearly with the threshold, so t·sqrt(target / measured) lands near the
    // target; 3 % lower (and at least ×0.97) so that a miss is not repeated, t_safe last.
    int fixes = 0;
    double last_sse = 0;
    const double target_sse = detail::mse_for_psnr(o.psnr) * 3.0 * static_cast<double>(count);
    auto measured = [&](double k) -> Result<double> {
      auto sse = whole_sse(k);
      if (sse) last_sse = *sse;
      return sse;
    };
    auto dearer = [&](double k) {
      const double scale = last_sse > 0 ? std::sqrt(target_sse / last_sse) : 0.85;
      return ++fixes < 3 ? std::max(safe, 0.97 * std::min(1.0, scale) * k) : safe;
    };
    t = detail::meet_on_whole(*t, o.psnr, count, 3, dearer, measured, "vbr", "threshold");
    VOXDAG_RETURN_IF_ERROR(t);
  } else if (*t != safe) {
    // Bytes are not monotone in the threshold (greedy merges, then the cut): on a stream the
    // sample holds whole, keep the safe threshold when it is the smaller payload, so psnr= never
    // costs more than the threshold that provably reaches the target.
    auto at_t = vbr_encode_at(sample, o, *t);
    VOXDAG_RETURN_IF_ERROR(at_t);
    auto at_safe = vbr_encode_at(sample, o, safe);
    VOXDAG_RETURN_IF_ERROR(at_safe);
    if (at_safe->size() < at_t->size()) t = safe;
  }
  out.threshold = *t;
  return out;
}

}  // namespace

Result<VbrOptions> vbr_resolve_psnr(std::span<const Rgb8> colors, const VbrOptions& o) {
  if (o.psnr == 0) return o;
  return resolve(
      detail::quality_sample(colors, kVbrSample),
      detail::sample_is_whole(colors.size(), kVbrSample), colors.size(), o,
      [&](double t) -> Result<double> {
        double sse = 0;
        for (std::uint64_t first = 0; first < colors.size(); first += ColorStream::kBlockColors) {
          auto s = vbr_sse(colors.subspan(first, std::min<std::uint64_t>(ColorStream::kBlockColors,
                                                                         colors.size() - first)),
                           o, t);
          if (!s) return s;
          sse += *s;
        }
        return sse;
      });
}

Result<VbrOptions> vbr_resolve_psnr(const ColorStream& colors, const VbrOptions& o) {
  if (o.psnr == 0) return o;
  auto sample = detail::quality_sample(colors, kVbrSample);
  VOXDAG_RETURN_IF_ERROR(sample);
  return resolve(*sample, detail::sample_is_whole(colors.size(), kVbrSample), colors.size(), o,
                 [&](double t) -> Result<double> {
                   double sse = 0;
                   auto r = colors.for_each_block(
                       [&](std::uint64_t, std::span<const Rgb8> block) -> Result<void> {
                         auto s = vbr_sse(block, o, t);
                         VOXDAG_RETURN_IF_ERROR(s);
                         sse += *s;
                         return {};
                       });
                   VOXDAG_RETURN_IF_ERROR(r);
                   return sse;
                 });
}

}  // namespace voxdag
