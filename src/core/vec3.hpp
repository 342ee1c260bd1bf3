// Small double-precision 3-vector helpers shared by the voxelizer and the renderer
// (private header).
#pragma once

#include <array>
#include <cmath>

namespace voxdag::vec3 {

using V3 = std::array<double, 3>;

inline V3 sub(const V3& a, const V3& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
inline V3 add(const V3& a, const V3& b) {
  return {a[0] + b[0], a[1] + b[1], a[2] + b[2]};
}
inline V3 mul(const V3& a, double s) {
  return {a[0] * s, a[1] * s, a[2] * s};
}
inline V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline double dot(const V3& a, const V3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
inline double length(const V3& a) {
  return std::sqrt(dot(a, a));
}
// a / |a|, or a itself when it is zero.
inline V3 normalize(const V3& a) {
  const double n = length(a);
  return n > 0 ? mul(a, 1.0 / n) : a;
}

}  // namespace voxdag::vec3
