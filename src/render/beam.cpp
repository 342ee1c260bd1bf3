// Beam pre-pass: the cones of pixel blocks (the walk of the cone is the template in beam.hpp).
#include "voxdag/beam.hpp"

#include <cmath>

#include "core/vec3.hpp"

namespace voxdag {

std::optional<Beam> make_beam(const Vec3& origin, std::span<const Vec3> dirs) {
  if (dirs.empty()) return std::nullopt;
  Vec3 sum{0, 0, 0};
  for (const Vec3& d : dirs) {
    const double len = vec3::length(d);
    if (!(len > 0) || !std::isfinite(len)) return std::nullopt;
    sum = vec3::add(sum, vec3::mul(d, 1.0 / len));
  }
  const double sum_len = vec3::length(sum);
  if (!(sum_len > 0)) return std::nullopt;
  Beam b;
  b.origin = origin;
  b.axis = vec3::mul(sum, 1.0 / sum_len);
  double cos_min = 1;
  for (const Vec3& d : dirs) {
    cos_min = std::min(cos_min, vec3::dot(b.axis, d) / vec3::length(d));
  }
  const double theta = std::acos(std::clamp(cos_min, -1.0, 1.0)) + 1e-7;
  constexpr double kMaxHalfAngle = 1.0471975511965976;  // 60 degrees
  if (!(theta < kMaxHalfAngle)) return std::nullopt;
  b.cos_half = std::cos(theta);
  b.sin_half = std::sin(theta);
  b.tan_half = std::tan(theta);
  return b;
}

std::optional<Beam> block_beam(const CameraFrame& frame, std::uint32_t width, std::uint32_t height,
                               std::uint32_t x0, std::uint32_t y0, std::uint32_t x1,
                               std::uint32_t y1) {
  const Vec3 corners[4] = {frame_ray_at(frame, width, height, x0, y0).dir,
                           frame_ray_at(frame, width, height, x1, y0).dir,
                           frame_ray_at(frame, width, height, x0, y1).dir,
                           frame_ray_at(frame, width, height, x1, y1).dir};
  return make_beam(frame.eye, corners);
}

}  // namespace voxdag
