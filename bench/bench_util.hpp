// Helpers shared by the benchmark programs (bench_*.cpp).
#pragma once

#include <algorithm>
#include <vector>

namespace voxdag::bench {

// The median of the samples (the upper middle one of an even count); 0 when there are none.
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

}  // namespace voxdag::bench
