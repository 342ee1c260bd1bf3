// block_proto — design measurement for the block codec (issue 11, section 2): bits per color and
// RGB-PSNR of the block transform + quantization + context coder on a real .vdag's leaf colors,
// with the tree over stream positions (what a payload-only decoder can rebuild) or over the
// voxels' 3D Morton codes (geometry-aware RAHT: the decoder would need the block's voxel codes).
//
//   voxdag_block_proto FILE.vdag [--keys position|morton] [--block N] [--round R] [--chroma F]
//                      [--steps s1,s2,...]
// Prints one line per step: step, bits per color (coded blocks only, no index), RGB-PSNR.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include "color/block/block_transform.hpp"
#include "color/block/coef_coder.hpp"
#include "voxdag/scene.hpp"

using namespace voxdag;
using namespace voxdag::block;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: voxdag_block_proto FILE.vdag [options]\n");
    return 2;
  }
  std::string keys_mode = "position";
  std::size_t block = 4096;
  double round = 0.5, chroma = 1.0;
  bool predict = true, tables = true;
  std::vector<double> steps = {4, 6, 8, 10, 12, 14, 16, 20, 24};
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--keys") keys_mode = v;
    if (k == "--block") block = std::stoul(v);
    if (k == "--round") round = std::stod(v);
    if (k == "--chroma") chroma = std::stod(v);
    if (k == "--predict") predict = v == "1";
    if (k == "--tables") tables = v == "1";
    if (k == "--steps") {
      steps.clear();
      std::size_t p = 0;
      while (p < v.size()) {
        const std::size_t q = v.find(',', p);
        steps.push_back(std::stod(v.substr(p, q - p)));
        p = q == std::string::npos ? v.size() : q + 1;
      }
    }
  }
  auto scene = Scene::open(argv[1]);
  if (!scene) {
    std::fprintf(stderr, "%s\n", scene.error().to_string().c_str());
    return 1;
  }
  const VoxelSet voxels = scene->voxels();
  const std::size_t n = voxels.size();
  std::vector<Rgb8> colors(n);
  std::vector<std::uint64_t> codes(n);
  for (std::size_t i = 0; i < n; ++i) {
    colors[i] = voxels.colors[i];
    codes[i] = voxels.codes[i];
  }
  std::printf("%zu colors, keys %s, block %zu, round %.2f, chroma %.2f\n", n, keys_mode.c_str(),
              block, round, chroma);
  const std::size_t blocks = (n + block - 1) / block;
  for (double step : steps) {
    const float st[3] = {static_cast<float>(step),
                         static_cast<float>(step * chroma * std::sqrt(1.5)),
                         static_cast<float>(step * chroma)};
    std::vector<std::size_t> bytes(blocks);
    std::vector<double> sse(blocks);
    tbb::combinable<ContextCounts> counts;
    ContextTable table = ContextTable::uniform();
    for (int pass = 0; pass < 2; ++pass) {
      if (pass == 1 && tables) {
        ContextCounts all;
        counts.combine_each([&](const ContextCounts& c) { all.add(c); });
        table = ContextTable::from_counts(all);
      }
      tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t b) {
        const std::size_t first = b * block, len = std::min(block, n - first);
        std::vector<std::uint64_t> k(len);
        for (std::size_t i = 0; i < len; ++i) k[i] = keys_mode == "morton" ? codes[first + i] : i;
        const BlockTree tree = block_tree(k);
        std::vector<Vec3f> leaves(len), coefs(tree.merges.size()), work;
        for (std::size_t i = 0; i < len; ++i) {
          const float r = colors[first + i].r, g = colors[first + i].g, bl = colors[first + i].b;
          leaves[i] = {(r + 2 * g + bl) / 4, (r - bl) / 2, (2 * g - r - bl) / 4};
        }
        Vec3f dc;
        forward(tree, leaves, dc, coefs, work);
        std::vector<Vec3f> exact = work, recon(len);
        std::vector<Vec3i> q(coefs.size());
        Vec3i qdc;
        Quantizer quant;
        quant.step = {st[0], st[1], st[2]};
        quant.rounding = static_cast<float>(round);
        quant.predict = predict;
        quantize(tree, exact, quant, qdc, q, recon, work);
        if (pass == 0) {
          if (tables) count_contexts(tree, qdc, q, counts.local());
          return;
        }
        std::vector<std::uint8_t> out;
        encode_coefficients(tree, qdc, q, table, out);
        bytes[b] = out.size();
        Vec3i ddc;
        std::vector<Vec3i> dq(q.size());
        if (!decode_coefficients(tree, out, table, ddc, dq) || ddc != qdc || dq != q) {
          std::fprintf(stderr, "round trip failed at block %zu (dc %d %d %d vs %d %d %d)\n", b,
                       qdc[0], qdc[1], qdc[2], ddc[0], ddc[1], ddc[2]);
          for (std::size_t m = q.size(); m-- > 0;)
            if (q[m] != dq[m]) {
              std::fprintf(stderr, "merge %zu level %d: %d %d %d vs %d %d %d\n", m,
                           tree.merges[m].level, q[m][0], q[m][1], q[m][2], dq[m][0], dq[m][1],
                           dq[m][2]);
              break;
            }
          std::abort();
        }
        reconstruct(tree, ddc, dq, quant, leaves, work);
        for (std::size_t i = 0; i < len; ++i)
          if (leaves[i] != recon[i]) {
            std::fprintf(stderr, "encoder/decoder mismatch at block %zu\n", b);
            std::abort();
          }
        double e = 0;
        for (std::size_t i = 0; i < len; ++i) {
          const Vec3f v = leaves[i];
          const float rgb[3] = {v[0] + v[1] - v[2], v[0] + v[2], v[0] - v[1] - v[2]};
          const Rgb8 x = colors[first + i];
          const int ex[3] = {x.r, x.g, x.b};
          for (int c = 0; c < 3; ++c) {
            const double d = std::clamp(std::round(rgb[c]), 0.0f, 255.0f) - ex[c];
            e += d * d;
          }
        }
        sse[b] = e;
      });
    }
    double total_bytes = 0, total_sse = 0;
    for (std::size_t b = 0; b < blocks; ++b) {
      total_bytes += bytes[b];
      total_sse += sse[b];
    }
    const double mse = total_sse / (3.0 * n);
    std::printf("step %6.2f  %.4f bits/color  %.2f dB\n", step, 8 * total_bytes / n,
                10 * std::log10(255.0 * 255.0 / mse));
    std::fflush(stdout);
  }
  return 0;
}
