// voxdag_render_ir — the primary rays of one view traced through a plain DAG and through its
// stored variant (ssvdag / psvdag), for callgrind (instructions and simulated cache misses per
// ray) and for a quick single-thread timing of the traversal alone, without colors or Embree.
//
// Usage: voxdag_render_ir PLAIN.vdag VARIANT.vdag [--form plain|packed|both] [--view V]
//                         [--size S] [--up x|y|z] [--repeat N]
//   valgrind --tool=callgrind --cache-sim=yes --toggle-collect='*trace_image*' \
//     voxdag_render_ir j16.vdag j16-ss.vdag --form packed --view front --size 256 --up y
//
// PLAIN.vdag is opened with open_vdag (the DAG read, the colors left in the mapping, never
// decoded); VARIANT.vdag (a file written with --dag ssvdag|psvdag of the same voxels) only has
// its DVAR section decoded (decode_dvar, validated), not expanded to a plain DAG, so a 16384³
// variant opens in seconds even under valgrind. The view's camera is voxdag's automatic one
// (front, iso, top; "close" is iso at 30% of its distance), from the plain DAG's occupied bounds,
// as in voxdag_bench_render. The rays run in 8x8 pixel blocks in row-major order, each block
// starting at its beam distance and start node (beam.hpp's block_start) and carrying the last
// hit's path for the slot sums, as voxdag_bench_render's trace and render() do; on one thread.
// `trace_image` is out of line, so that --toggle-collect counts the traversal alone (beam
// pre-pass, walk, slot sums). With --form both (the default) the two forms trace the same rays
// and every hit must agree field for field (exit 1 otherwise); --repeat N times N passes of each,
// alternating, and prints the medians (wall clock, one thread). VARIANT.vdag may instead be
// build:sibling or build:frequency: the ssvdag is then built in process from PLAIN.vdag
// (PackedDag::from_dag) in the builder's default node order or with sibling_order off, the
// order of the builder before geom6, for before / after comparisons on one plain file.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "voxdag/beam.hpp"
#include "voxdag/format.hpp"
#include "voxdag/io.hpp"
#include "voxdag/packed_dag.hpp"
#include "voxdag/render.hpp"
#include "voxdag/up_axis.hpp"

#include "bench_util.hpp"

namespace {

using namespace voxdag;

constexpr std::uint32_t kBlock = 8;

// Every primary ray of a size x size image of `frame`, in 8x8 blocks (row-major), into `out`.
template <class V>
[[gnu::noinline]] void trace_image(const V& view, const CameraFrame& frame, std::uint32_t size,
                                   std::vector<RayHit>& out) {
  for (std::uint32_t y0 = 0; y0 < size; y0 += kBlock) {
    for (std::uint32_t x0 = 0; x0 < size; x0 += kBlock) {
      const std::uint32_t x1 = std::min(size, x0 + kBlock), y1 = std::min(size, y0 + kBlock);
      const auto start = block_start(view, frame, size, size, x0, y0, x1, y1);
      StartNode<typename V::Node> path;
      for (std::uint32_t py = y0; py < y1; ++py) {
        for (std::uint32_t px = x0; px < x1; ++px) {
          const Ray ray = frame_ray(frame, size, size, px, py);
          TraceOptions opt;
          opt.t_start = beam_t_start(start.distance, ray.dir);
          out[static_cast<std::size_t>(py) * size + px] =
              trace_ray(view, ray, opt, &start.node, &path);
        }
      }
    }
  }
}

// The DVAR section of a variant file, decoded and validated (not expanded).
Result<PackedDag> read_variant(const std::string& path) {
  auto file = FileBytes::open(path);
  VOXDAG_RETURN_IF_ERROR(file);
  const auto bytes = (*file)->bytes();
  auto layout = read_vdag_layout(bytes, path);
  VOXDAG_RETURN_IF_ERROR(layout);
  for (const VdagSection& s : layout->sections) {
    if (s.tag_view() == "DVAR") {
      return decode_dvar(bytes.subspan(s.offset, s.size), path,
                         static_cast<std::int64_t>(s.offset));
    }
  }
  return fail(ErrorCode::kInvalidArgument, "the file stores no DAG variant (no DVAR section)",
              path);
}

int fail_with(const Error& e) {
  fmt::print(stderr, "voxdag_render_ir: {}\n", e.to_string());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::string form = "both", view_name = "front", up_name = "z";
  std::uint32_t size = 256;
  int repeat = 0;
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--form" && i + 1 < argc) {
      form = argv[++i];
    } else if (a == "--view" && i + 1 < argc) {
      view_name = argv[++i];
    } else if (a == "--size" && i + 1 < argc) {
      size = static_cast<std::uint32_t>(std::clamp(std::stoi(argv[++i]), 8, 8192));
    } else if (a == "--up" && i + 1 < argc) {
      up_name = argv[++i];
    } else if (a == "--repeat" && i + 1 < argc) {
      repeat = std::max(0, std::stoi(argv[++i]));
    } else if (a == "--help" || a == "-h") {
      fmt::print(
          "usage: voxdag_render_ir PLAIN.vdag VARIANT.vdag [--form plain|packed|both] "
          "[--view front|iso|top|close] [--size S] [--up x|y|z] [--repeat N]\n");
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      fmt::print(stderr, "voxdag_render_ir: unknown option {}\n", a);
      return 2;
    } else {
      files.push_back(a);
    }
  }
  if (files.size() != 2 || (form != "plain" && form != "packed" && form != "both")) {
    fmt::print(stderr, "voxdag_render_ir: give PLAIN.vdag VARIANT.vdag (see --help)\n");
    return 2;
  }
  auto up = parse_up_axis(up_name);
  if (!up) return fail_with(up.error());
  auto plain = open_vdag(files[0]);
  if (!plain) return fail_with(plain.error());
  const Dag& dag = plain->dag;
  const bool close = view_name == "close";
  auto vn = parse_view_name(close ? "iso" : view_name);
  if (!vn) return fail_with(vn.error());
  Camera camera = auto_camera(occupied_bounds(dag), dag.resolution(), *vn, 50, 1.0, *up);
  if (close) camera = bench::close_camera(camera);
  const CameraFrame frame = camera_frame(camera, size, size);

  std::optional<PackedDag> packed;
  if (form != "plain") {
    // "build:sibling" / "build:frequency": the ssvdag built here from PLAIN.vdag, in the
    // builder's default node order or with every node in frequency order (sibling_order off).
    auto p = files[1] == "build:sibling" || files[1] == "build:frequency"
                 ? PackedDag::from_dag(
                       dag, {.mirrors = true, .sibling_order = files[1] == "build:sibling"})
                 : read_variant(files[1]);
    if (!p) return fail_with(p.error());
    if (p->levels() != dag.levels() || p->voxel_count() != dag.voxel_count() ||
        p->slot_count() != dag.slot_count() || p->mips() != dag.mips()) {
      fmt::print(stderr, "voxdag_render_ir: the variant does not hold the plain file's voxels\n");
      return 1;
    }
    packed.emplace(std::move(*p));
  }
  const std::size_t npix = static_cast<std::size_t>(size) * size;
  std::vector<RayHit> hits_plain(npix), hits_packed(npix);
  auto run_plain = [&] {
    visit_view(dag, [&](const auto& v) { trace_image(v, frame, size, hits_plain); });
  };
  auto run_packed = [&] { trace_image(PackedView(*packed), frame, size, hits_packed); };
  if (form != "packed") run_plain();
  if (form != "plain") run_packed();
  std::uint64_t hits = 0, differ = 0;
  for (std::size_t i = 0; i < npix; ++i) {
    const RayHit& h = form == "packed" ? hits_packed[i] : hits_plain[i];
    hits += h.hit;
    if (form == "both") differ += !bench::same_hit(hits_plain[i], hits_packed[i]);
  }
  fmt::print("{} {}^2 rays, view {} (camera {:.3f},{:.3f},{:.3f} -> {:.3f},{:.3f},{:.3f}), {} hits",
             form, size, view_name, camera.eye[0], camera.eye[1], camera.eye[2], camera.target[0],
             camera.target[1], camera.target[2], hits);
  if (form == "both") fmt::print(", {} hits differ", differ);
  fmt::print("\n");
  if (differ != 0) return 1;
  if (repeat > 0 && form == "both") {
    std::vector<double> tp, tq;
    for (int r = 0; r < repeat; ++r) {
      tp.push_back(bench::time_s(run_plain));
      tq.push_back(bench::time_s(run_packed));
    }
    const double mp = bench::median(tp), mq = bench::median(tq),
                 mr = static_cast<double>(npix) / 1e6;
    fmt::print("one thread, medians of {}: plain {:.3f} Mrays/s, {} {:.3f} Mrays/s, ratio {:.3f}\n",
               repeat, mr / mp, dag_variant_name(packed->variant()), mr / mq, mp / mq);
  }
  return 0;
}
