// Exact triangle / axis-aligned box overlap by the separating axis theorem (Akenine-Möller 2001):
// the triangle and the box are disjoint exactly when one of 13 axes separates their projections:
// the 3 box face normals, the triangle normal, and the 9 cross products of box axes with edges.
#include <algorithm>
#include <cmath>

#include "voxdag/voxelize.hpp"
#include "core/vec3.hpp"

namespace voxdag {
namespace {

using namespace vec3;

// True when `axis` separates the triangle (already relative to the box center) from the box.
bool separates(const V3& axis, const V3 (&t)[3], const V3& half) {
  const double p0 = dot(axis, t[0]), p1 = dot(axis, t[1]), p2 = dot(axis, t[2]);
  const double r =
      half[0] * std::abs(axis[0]) + half[1] * std::abs(axis[1]) + half[2] * std::abs(axis[2]);
  return std::min({p0, p1, p2}) > r || std::max({p0, p1, p2}) < -r;
}

}  // namespace

bool triangle_box_overlap(const std::array<double, 3>& center, const std::array<double, 3>& half,
                          const std::array<std::array<double, 3>, 3>& v) {
  const V3 t[3] = {sub(v[0], center), sub(v[1], center), sub(v[2], center)};
  const V3 e[3] = {sub(t[1], t[0]), sub(t[2], t[1]), sub(t[0], t[2])};
  // The triangle's plane first: cheapest rejection of most candidate boxes.
  const V3 n = cross(e[0], e[1]);
  const double r = half[0] * std::abs(n[0]) + half[1] * std::abs(n[1]) + half[2] * std::abs(n[2]);
  if (std::abs(dot(n, t[0])) > r) return false;
  // Box face normals: the bounding boxes must overlap.
  for (int a = 0; a < 3; ++a) {
    if (std::min({t[0][a], t[1][a], t[2][a]}) > half[a] ||
        std::max({t[0][a], t[1][a], t[2][a]}) < -half[a]) {
      return false;
    }
  }
  // Edge × box axis.
  for (const V3& ed : e) {
    if (separates(V3{0, -ed[2], ed[1]}, t, half)) return false;
    if (separates(V3{ed[2], 0, -ed[0]}, t, half)) return false;
    if (separates(V3{-ed[1], ed[0], 0}, t, half)) return false;
  }
  return true;
}

}  // namespace voxdag
