// Helpers shared by the benchmark programs (bench_*.cpp).
#pragma once

#include <algorithm>
#include <chrono>
#include <vector>

namespace voxdag::bench {

// The median of the samples (the upper middle one of an even count); 0 when there are none.
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

// Wall seconds of one call of f().
template <class F>
double time_s(F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace voxdag::bench
