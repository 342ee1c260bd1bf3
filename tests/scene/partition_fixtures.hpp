// Fixtures of the partition tests: a generated colored mesh, a point cloud file, and the
// comparison of two .vdag files section by section with META left out.
#pragma once

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "test_util.hpp"
#include "voxdag/format.hpp"
#include "voxdag/io.hpp"
#include "voxdag/partition.hpp"
#include "voxdag/scene.hpp"

namespace voxdag::test {

// An ASCII PLY mesh (faces, per-vertex colors from the position): a UV sphere and a torus
// around it, so that the surface crosses many chunks in all three axes. `twist` changes it.
inline void write_shapes_ply(const std::filesystem::path& path, int twist = 0) {
  struct V {
    double x, y, z;
  };
  std::vector<V> v;
  std::vector<std::array<int, 3>> f;
  auto grid = [&](int nu, int nv, auto&& point) {
    const int base = static_cast<int>(v.size());
    for (int i = 0; i <= nu; ++i)
      for (int j = 0; j <= nv; ++j) v.push_back(point(2 * M_PI * i / nu, M_PI * j / nv));
    for (int i = 0; i < nu; ++i)
      for (int j = 0; j < nv; ++j) {
        const int a = base + i * (nv + 1) + j, b = a + nv + 1;
        f.push_back({a, b, a + 1});
        f.push_back({a + 1, b, b + 1});
      }
  };
  grid(48, 24, [](double u, double t) {
    return V{0.5 + 0.3 * std::sin(t) * std::cos(u), 0.5 + 0.3 * std::sin(t) * std::sin(u),
             0.5 + 0.3 * std::cos(t)};
  });
  grid(64, 16, [&](double u, double t) {
    const double a = 2 * t + 0.1 * twist;  // 0..2π around the tube
    return V{0.5 + (0.4 + 0.08 * std::cos(a)) * std::cos(u),
             0.5 + (0.4 + 0.08 * std::cos(a)) * std::sin(u),
             0.5 + 0.08 * std::sin(a) + 0.1 * std::sin(3 * u)};
  });
  std::ofstream o(path);
  o << "ply\nformat ascii 1.0\nelement vertex " << v.size()
    << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty "
       "uchar green\nproperty uchar blue\nelement face "
    << f.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
  auto byte = [](double c) { return static_cast<int>(std::lround(std::clamp(c, 0.0, 1.0) * 255)); };
  for (const V& p : v)
    o << fmt::format("{:.6f} {:.6f} {:.6f} {} {} {}\n", p.x, p.y, p.z, byte(p.x), byte(p.y * p.y),
                     byte(0.5 + 0.5 * std::sin(9 * p.z)));
  for (const auto& t : f) o << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
}

// The sections of a .vdag file by tag, META left out.
inline std::map<std::string, std::vector<std::uint8_t>> sections_without_meta(
    const std::filesystem::path& path) {
  auto bytes = read_file_bytes(path);
  EXPECT_TRUE(bytes.has_value()) << path;
  std::map<std::string, std::vector<std::uint8_t>> out;
  if (!bytes) return out;
  auto layout = read_vdag_layout(*bytes, path.string());
  EXPECT_TRUE(layout.has_value()) << path;
  if (!layout) return out;
  for (const VdagSection& s : layout->sections) {
    if (s.tag_view() == "META") continue;
    out[std::string(s.tag_view())] =
        std::vector<std::uint8_t>(bytes->begin() + static_cast<std::ptrdiff_t>(s.offset),
                                  bytes->begin() + static_cast<std::ptrdiff_t>(s.offset + s.size));
  }
  return out;
}

// Builds the N parts of `input` into `dir`/part-I.vdagp; returns their paths.
inline std::vector<std::filesystem::path> build_parts(const std::filesystem::path& input,
                                                      const BuildSettings& settings,
                                                      std::uint32_t n,
                                                      const std::filesystem::path& dir,
                                                      const std::string& prefix = "part") {
  std::vector<std::filesystem::path> paths;
  for (std::uint32_t i = 0; i < n; ++i) {
    auto part = build_part(input, settings, {i, n});
    EXPECT_TRUE(part.has_value()) << (part ? "" : part.error().to_string());
    if (!part) return paths;
    paths.push_back(dir / fmt::format("{}-{}.vdagp", prefix, i));
    auto w = write_part(paths.back(), *part);
    EXPECT_TRUE(w.has_value()) << (w ? "" : w.error().to_string());
  }
  return paths;
}

}  // namespace voxdag::test
