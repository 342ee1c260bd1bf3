// The block codec's quantizer-step search (see block_search.hpp).
#include "block_search.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace voxdag::block {

double search_step(const EncodeJob& job, double psnr, std::uint64_t stride, PassStats& stats) {
  const double lo_bound = std::log(0.05), hi_bound = std::log(512.0);
  auto eval = [&](double x, PassStats& st) {
    st = sampled_pass(job, std::exp(x), stride);
    return std::min(st.psnr(), 200.0) - psnr;  // decreasing in x; >= 0 meets the target
  };
  double xl = std::log(3.0), xh = std::log(24.0);
  PassStats sl, sh;
  double fl = eval(xl, sl), fh = eval(xh, sh);
  while (fl < 0 && xl > lo_bound) {  // even the small step misses: go smaller
    xh = xl, fh = fl, sh = std::move(sl);
    xl = std::max(lo_bound, xl - std::log(4.0));
    fl = eval(xl, sl);
  }
  while (fh >= 0 && xh < hi_bound) {  // even the large step meets it: go larger
    xl = xh, fl = fh, sl = std::move(sh);
    xh = std::min(hi_bound, xh + std::log(4.0));
    fh = eval(xh, sh);
  }
  if (fl < 0 || fh >= 0) {  // at a bound of the step range
    stats = fh >= 0 ? std::move(sh) : std::move(sl);
    return std::exp(fh >= 0 ? xh : xl);
  }
  int side = 0;
  double excess = fl;  // the feasible end's true excess (fl may be halved by Illinois)
  for (int it = 0; it < 10 && excess > 0.02; ++it) {
    double x = xh - fh * (xh - xl) / (fh - fl);
    if (!(x > xl && x < xh)) x = 0.5 * (xl + xh);
    PassStats sx;
    const double fx = eval(x, sx);
    if (fx >= 0) {
      xl = x, fl = fx, excess = fx, sl = std::move(sx);
      if (side == -1) fh *= 0.5;  // Illinois: halve the stale end's value
      side = -1;
    } else {
      xh = x, fh = fx;
      if (side == 1) fl *= 0.5;
      side = 1;
    }
  }
  stats = std::move(sl);
  return std::exp(xl);
}

}  // namespace voxdag::block
