// Surface voxelization: per-triangle voxel enumeration (SAT), colour sampling, parallel merge.
#include "voxdag/voxelize.hpp"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <fstream>
#include <limits>
#include <string>

#include <fmt/format.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>
#include <tsl/robin_map.h>

#include "voxdag/color.hpp"
#include "voxdag/morton.hpp"
#include "voxelize/vec3.hpp"

namespace voxdag {
namespace {

using namespace vec3;

// Cells are half-open [i, i + 1): the test box of cell i is shifted down by kShift so that a
// triangle lying exactly on a grid plane belongs to the cell above it only. The last cell of
// each axis also owns the grid's upper face.
constexpr double kShift = 1e-7;
// Slack added to candidate cell ranges so that rounding never drops a cell the SAT would accept.
constexpr double kMargin = 1e-6;
// Spacing of the sample grid, in cells (below the voxel size even on a 45° slope).
constexpr double kSpacing = 0.5;

// ---------------------------------------------------------------- textures

struct Level {
  std::uint32_t w = 0, h = 0;
  const std::uint8_t* rgba = nullptr;
  std::vector<std::uint8_t> storage;  // levels >= 1 own their texels
};

struct MipChain {
  std::vector<Level> levels;
};

float g_lin[256];  // sRGB byte -> linear, filled once (thread-safe static init below)

void init_tables() {
  static const bool done = [] {
    for (int i = 0; i < 256; ++i) g_lin[i] = srgb_to_linear(static_cast<std::uint8_t>(i));
    return true;
  }();
  (void)done;
}

// Box-filtered chain down to 1×1, averaged in linear light (alpha linearly). Odd sizes clamp
// the 2×2 footprint at the last row/column.
MipChain build_mips(const Image& img) {
  MipChain chain;
  Level base;
  base.w = img.width;
  base.h = img.height;
  base.rgba = img.rgba.data();
  chain.levels.push_back(std::move(base));
  while (chain.levels.back().w > 1 || chain.levels.back().h > 1) {
    const Level& src = chain.levels.back();
    Level dst;
    dst.w = std::max(1u, src.w / 2);
    dst.h = std::max(1u, src.h / 2);
    dst.storage.resize(std::size_t{dst.w} * dst.h * 4);
    for (std::uint32_t y = 0; y < dst.h; ++y) {
      const std::uint32_t y0 = std::min(2 * y, src.h - 1), y1 = std::min(2 * y + 1, src.h - 1);
      for (std::uint32_t x = 0; x < dst.w; ++x) {
        const std::uint32_t x0 = std::min(2 * x, src.w - 1), x1 = std::min(2 * x + 1, src.w - 1);
        const std::uint8_t* t[4] = {src.rgba + (std::size_t{y0} * src.w + x0) * 4,
                                    src.rgba + (std::size_t{y0} * src.w + x1) * 4,
                                    src.rgba + (std::size_t{y1} * src.w + x0) * 4,
                                    src.rgba + (std::size_t{y1} * src.w + x1) * 4};
        std::uint8_t* o = dst.storage.data() + (std::size_t{y} * dst.w + x) * 4;
        for (int c = 0; c < 3; ++c) {
          const float s = g_lin[t[0][c]] + g_lin[t[1][c]] + g_lin[t[2][c]] + g_lin[t[3][c]];
          o[c] = linear_to_srgb(0.25f * s);
        }
        o[3] = static_cast<std::uint8_t>((t[0][3] + t[1][3] + t[2][3] + t[3][3] + 2) / 4);
      }
    }
    dst.rgba = dst.storage.data();
    chain.levels.push_back(std::move(dst));
  }
  return chain;
}

// Brings a coordinate into a small range with the same wrapped result, so that integer
// conversions below cannot overflow whatever the mesh's texture coordinates are.
float reduce(float u, WrapMode m) {
  switch (m) {
    case WrapMode::kRepeat:
      return u - std::floor(u);
    case WrapMode::kMirror:
      return u - 2.0f * std::floor(0.5f * u);
    case WrapMode::kClamp:
    default:
      return std::clamp(u, -1.0f, 2.0f);
  }
}

int wrap(int i, int n, WrapMode m) {
  switch (m) {
    case WrapMode::kRepeat:
      return ((i % n) + n) % n;
    case WrapMode::kMirror: {
      const int p = ((i % (2 * n)) + 2 * n) % (2 * n);
      return p < n ? p : 2 * n - 1 - p;
    }
    case WrapMode::kClamp:
    default:
      return std::clamp(i, 0, n - 1);
  }
}

// Bilinear fetch of linear RGB at one level; u, v already reduced.
void bilinear(const Level& l, WrapMode wu, WrapMode wv, float u, float v, float out[3]) {
  const float x = u * static_cast<float>(l.w) - 0.5f, y = v * static_cast<float>(l.h) - 0.5f;
  const float fx0 = std::floor(x), fy0 = std::floor(y);
  const float fx = x - fx0, fy = y - fy0;
  const int n = static_cast<int>(l.w), m = static_cast<int>(l.h);
  const int x0 = wrap(static_cast<int>(fx0), n, wu), x1 = wrap(static_cast<int>(fx0) + 1, n, wu);
  const int y0 = wrap(static_cast<int>(fy0), m, wv), y1 = wrap(static_cast<int>(fy0) + 1, m, wv);
  const std::uint8_t* a = l.rgba + (std::size_t(y0) * l.w + x0) * 4;
  const std::uint8_t* b = l.rgba + (std::size_t(y0) * l.w + x1) * 4;
  const std::uint8_t* c = l.rgba + (std::size_t(y1) * l.w + x0) * 4;
  const std::uint8_t* d = l.rgba + (std::size_t(y1) * l.w + x1) * 4;
  const float wa = (1 - fx) * (1 - fy), wb = fx * (1 - fy), wc = (1 - fx) * fy, wd = fx * fy;
  for (int k = 0; k < 3; ++k) {
    out[k] = wa * g_lin[a[k]] + wb * g_lin[b[k]] + wc * g_lin[c[k]] + wd * g_lin[d[k]];
  }
}

// Trilinear fetch: bilinear at the two levels around `lod`, blended.
void fetch(const MipChain& chain, WrapMode wu, WrapMode wv, float u, float v, float lod,
           float out[3]) {
  u = reduce(u, wu);
  v = reduce(v, wv);
  const int top = static_cast<int>(chain.levels.size()) - 1;
  lod = std::clamp(lod, 0.0f, static_cast<float>(top));
  const int l0 = static_cast<int>(lod);
  const int l1 = std::min(l0 + 1, top);
  const float f = lod - static_cast<float>(l0);
  bilinear(chain.levels[l0], wu, wv, u, v, out);
  if (f > 1e-3f && l1 != l0) {
    float o1[3];
    bilinear(chain.levels[l1], wu, wv, u, v, o1);
    for (int k = 0; k < 3; ++k) out[k] = (1 - f) * out[k] + f * o1[k];
  }
}

// ---------------------------------------------------------------- geometry helpers

// Barycentric coordinates (of corners 1 and 2) of the point of triangle a b c nearest to p,
// following the Voronoi regions of the vertices, edges and face.
std::array<double, 2> closest_point_bary(const V3& p, const V3& a, const V3& b, const V3& c) {
  const V3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return {0, 0};
  const V3 bp = sub(p, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return {1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double t = d1 / (d1 - d3);
    return {t, 0};
  }
  const V3 cp = sub(p, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return {0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double t = d2 / (d2 - d6);
    return {0, t};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {1 - t, t};
  }
  const double denom = 1.0 / (va + vb + vc);
  return {vb * denom, vc * denom};
}

// ---------------------------------------------------------------- the voxelizer

struct Pair {
  std::uint64_t code;
  std::uint32_t tri;
  float weight;   // area of the triangle inside the voxel, in voxel units²
  float r, g, b;  // mean linear color of that piece
};

struct Context {
  const Mesh* mesh = nullptr;
  std::vector<MipChain> mips;
  std::uint32_t n = 0;  // resolution
  V3 origin{};
  double scale = 1;  // grid cells per world unit
  std::uint64_t max_pairs = 0;
  mutable std::atomic<bool> overflow{false};  // set when a thread exceeded max_pairs
};

struct LocalVoxel {
  std::uint64_t code;
  std::uint32_t x, y, z;
  double w = 0, r = 0, g = 0, b = 0;
};

// Morton codes of one surface share their low bits in long runs; std::hash is the identity, so
// the codes are mixed (the murmur3 finalizer) before robin_map takes the low bits.
struct CodeHash {
  std::size_t operator()(std::uint64_t k) const {
    k ^= k >> 33;
    k *= 0xff51afd7ed558ccdULL;
    k ^= k >> 33;
    k *= 0xc4ceb9fe1a85ec53ULL;
    k ^= k >> 33;
    return static_cast<std::size_t>(k);
  }
};

// Scratch space reused across the triangles one thread processes.
struct Scratch {
  std::vector<LocalVoxel> voxels;
  tsl::robin_map<std::uint64_t, std::uint32_t, CodeHash> index;
  std::vector<Pair> out;
};

class TriangleVoxelizer {
 public:
  TriangleVoxelizer(const Context& ctx, Scratch& s) : ctx_(ctx), s_(s) {}
  void run(std::uint32_t tri_index);

 private:
  void color_at(double b1, double b2, float out[3]) const;
  void enumerate();
  std::int64_t find(std::uint64_t code);
  double sample();

  const Context& ctx_;
  Scratch& s_;
  const MeshTriangle* t_ = nullptr;
  const Material* mat_ = nullptr;
  const MipChain* chain_ = nullptr;
  V3 q_[3]{};
  float lod_ = 0;
  bool use_map_ = false;
};

void TriangleVoxelizer::color_at(double b1, double b2, float out[3]) const {
  const float w1 = static_cast<float>(b1), w2 = static_cast<float>(b2), w0 = 1.0f - w1 - w2;
  const auto& c = t_->color;
  for (int k = 0; k < 3; ++k) {
    out[k] = mat_->base_color[k] * (w0 * c[0][k] + w1 * c[1][k] + w2 * c[2][k]);
  }
  if (chain_) {
    const auto& uv = t_->uv;
    const float u = w0 * uv[0][0] + w1 * uv[1][0] + w2 * uv[2][0];
    const float v = w0 * uv[0][1] + w1 * uv[1][1] + w2 * uv[2][1];
    float tex[3];
    fetch(*chain_, mat_->wrap_u, mat_->wrap_v, u, v, lod_, tex);
    for (int k = 0; k < 3; ++k) out[k] *= tex[k];
  }
}

std::int64_t TriangleVoxelizer::find(std::uint64_t code) {
  if (use_map_) {
    auto it = s_.index.find(code);
    return it == s_.index.end() ? -1 : it->second;
  }
  for (std::size_t i = 0; i < s_.voxels.size(); ++i)
    if (s_.voxels[i].code == code) return static_cast<std::int64_t>(i);
  return -1;
}

// Collects the cells the triangle overlaps into s_.voxels: over the columns along the normal's
// dominant axis k, for each strip of the first other axis the range of the second that the
// projected triangle covers, then the plane's range along k, each candidate checked by SAT.
void TriangleVoxelizer::enumerate() {
  const double nmax = static_cast<double>(ctx_.n);
  const std::int64_t last = static_cast<std::int64_t>(ctx_.n) - 1;
  const V3 nrm = cross(sub(q_[1], q_[0]), sub(q_[2], q_[0]));
  int k = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(nrm[a]) > std::abs(nrm[k])) k = a;
  const int u = (k + 1) % 3, v = (k + 2) % 3;
  // Cells whose (shifted) box can meet the coordinate range [mn, mx], with a margin for
  // rounding; the SAT decides.
  auto cell_lo = [&](double mn) {
    return static_cast<std::int64_t>(
        std::ceil(std::clamp(mn, -2.0, nmax + 2) + kShift - 1 - kMargin));
  };
  auto cell_hi = [&](double mx) {
    return static_cast<std::int64_t>(std::floor(std::clamp(mx, -2.0, nmax + 2) + kShift + kMargin));
  };
  std::int64_t lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::max<std::int64_t>(0, cell_lo(std::min({q_[0][a], q_[1][a], q_[2][a]})));
    hi[a] = std::min<std::int64_t>(last, cell_hi(std::max({q_[0][a], q_[1][a], q_[2][a]})));
  }
  const double d = dot(nrm, q_[0]);
  auto cell_box = [&](std::int64_t i, double& c, double& h) {
    const double a = static_cast<double>(i) - kShift;
    const double b = i == last ? nmax + kShift : static_cast<double>(i + 1) - kShift;
    c = 0.5 * (a + b);
    h = 0.5 * (b - a);
  };
  const std::array<std::array<double, 3>, 3> tri = {q_[0], q_[1], q_[2]};
  for (std::int64_t iu = lo[u]; iu <= hi[u]; ++iu) {
    // Range of v over the triangle within the strip u in [iu, iu + 1].
    const double s0 = static_cast<double>(iu) - kShift - kMargin;
    const double s1 = static_cast<double>(iu + 1) + kMargin;
    double vmin = std::numeric_limits<double>::infinity(), vmax = -vmin;
    for (int e = 0; e < 3; ++e) {
      const V3& a = q_[e];
      const V3& b = q_[(e + 1) % 3];
      const double du = b[u] - a[u];
      double t0 = 0, t1 = 1;
      if (du == 0) {
        if (a[u] < s0 || a[u] > s1) continue;
      } else {
        double ta = (s0 - a[u]) / du, tb = (s1 - a[u]) / du;
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(0.0, ta);
        t1 = std::min(1.0, tb);
        if (t0 > t1) continue;
      }
      const double va = a[v] + t0 * (b[v] - a[v]), vb = a[v] + t1 * (b[v] - a[v]);
      vmin = std::min({vmin, va, vb});
      vmax = std::max({vmax, va, vb});
    }
    if (vmin > vmax) continue;
    // Also only where the plane is inside the grid along k: for fixed u the plane's k
    // coordinate is linear in v, so the v values with k in [-1, N+1] over the strip are the hull
    // of the intervals at its two edges. Keeps a huge triangle crossing a corner of the grid
    // from visiting every column of its projection.
    if (nrm[v] != 0) {
      double wlo = std::numeric_limits<double>::infinity(), whi = -wlo;
      for (const double uu : {s0, s1}) {
        const double c = d - nrm[u] * uu;
        const double a = (c - nrm[k] * (nmax + 1)) / nrm[v], b = (c + nrm[k]) / nrm[v];
        wlo = std::min({wlo, a, b});
        whi = std::max({whi, a, b});
      }
      vmin = std::max(vmin, wlo);
      vmax = std::min(vmax, whi);
      if (vmin > vmax) continue;
    }
    const std::int64_t v_lo = std::max(lo[v], cell_lo(vmin));
    const std::int64_t v_hi = std::min(hi[v], cell_hi(vmax));
    for (std::int64_t iv = v_lo; iv <= v_hi; ++iv) {
      // Plane's range along k over the column's four corners.
      double wmin = std::numeric_limits<double>::infinity(), wmax = -wmin;
      for (int cu = 0; cu < 2; ++cu) {
        for (int cv = 0; cv < 2; ++cv) {
          const double xu = static_cast<double>(iu + cu), xv = static_cast<double>(iv + cv);
          const double w = (d - nrm[u] * xu - nrm[v] * xv) / nrm[k];
          wmin = std::min(wmin, w);
          wmax = std::max(wmax, w);
        }
      }
      const std::int64_t w_lo = std::max(lo[k], cell_lo(wmin));
      const std::int64_t w_hi = std::min(hi[k], cell_hi(wmax));
      for (std::int64_t iw = w_lo; iw <= w_hi; ++iw) {
        std::int64_t cell[3];
        cell[u] = iu;
        cell[v] = iv;
        cell[k] = iw;
        std::array<double, 3> c, h;
        for (int a = 0; a < 3; ++a) cell_box(cell[a], c[a], h[a]);
        if (!triangle_box_overlap(c, h, tri)) continue;
        LocalVoxel lv;
        lv.x = static_cast<std::uint32_t>(cell[0]);
        lv.y = static_cast<std::uint32_t>(cell[1]);
        lv.z = static_cast<std::uint32_t>(cell[2]);
        lv.code = morton_encode3(lv.x, lv.y, lv.z);
        s_.voxels.push_back(lv);
        if (s_.voxels.size() + s_.out.size() > ctx_.max_pairs) {
          ctx_.overflow.store(true, std::memory_order_relaxed);
          return;
        }
      }
    }
  }
}

// Samples the triangle on the grid of spacing kSpacing (in cells) of the plane perpendicular to
// its normal's dominant axis: every grid point inside the projected triangle (and inside the
// grid) is lifted onto the triangle; each stands for the same area, spacing² / |cos|, where
// cos is the normal's dominant component. Points of neighbouring triangles never coincide, so
// the samples are an even, shape-independent partition of the surface. A triangle holding no grid
// point gets its centroid as one sample of its full area. Returns the weight of one sample.
double TriangleVoxelizer::sample() {
  const V3 e1 = sub(q_[1], q_[0]), e2 = sub(q_[2], q_[0]);
  const V3 nrm = cross(e1, e2);
  int k = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(nrm[a]) > std::abs(nrm[k])) k = a;
  const int u = (k + 1) % 3, v = (k + 2) % 3;
  const double det = nrm[k];  // = e1[u] * e2[v] - e1[v] * e2[u]
  const double area = 0.5 * length(nrm);
  const double w_grid = kSpacing * kSpacing * length(nrm) / std::abs(det);
  const double nmax = static_cast<double>(ctx_.n);

  lod_ = 0;
  if (chain_) {
    const auto& uv = t_->uv;
    const Level& l0 = chain_->levels[0];
    const double du1 = (uv[1][0] - uv[0][0]) * l0.w, dv1 = (uv[1][1] - uv[0][1]) * l0.h;
    const double du2 = (uv[2][0] - uv[0][0]) * l0.w, dv2 = (uv[2][1] - uv[0][1]) * l0.h;
    const double uv_area = 0.5 * std::abs(du1 * dv2 - du2 * dv1);  // texels²
    // Texels covered by one sample: the footprint the mip level must match.
    const double texels = uv_area / area * std::min(w_grid, area);
    if (texels > 0 && std::isfinite(texels)) lod_ = static_cast<float>(0.5 * std::log2(texels));
  }

  std::uint64_t last_code = ~0ull;
  std::int64_t last_idx = -1;
  auto add_sample = [&](double b1, double b2, double weight) {
    const V3 p = add(q_[0], add(mul(e1, b1), mul(e2, b2)));
    std::uint32_t cell[3];
    for (int a = 0; a < 3; ++a) {
      if (!(p[a] >= 0) || p[a] > nmax) return;
      cell[a] = std::min(static_cast<std::uint32_t>(p[a]), ctx_.n - 1);
    }
    const std::uint64_t code = morton_encode3(cell[0], cell[1], cell[2]);
    if (code != last_code) {
      last_code = code;
      last_idx = find(code);
    }
    if (last_idx < 0) return;
    float col[3];
    color_at(b1, b2, col);
    LocalVoxel& lv = s_.voxels[static_cast<std::size_t>(last_idx)];
    lv.w += weight;
    lv.r += weight * col[0];
    lv.g += weight * col[1];
    lv.b += weight * col[2];
  };

  const double pu[3] = {q_[0][u], q_[1][u], q_[2][u]}, pv[3] = {q_[0][v], q_[1][v], q_[2][v]};
  const double vlo = std::max(0.0, std::min({pv[0], pv[1], pv[2]}));
  const double vhi = std::min(nmax, std::max({pv[0], pv[1], pv[2]}));
  std::uint64_t inside = 0;
  if (vlo <= vhi) {
    const auto j0 = static_cast<std::int64_t>(std::ceil(vlo / kSpacing - 0.5));
    const auto j1 = static_cast<std::int64_t>(std::floor(vhi / kSpacing - 0.5));
    for (std::int64_t j = j0; j <= j1; ++j) {
      const double vv = (static_cast<double>(j) + 0.5) * kSpacing;
      double ulo = std::numeric_limits<double>::infinity(), uhi = -ulo;
      for (int e = 0; e < 3; ++e) {
        const int f = (e + 1) % 3;
        if ((pv[e] - vv) * (pv[f] - vv) > 0 || pv[e] == pv[f]) continue;
        const double x = pu[e] + (vv - pv[e]) / (pv[f] - pv[e]) * (pu[f] - pu[e]);
        ulo = std::min(ulo, x);
        uhi = std::max(uhi, x);
      }
      ulo = std::max(ulo, 0.0);
      uhi = std::min(uhi, nmax);
      // Only where the plane is inside the grid along k too (w = wa - wb·u on this row), so that
      // a huge triangle crossing a corner of the grid costs what it covers.
      const double wa = (dot(nrm, q_[0]) - nrm[v] * vv) / det, wb = nrm[u] / det;
      if (wb == 0) {
        if (wa < -1 || wa > nmax + 1) continue;
      } else {
        double ua = (wa + 1) / wb, ub = (wa - nmax - 1) / wb;  // w = -1 and w = N + 1
        if (ua > ub) std::swap(ua, ub);
        ulo = std::max(ulo, ua);
        uhi = std::min(uhi, ub);
      }
      if (!(ulo <= uhi)) continue;
      const auto i0 = static_cast<std::int64_t>(std::ceil(ulo / kSpacing - 0.5));
      const auto i1 = static_cast<std::int64_t>(std::floor(uhi / kSpacing - 0.5));
      for (std::int64_t i = i0; i <= i1; ++i) {
        const double uu = (static_cast<double>(i) + 0.5) * kSpacing;
        const double du = uu - pu[0], dv = vv - pv[0];
        const double b1 = std::clamp((du * e2[v] - dv * e2[u]) / det, 0.0, 1.0);
        const double b2 = std::clamp((e1[u] * dv - e1[v] * du) / det, 0.0, 1.0 - b1);
        ++inside;
        add_sample(b1, b2, w_grid);
      }
    }
  }
  if (inside == 0) {
    add_sample(1.0 / 3, 1.0 / 3, area);
    return area;
  }
  return w_grid;
}

void TriangleVoxelizer::run(std::uint32_t tri_index) {
  const Mesh& mesh = *ctx_.mesh;
  t_ = &mesh.triangles[tri_index];
  mat_ = &mesh.materials[t_->material];
  chain_ = mat_->texture >= 0 ? &ctx_.mips[static_cast<std::size_t>(mat_->texture)] : nullptr;
  for (int c = 0; c < 3; ++c) {
    for (int a = 0; a < 3; ++a) {
      q_[c][a] = (static_cast<double>(t_->p[c][a]) - ctx_.origin[a]) * ctx_.scale;
    }
  }
  const V3 e1 = sub(q_[1], q_[0]), e2 = sub(q_[2], q_[0]);
  const double area = 0.5 * length(cross(e1, e2));
  if (!(area > 1e-14)) return;  // zero-area: no surface (NaN-safe)
  const double nmax = static_cast<double>(ctx_.n);
  for (int a = 0; a < 3; ++a) {
    const double mn = std::min({q_[0][a], q_[1][a], q_[2][a]});
    const double mx = std::max({q_[0][a], q_[1][a], q_[2][a]});
    if (mx < -kShift || mn > nmax + kShift) return;  // outside the grid
  }
  if (ctx_.overflow.load(std::memory_order_relaxed)) return;
  s_.voxels.clear();
  enumerate();
  if (s_.voxels.empty() || ctx_.overflow.load(std::memory_order_relaxed)) return;
  use_map_ = s_.voxels.size() > 24;
  if (use_map_) {
    if (s_.index.bucket_count() > 4 * s_.voxels.size() + 1024) {
      tsl::robin_map<std::uint64_t, std::uint32_t, CodeHash>().swap(s_.index);
    } else {
      s_.index.clear();
    }
    s_.index.reserve(s_.voxels.size());
    for (std::uint32_t i = 0; i < s_.voxels.size(); ++i) s_.index.emplace(s_.voxels[i].code, i);
  }

  sample();
  for (LocalVoxel& lv : s_.voxels) {
    Pair p;
    p.code = lv.code;
    p.tri = tri_index;
    if (lv.w > 0) {
      p.weight = static_cast<float>(lv.w);
      p.r = static_cast<float>(lv.r / lv.w);
      p.g = static_cast<float>(lv.g / lv.w);
      p.b = static_cast<float>(lv.b / lv.w);
    } else {
      // Touched but no sample inside: the color where the triangle comes nearest the center.
      const V3 center = {lv.x + 0.5, lv.y + 0.5, lv.z + 0.5};
      const auto bc = closest_point_bary(center, q_[0], q_[1], q_[2]);
      float col[3];
      color_at(bc[0], bc[1], col);
      p.weight = 0;  // marks a fallback: used only where no sample of any triangle fell
      p.r = col[0];
      p.g = col[1];
      p.b = col[2];
    }
    s_.out.push_back(p);
  }
}

bool is_power_of_two(std::uint32_t v) {
  return v && !(v & (v - 1));
}

std::string lower_ext(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

}  // namespace

Result<VoxelBounds> mesh_bounding_cube(const Mesh& mesh) {
  if (mesh.triangles.empty()) return fail(ErrorCode::kEmpty, "mesh has no triangles");
  const auto b = mesh.bounds();
  VoxelBounds out;
  double size = 0;
  for (int a = 0; a < 3; ++a) {
    out.min[a] = b[0][a];
    size = std::max(size, static_cast<double>(b[1][a]) - b[0][a]);
  }
  out.size = size > 0 && std::isfinite(size) ? size : 1.0;
  return out;
}

Result<VoxelSet> voxelize(const Mesh& mesh, const VoxelizeSettings& settings) {
  if (!is_power_of_two(settings.resolution) || settings.resolution < 4 ||
      settings.resolution > 65536) {
    return fail(
        ErrorCode::kInvalidArgument,
        fmt::format("resolution {} is not a power of two in [4, 65536]", settings.resolution));
  }
  if (auto v = mesh.validate(); !v) return tl::unexpected(v.error());
  if (mesh.triangles.size() > std::numeric_limits<std::uint32_t>::max()) {
    return fail(ErrorCode::kTooLarge, "more than 2^32 triangles");
  }
  VoxelBounds bounds;
  if (settings.bounds) {
    bounds = *settings.bounds;
    if (!std::isfinite(bounds.size) || !(bounds.size > 0) || !std::isfinite(bounds.min[0]) ||
        !std::isfinite(bounds.min[1]) || !std::isfinite(bounds.min[2])) {
      return fail(ErrorCode::kInvalidArgument, "bounds need a finite min corner and size > 0");
    }
  } else {
    auto b = mesh_bounding_cube(mesh);
    if (!b) return tl::unexpected(b.error());
    bounds = *b;
  }
  init_tables();

  Context ctx;
  ctx.mesh = &mesh;
  ctx.n = settings.resolution;
  ctx.origin = bounds.min;
  ctx.scale = static_cast<double>(settings.resolution) / bounds.size;
  ctx.max_pairs = settings.max_pairs;
  std::uint32_t levels = 0;
  while ((1u << levels) < settings.resolution) ++levels;

  tbb::task_arena arena(settings.threads ? static_cast<int>(settings.threads)
                                         : tbb::task_arena::automatic);
  ctx.mips.resize(mesh.images.size());
  arena.execute([&] {
    tbb::parallel_for(std::size_t{0}, mesh.images.size(),
                      [&](std::size_t i) { ctx.mips[i] = build_mips(mesh.images[i]); });
  });

  tbb::enumerable_thread_specific<Scratch> scratch;
  const std::uint64_t total = mesh.triangles.size();
  const std::uint64_t batch = std::max<std::uint64_t>(256, total / 200 + 1);
  if (!report(settings.progress, "voxelize", 0, total)) {
    return fail(ErrorCode::kInterrupted, "voxelization interrupted");
  }
  for (std::uint64_t start = 0; start < total; start += batch) {
    const std::uint64_t end = std::min(total, start + batch);
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<std::uint64_t>(start, end, 16),
                        [&](const tbb::blocked_range<std::uint64_t>& r) {
                          Scratch& s = scratch.local();
                          TriangleVoxelizer tv(ctx, s);
                          for (std::uint64_t i = r.begin(); i != r.end(); ++i)
                            tv.run(static_cast<std::uint32_t>(i));
                        });
    });
    std::uint64_t pairs = 0;
    for (const Scratch& s : scratch) pairs += s.out.size();
    if (pairs > settings.max_pairs || ctx.overflow.load()) {
      return fail(ErrorCode::kTooLarge,
                  fmt::format("more than {} triangle/voxel pairs (max_pairs); lower the resolution",
                              settings.max_pairs));
    }
    if (!report(settings.progress, "voxelize", end, total)) {
      return fail(ErrorCode::kInterrupted, "voxelization interrupted");
    }
  }
  ctx.mips.clear();

  // Merge: each worker's pairs sorted by (code, triangle), then a k-way merge in that order,
  // area-weighted means per code. The order is total, so the result is deterministic.
  if (!report(settings.progress, "merge", 0, 1)) {
    return fail(ErrorCode::kInterrupted, "voxelization interrupted");
  }
  std::vector<std::vector<Pair>> lists;
  for (Scratch& s : scratch) {
    if (!s.out.empty()) lists.push_back(std::move(s.out));
  }
  scratch.clear();
  if (lists.empty())
    return fail(ErrorCode::kEmpty, "no voxel touched by the mesh inside the bounds");
  auto less = [](const Pair& a, const Pair& b) {
    return a.code != b.code ? a.code < b.code : a.tri < b.tri;
  };
  std::size_t total_pairs = 0;
  for (auto& l : lists) {
    total_pairs += l.size();
    arena.execute([&] { tbb::parallel_sort(l.begin(), l.end(), less); });
  }
  // Heap of list heads, smallest (code, triangle) on top.
  std::vector<std::size_t> pos(lists.size(), 0);
  auto heap_less = [&](std::size_t x, std::size_t y) {
    return less(lists[y][pos[y]], lists[x][pos[x]]);
  };
  std::vector<std::size_t> heap;
  for (std::size_t k = 0; k < lists.size(); ++k) heap.push_back(k);
  std::make_heap(heap.begin(), heap.end(), heap_less);
  auto pop = [&]() -> const Pair* {  // next pair in order, nullptr at the end
    if (heap.empty()) return nullptr;
    std::pop_heap(heap.begin(), heap.end(), heap_less);
    const std::size_t k = heap.back();
    const Pair* p = &lists[k][pos[k]++];
    if (pos[k] < lists[k].size()) {
      std::push_heap(heap.begin(), heap.end(), heap_less);
    } else {
      heap.pop_back();
    }
    return p;
  };

  VoxelSet out;
  out.levels = std::max(levels, kMinLevels);
  out.codes.reserve(total_pairs);
  out.colors.reserve(total_pairs);
  // Non-finite colors can only come from a caller-built Mesh with NaN factors or vertex colors:
  // black rather than undefined behaviour.
  auto to8 = [](double x) {
    return linear_to_srgb(std::isfinite(x) ? static_cast<float>(x) : 0.0f);
  };
  const Pair* p = pop();
  while (p) {
    const std::uint64_t code = p->code;
    double w = 0, r = 0, g = 0, b = 0, pr = 0, pg = 0, pb = 0;
    std::size_t n = 0;
    for (; p && p->code == code; p = pop(), ++n) {
      w += p->weight;
      r += static_cast<double>(p->weight) * p->r;
      g += static_cast<double>(p->weight) * p->g;
      b += static_cast<double>(p->weight) * p->b;
      pr += p->r;
      pg += p->g;
      pb += p->b;
    }
    if (w > 0) {
      r /= w;
      g /= w;
      b /= w;
    } else {  // only fallback colors (no sample of any triangle fell here): their plain mean
      r = pr / static_cast<double>(n);
      g = pg / static_cast<double>(n);
      b = pb / static_cast<double>(n);
    }
    out.codes.push_back(code);
    out.colors.push_back(Rgb8{to8(r), to8(g), to8(b)});
  }
  lists.clear();
  if (!report(settings.progress, "merge", 1, 1)) {
    return fail(ErrorCode::kInterrupted, "voxelization interrupted");
  }
  return out;
}

Result<VoxelSet> voxelize_file(const std::filesystem::path& path,
                               const VoxelizeSettings& settings) {
  auto mesh = load_mesh(path);
  if (!mesh) return tl::unexpected(mesh.error());
  auto r = voxelize(*mesh, settings);
  if (!r) return tl::unexpected(with_file(r.error(), path.string()));
  return r;
}

bool is_mesh_file(const std::filesystem::path& path) {
  const std::string e = lower_ext(path);
  static const char* const kMesh[] = {".gltf", ".glb", ".obj", ".fbx",
                                      ".dae",  ".3ds", ".stl", ".off"};
  for (const char* m : kMesh)
    if (e == m) return true;
  if (e != ".ply") return false;
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::string header(64 * 1024, '\0');
  in.read(header.data(), static_cast<std::streamsize>(header.size()));
  header.resize(static_cast<std::size_t>(in.gcount()));
  if (header.rfind("ply", 0) != 0) return false;
  const std::size_t end = header.find("end_header");
  if (end == std::string::npos) return false;
  header.resize(end);
  std::size_t pos = 0;
  while ((pos = header.find("element", pos)) != std::string::npos) {
    const std::size_t eol = header.find('\n', pos);
    const std::string line = header.substr(pos, eol == std::string::npos ? eol : eol - pos);
    pos += 7;
    char name[64] = {0};
    unsigned long long count = 0;
    if (std::sscanf(line.c_str(), "element %63s %llu", name, &count) == 2 &&
        std::string(name) == "face" && count > 0) {
      return true;
    }
  }
  return false;
}

}  // namespace voxdag
