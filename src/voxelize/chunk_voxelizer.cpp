// ChunkVoxelizer: SAT enumeration of a chunk's cells, the triangle's piece in each (clipped
// exactly) and its color there, and the fallback colors of cells touched without area (see
// chunk_voxelizer.hpp and docs/voxelize.md).
#include "voxelize/chunk_voxelizer.hpp"

#include <array>
#include <bit>
#include <limits>

#include "voxdag/srgb.hpp"
#include "voxdag/voxelize.hpp"

namespace voxdag::voxelizer {
namespace {

using namespace vec3;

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

}  // namespace

// Index of the largest component of |n|.
int dominant_axis(const V3& n) {
  int k = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(n[a]) > std::abs(n[k])) k = a;
  return k;
}

bool ChunkVoxelizer::setup(std::uint32_t tri) {
  const Mesh& mesh = *ctx_.mesh;
  tri_ = tri;
  t_ = &mesh.triangles[tri];
  mat_ = &mesh.materials[t_->material];
  chain_ = mat_->texture >= 0 ? &ctx_.mips[static_cast<std::size_t>(mat_->texture)] : nullptr;
  alpha_cut_ = mat_->alpha_mode == AlphaMode::kMask    ? mat_->alpha_cutoff
               : mat_->alpha_mode == AlphaMode::kBlend ? ctx_.blend_cutoff
                                                       : -1.0f;
  if (!ctx_.grid_triangle(tri, q_)) return false;
  e1_ = sub(q_[1], q_[0]);
  e2_ = sub(q_[2], q_[0]);
  nrm_ = cross(e1_, e2_);
  k_ = dominant_axis(nrm_);
  u_ = (k_ + 1) % 3;
  v_ = (k_ + 2) % 3;
  det_ = nrm_[k_];  // = e1[u] * e2[v] - e1[v] * e2[u]
  const double len = length(nrm_);
  area_scale_ = len / std::abs(det_);
  lod_ = 0;
  if (chain_) {
    const auto& uv = t_->uv;
    const texture::Level& l0 = chain_->levels[0];
    const double du1 = (uv[1][0] - uv[0][0]) * l0.w, dv1 = (uv[1][1] - uv[0][1]) * l0.h;
    const double du2 = (uv[2][0] - uv[0][0]) * l0.w, dv2 = (uv[2][1] - uv[0][1]) * l0.h;
    const double uv_area = 0.5 * std::abs(du1 * dv2 - du2 * dv1);  // texels²
    const double area = 0.5 * len;                                 // cells²
    // Texels under one voxel's piece of the triangle (a whole column's worth of surface, or
    // the whole triangle when it is smaller): the footprint the mip level must match.
    const double texels = uv_area / area * std::min(area_scale_, area);
    if (texels > 0 && std::isfinite(texels)) lod_ = static_cast<float>(0.5 * std::log2(texels));
  }
  return true;
}

void ChunkVoxelizer::color_at(double b1, double b2, float out[4]) const {
  const float w1 = static_cast<float>(b1), w2 = static_cast<float>(b2), w0 = 1.0f - w1 - w2;
  const auto& c = t_->color;
  for (int k = 0; k < 4; ++k) {
    out[k] = mat_->base_color[k] * (w0 * c[0][k] + w1 * c[1][k] + w2 * c[2][k]);
  }
  if (chain_) {
    const auto& uv = t_->uv;
    const float u = w0 * uv[0][0] + w1 * uv[1][0] + w2 * uv[2][0];
    const float v = w0 * uv[0][1] + w1 * uv[1][1] + w2 * uv[2][1];
    float tex[4];
    texture::fetch(*chain_, mat_->wrap_u, mat_->wrap_v, u, v, lod_, tex);
    for (int k = 0; k < 4; ++k) out[k] *= tex[k];
  }
}

// Adds the color of the triangle at the centroid (cu, cv) of its piece in cell idx, weighted by
// the piece's area (`projected` is the area of its projection along k); a piece of no area (the
// triangle only touches the cell) is listed for the fallback. The centroid is in the
// coordinates of its column, whose corner is (iu, iv).
void ChunkVoxelizer::add_piece(std::uint32_t idx, double projected, double cu, double cv, double iu,
                               double iv) {
  const double area = projected * area_scale_;
  if (!(area > 0)) {
    missing_.emplace_back(idx, tri_);
    return;
  }
  const double du = iu + cu - q_[0][u_], dv = iv + cv - q_[0][v_];
  const double b1 = std::clamp((du * e2_[v_] - dv * e2_[u_]) / det_, 0.0, 1.0);
  const double b2 = std::clamp((e1_[u_] * dv - e1_[v_] * du) / det_, 0.0, 1.0 - b1);
  float col[4];
  color_at(b1, b2, col);
  // Alpha-tested materials: a piece less opaque than the cutoff is no surface; kept ones weigh
  // their coverage too.
  float wf = static_cast<float>(area);
  if (alpha_cut_ >= 0) {
    if (!(col[3] >= alpha_cut_) || !(col[3] > 0)) return;
    wf *= std::min(col[3], 1.0f);
  }
  Acc& a = acc_[idx];
  a.w += wf;
  a.r += wf * col[0];
  a.g += wf * col[1];
  a.b += wf * col[2];
}

namespace {

// The test box of cell i along one axis (shifted by kShift; the last cell owns the upper face):
// center c, half size h.
inline void cell_box(std::int64_t i, std::int64_t last, double nmax, double& c, double& h) {
  const double a = static_cast<double>(i) - kShift;
  const double b = i == last ? nmax + kShift : static_cast<double>(i + 1) - kShift;
  c = 0.5 * (a + b);
  h = 0.5 * (b - a);
}

}  // namespace

bool ChunkVoxelizer::cover_setup(CoverFrame& f) const {
  const double nmax = static_cast<double>(ctx_.n);
  for (int a = 0; a < 3; ++a) {
    f.lo[a] = std::max(base_[a], cell_lo(std::min({q_[0][a], q_[1][a], q_[2][a]}), nmax));
    f.hi[a] = std::min(top_[a], cell_hi(std::max({q_[0][a], q_[1][a], q_[2][a]}), nmax));
    if (f.lo[a] > f.hi[a]) return false;
  }
  const int k = k_, u = u_, v = v_;
  f.d = dot(nrm_, q_[0]);
  f.tri = {q_[0], q_[1], q_[2]};
  f.sign = nrm_[k] > 0 ? 1.0 : -1.0;
  f.inv_nk = 1.0 / nrm_[k];
  f.gu = -nrm_[u] * f.inv_nk;
  f.gv = -nrm_[v] * f.inv_nk;
  for (int e = 0; e < 3; ++e) {
    const V3& a = q_[e];
    const V3& b = q_[(e + 1) % 3];
    f.ea[e] = -f.sign * (b[v] - a[v]);
    f.eb[e] = f.sign * (b[u] - a[u]);
    f.ec[e] = f.sign * ((b[v] - a[v]) * a[u] - (b[u] - a[u]) * a[v]);
    f.etol[e] = 1e-6 * (std::abs(f.ea[e]) + std::abs(f.eb[e])) * (1 + nmax);
  }
  return true;
}

bool ChunkVoxelizer::strip_range(const CoverFrame& f, std::int64_t iu, std::int64_t& v_lo,
                                 std::int64_t& v_hi) const {
  const double nmax = static_cast<double>(ctx_.n);
  const V3& nrm = nrm_;
  const int k = k_, u = u_, v = v_;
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
  if (vmin > vmax) return false;
  // Also only where the plane is inside the chunk along k (with one cell of slack): for fixed
  // u the plane's k coordinate is linear in v, so the v values with k in range over the strip
  // are the hull of the intervals at its two edges. Keeps a huge triangle crossing a corner of
  // the chunk from visiting every column of its projection.
  if (nrm[v] != 0) {
    const double k0 = static_cast<double>(base_[k]) - 1;
    const double k1 = static_cast<double>(top_[k]) + 2;
    double wlo = std::numeric_limits<double>::infinity(), whi = -wlo;
    for (const double uu : {s0, s1}) {
      const double c = f.d - nrm[u] * uu;
      const double a = (c - nrm[k] * k1) / nrm[v], b = (c - nrm[k] * k0) / nrm[v];
      wlo = std::min({wlo, a, b});
      whi = std::max({whi, a, b});
    }
    vmin = std::max(vmin, wlo);
    vmax = std::min(vmax, whi);
    if (vmin > vmax) return false;
  }
  v_lo = std::max(f.lo[v], cell_lo(vmin, nmax));
  v_hi = std::min(f.hi[v], cell_hi(vmax, nmax));
  return true;
}

void ChunkVoxelizer::prefetch_column(const CoverFrame& f, std::int64_t iu, std::int64_t iv,
                                     double w00) {
  const double nmax = static_cast<double>(ctx_.n);
  const std::int64_t n_lo =
      std::max(f.lo[k_], cell_lo(w00 + std::min(0.0, f.gu) + std::min(0.0, f.gv), nmax));
  const std::int64_t n_hi =
      std::min(f.hi[k_], cell_hi(w00 + std::max(0.0, f.gu) + std::max(0.0, f.gv), nmax));
  std::int64_t cell[3];
  cell[u_] = iu;
  cell[v_] = iv;
  for (std::int64_t iw = n_lo; iw <= n_hi; ++iw) {
    cell[k_] = iw;
    __builtin_prefetch(&acc_[local_index(cell)], 1);
  }
}

void ChunkVoxelizer::column_piece(bool interior, double fu, double fv, double w00, double wmin,
                                  double wmax, const CoverFrame& f, ColumnPiece& out) const {
  if (interior) {  // the whole square: its k range is the corners' range
    out.poly.n = 4;
    const double su[4] = {0, 1, 1, 0}, sv[4] = {0, 0, 1, 1};
    std::copy(su, su + 4, out.poly.u);
    std::copy(sv, sv + 4, out.poly.v);
    out.area = 1;
    out.cu = out.cv = 0.5;
    out.kmin = wmin;
    out.kmax = wmax;
    return;
  }
  Polygon2 t, half, piece;
  t.n = 3;
  for (int i = 0; i < 3; ++i) {
    t.u[i] = q_[i][u_] - fu;
    t.v[i] = q_[i][v_] - fv;
  }
  clip_half_plane(t, 1, 0, 0, half);          // u' >= 0
  clip_half_plane(half, -1, 0, 1, piece);     // u' <= 1
  clip_half_plane(piece, 0, 1, 0, half);      // v' >= 0
  clip_half_plane(half, 0, -1, 1, out.poly);  // v' <= 1
  out.area = polygon_area_centroid(out.poly, out.cu, out.cv);
  out.kmin = std::numeric_limits<double>::infinity();
  out.kmax = -out.kmin;
  for (int i = 0; i < out.poly.n; ++i) {
    const double w = w00 + f.gu * out.poly.u[i] + f.gv * out.poly.v[i];
    out.kmin = std::min(out.kmin, w);
    out.kmax = std::max(out.kmax, w);
  }
}

void ChunkVoxelizer::cover_column(const CoverFrame& f, std::int64_t iu, std::int64_t iv,
                                  std::int64_t v_hi) {
  const double nmax = static_cast<double>(ctx_.n);
  const std::int64_t last = static_cast<std::int64_t>(ctx_.n) - 1;
  const V3& nrm = nrm_;
  const int k = k_, u = u_, v = v_;
  const double fu = static_cast<double>(iu), fv = static_cast<double>(iv);
  // The plane's k over the column: k(u', v') = w00 + gu·u' + gv·v', and its range over the
  // column's four corners (rounding is covered by cell_lo/cell_hi's margin).
  const double dl = f.d - nrm[u] * fu - nrm[v] * fv;
  const double w00 = dl * f.inv_nk;
  const double wmin = w00 + std::min(0.0, f.gu) + std::min(0.0, f.gv);
  const double wmax = w00 + std::max(0.0, f.gu) + std::max(0.0, f.gv);
  const std::int64_t w_lo = std::max(f.lo[k], cell_lo(wmin, nmax));
  const std::int64_t w_hi = std::min(f.hi[k], cell_hi(wmax, nmax));
  // The next column's accumulators, while this one is worked on.
  if (iv < v_hi) prefetch_column(f, iu, iv + 1, w00 + f.gv);
  std::array<double, 3> c, h;
  cell_box(iu, last, nmax, c[u], h[u]);
  cell_box(iv, last, nmax, c[v], h[v]);
  // Interior: the column's square lies inside the projected triangle with a margin, so a cell
  // overlaps the triangle exactly when it meets its plane (a plane point above the square is a
  // triangle point); only the plane test is needed.
  bool interior = true;
  for (int e = 0; e < 3 && interior; ++e) {
    const double pu = f.ea[e] > 0 ? c[u] - h[u] : c[u] + h[u];
    const double pv = f.eb[e] > 0 ? c[v] - h[v] : c[v] + h[v];
    interior = f.ea[e] * pu + f.eb[e] * pv + f.ec[e] > f.etol[e];
  }
  // The column's piece, made on the first cell that needs it.
  bool have_column = false;
  ColumnPiece column;
  Polygon2 half, piece;
  for (std::int64_t iw = w_lo; iw <= w_hi; ++iw) {
    std::int64_t cell[3];
    cell[u] = iu;
    cell[v] = iv;
    cell[k] = iw;
    cell_box(iw, last, nmax, c[k], h[k]);
    if (interior) {
      const double dist = nrm[0] * c[0] + nrm[1] * c[1] + nrm[2] * c[2] - f.d;
      const double r = h[0] * std::abs(nrm[0]) + h[1] * std::abs(nrm[1]) + h[2] * std::abs(nrm[2]);
      if (std::abs(dist) > r) continue;
    } else if (!triangle_box_overlap(c, h, f.tri)) {
      continue;
    }
    const std::uint32_t idx = local_index(cell);
    occ_[idx >> 6] |= 1ull << (idx & 63);
    if (!have_column) {
      have_column = true;
      column_piece(interior, fu, fv, w00, wmin, wmax, f, column);
    }
    const double fw = static_cast<double>(iw);
    if (column.kmin >= fw && column.kmax <= fw + 1) {  // the whole column's piece is in this cell
      add_piece(idx, column.area, column.cu, column.cv, fu, fv);
      continue;
    }
    // The slab piece: iw <= k <= iw + 1, with both sides multiplied by sign(n_k).
    const double sign = f.sign;
    clip_half_plane(column.poly, -sign * nrm[u], -sign * nrm[v], sign * (dl - nrm[k] * fw), half);
    clip_half_plane(half, sign * nrm[u], sign * nrm[v], sign * (nrm[k] * (fw + 1) - dl), piece);
    double cu, cv;
    const double projected = polygon_area_centroid(piece, cu, cv);
    add_piece(idx, projected, cu, cv, fu, fv);
  }
}

// Finds the cells of the chunk that the triangle overlaps and adds its piece in each: over the
// columns along the normal's dominant axis k, for each strip of the first other axis the range
// of the second that the projected triangle covers (strip_range), then per column the plane's
// range along k, each candidate checked by SAT (cover_column). The piece of a cell is the
// projected triangle clipped to the column's square (column_piece) and to the slab of the
// cell's k range.
void ChunkVoxelizer::cover() {
  CoverFrame f;
  if (!cover_setup(f)) return;
  for (std::int64_t iu = f.lo[u_]; iu <= f.hi[u_]; ++iu) {
    std::int64_t v_lo = 0, v_hi = -1;
    if (!strip_range(f, iu, v_lo, v_hi)) continue;
    for (std::int64_t iv = v_lo; iv <= v_hi; ++iv) cover_column(f, iu, iv, v_hi);
  }
}

void ChunkVoxelizer::run(std::span<const std::uint64_t> keys, ChunkOutput& out) {
  const std::uint32_t c = ctx_.chunk;
  const auto [cx, cy, cz] = morton_decode3(out.chunk_code);
  base_[0] = std::int64_t{cx} * c;
  base_[1] = std::int64_t{cy} * c;
  base_[2] = std::int64_t{cz} * c;
  for (int a = 0; a < 3; ++a) top_[a] = base_[a] + c - 1;
  missing_.clear();
  for (const std::uint64_t key : keys) {
    if (setup(static_cast<std::uint32_t>(key))) cover();
  }
  // Cells that no triangle covers with any area take the plain mean of the colors of their
  // triangles at the points nearest to the cell center.
  std::stable_sort(missing_.begin(), missing_.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::size_t m = 0;
  const std::uint64_t high = out.chunk_code << 3 * ctx_.chunk_bits;
  const SrgbEncodeTable& srgb = srgb_encode_table();
  auto to8 = [&srgb](double x) {
    return linear_to_srgb(srgb, std::isfinite(x) ? static_cast<float>(x) : 0.0f);
  };
  out.codes.clear();
  out.colors.clear();
  for (std::size_t word = 0; word < occ_.size(); ++word) {
    std::uint64_t bits = occ_[word];
    occ_[word] = 0;
    while (bits) {
      const auto idx = static_cast<std::uint32_t>(word * 64 + std::countr_zero(bits));
      bits &= bits - 1;
      Acc& a = acc_[idx];
      double r = 0, g = 0, b = 0;
      while (m < missing_.size() && missing_[m].first < idx) ++m;
      if (a.w > 0) {
        r = static_cast<double>(a.r) / a.w;
        g = static_cast<double>(a.g) / a.w;
        b = static_cast<double>(a.b) / a.w;
      } else {
        const auto [lx, ly, lz] = morton_decode3(idx);
        const V3 center_global = {static_cast<double>(base_[0] + lx) + 0.5,
                                  static_cast<double>(base_[1] + ly) + 0.5,
                                  static_cast<double>(base_[2] + lz) + 0.5};
        std::size_t count = 0;
        for (; m < missing_.size() && missing_[m].first == idx; ++m, ++count) {
          setup(missing_[m].second);
          const auto bc = closest_point_bary(center_global, q_[0], q_[1], q_[2]);
          float col[4];
          color_at(bc[0], bc[1], col);
          if (alpha_cut_ >= 0 && !(col[3] >= alpha_cut_ && col[3] > 0)) {
            --count;  // transparent there: no surface
            continue;
          }
          r += col[0];
          g += col[1];
          b += col[2];
        }
        if (count == 0) {  // only transparent pieces: the cell holds no surface
          a = Acc{};
          continue;
        }
        r /= static_cast<double>(count);
        g /= static_cast<double>(count);
        b /= static_cast<double>(count);
      }
      a = Acc{};
      out.codes.push_back(high | idx);
      out.colors.push_back(Rgb8{to8(r), to8(g), to8(b)});
    }
  }
}

}  // namespace voxdag::voxelizer
