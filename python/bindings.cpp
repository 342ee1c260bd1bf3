// voxdag._voxdag: the pybind11 extension behind `import voxdag` (python/voxdag/__init__.py).
//
// A thin layer over the library's front door (scene.hpp, batch.hpp, render.hpp, import.hpp):
// arguments are checked and converted here, everything else is a library call. Library errors
// become voxdag.errors.Error subclasses (code, message, file, offset); long calls release the
// GIL and poll for Ctrl-C (through the library's progress callbacks, or between blocks of work).
// Output arrays are allocated by numpy and filled in place, or wrap a library vector (render).
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "voxdag/batch.hpp"
#include "voxdag/color_stream.hpp"
#include "voxdag/format.hpp"
#include "voxdag/inspect.hpp"
#include "voxdag/morton.hpp"
#include "voxdag/camera.hpp"
#include "voxdag/render.hpp"
#include "voxdag/up_axis.hpp"
#include "voxdag/scene.hpp"

namespace py = pybind11;
using namespace voxdag;

namespace {

// ---- errors ------------------------------------------------------------------------------------

// A library Error on its way to Python (see the translator in the module body).
struct LibraryError {
  Error error;
};

[[noreturn]] void raise_error(ErrorCode code, std::string message) {
  throw LibraryError{Error{code, std::move(message), {}, -1}};
}

template <class T>
T unwrap(Result<T> r) {
  if (!r) throw LibraryError{std::move(r.error())};
  if constexpr (!std::is_void_v<T>) return std::move(*r);
}

// The Python side of a library call's ProgressFn: polls for signals (Ctrl-C), calls the user's
// callable, and keeps the Python exception that stopped the call, to re-raise it afterwards.
class PyProgress {
 public:
  explicit PyProgress(py::object fn) : fn_(std::move(fn)) {}
  ProgressFn function() {
    return [this](std::string_view stage, std::uint64_t done, std::uint64_t total) {
      return call(stage, done, total);
    };
  }
  // After the library call: the Python exception that stopped it, if any, is raised; else a
  // library error is raised as voxdag.Error. Needs the GIL.
  template <class T>
  T finish(Result<T> r) {
    if (error_) {
      py::error_already_set e = std::move(*error_);
      error_.reset();
      throw e;
    }
    return unwrap(std::move(r));
  }

 private:
  bool call(std::string_view stage, std::uint64_t done, std::uint64_t total) {
    py::gil_scoped_acquire gil;
    if (error_) return false;
    if (PyErr_CheckSignals() != 0) {
      error_.emplace();
      return false;
    }
    if (fn_.is_none()) return true;
    try {
      py::object r = fn_(py::str(std::string(stage)), done, total);
      return r.is_none() || r.cast<bool>();
    } catch (py::error_already_set& e) {
      error_.emplace(std::move(e));
      return false;
    }
  }
  py::object fn_;
  std::optional<py::error_already_set> error_;
};

// ---- numpy arguments -------------------------------------------------------------------------

// Checks that `a` is an (N, 3) array, naming the argument in the error.
void check_n3(const py::array& a, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != 3) {
    std::string shape;
    for (py::ssize_t i = 0; i < a.ndim(); ++i)
      shape += (i ? ", " : "") + std::to_string(a.shape(i));
    if (a.ndim() == 1) shape += ",";
    raise_error(ErrorCode::kInvalidArgument,
                fmt::format("{} must have shape (N, 3), not ({})", what, shape));
  }
}

// Coordinates as a C-contiguous int32 or int64 array: integer arrays of those types that are
// already contiguous are used in place, other integer types and layouts are converted (one copy).
// Non-integer arrays raise TypeError: coordinates are never rounded silently.
struct Coords {
  py::array array;  // keeps the data alive
  bool is32 = false;
  std::size_t n = 0;
};
Coords coords_arg(const py::object& obj, const char* what) {
  py::array a = py::array::ensure(obj);
  if (!a) throw py::type_error(fmt::format("{} must be an array of integers", what));
  const char kind = a.dtype().kind();
  if (kind != 'i' && kind != 'u') {
    throw py::type_error(
        fmt::format("{} must hold integers, not dtype {} (convert explicitly, e.g. "
                    "np.floor(a).astype(np.int64))",
                    what, std::string(py::str(a.dtype()))));
  }
  check_n3(a, what);
  Coords c;
  c.n = static_cast<std::size_t>(a.shape(0));
  if (py::isinstance<py::array_t<std::int32_t>>(a)) {
    c.array = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>::ensure(a);
    c.is32 = true;
  } else if (kind == 'u' && a.dtype().itemsize() <= 2) {
    c.array = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>::ensure(a);
    c.is32 = true;
  } else if (kind == 'i' && a.dtype().itemsize() < 4) {
    c.array = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>::ensure(a);
    c.is32 = true;
  } else if (kind == 'u' && a.dtype().itemsize() == 8) {
    // Values above 2^63 would wrap to negative int64: they are outside every grid either way,
    // and stay outside after clamping.
    py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast> u =
        py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>::ensure(a);
    py::array_t<std::int64_t> s({static_cast<py::ssize_t>(c.n), py::ssize_t{3}});
    const std::uint64_t* src = u.data();
    std::int64_t* dst = s.mutable_data();
    for (std::size_t i = 0; i < 3 * c.n; ++i) {
      dst[i] = static_cast<std::int64_t>(std::min<std::uint64_t>(src[i], INT64_MAX));
    }
    c.array = s;
  } else {
    c.array = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
  }
  return c;
}

// A new (n, 3) uint8 array and an (n,) bool array, allocated by numpy.
py::array_t<std::uint8_t> new_colors(std::size_t n) {
  return py::array_t<std::uint8_t>({static_cast<py::ssize_t>(n), py::ssize_t{3}});
}

// Looks up colors (or occupancy only) in blocks, releasing the GIL for each block and polling
// for Ctrl-C between them.
std::uint64_t lookup_blocks(const Scene& scene, const Coords& c, std::optional<std::uint32_t> level,
                            Rgb8* colors, std::uint8_t* occupied) {
  constexpr std::size_t kBlock = std::size_t{1} << 16;
  std::uint64_t found = 0;
  for (std::size_t first = 0; first < c.n || first == 0; first += kBlock) {
    const std::size_t n = std::min(kBlock, c.n - first);
    Result<std::uint64_t> r;
    {
      py::gil_scoped_release release;
      std::span<Rgb8> out = colors ? std::span<Rgb8>(colors + first, n) : std::span<Rgb8>();
      std::span<std::uint8_t> occ(occupied + first, n);
      if (c.is32) {
        const auto* p = static_cast<const std::int32_t*>(c.array.data()) + 3 * first;
        r = lookup_colors(scene, std::span<const std::int32_t>(p, 3 * n), level, out, occ);
      } else {
        const auto* p = static_cast<const std::int64_t*>(c.array.data()) + 3 * first;
        r = lookup_colors(scene, std::span<const std::int64_t>(p, 3 * n), level, out, occ);
      }
    }
    found += unwrap(std::move(r));
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    if (c.n == 0) break;
  }
  return found;
}

// ---- the voxel iterator ----------------------------------------------------------------------

// Iterator over (coords, colors) pieces of a Scene in Morton order (VoxelCursor).
class VoxelIterator {
 public:
  VoxelIterator(const Scene& scene, std::size_t chunk) : cursor_(scene), chunk_(chunk) {}
  py::tuple next() {
    const std::uint64_t left = cursor_.remaining();
    if (left == 0) throw py::stop_iteration();
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(chunk_, left));
    py::array_t<std::int32_t> xyz({static_cast<py::ssize_t>(n), py::ssize_t{3}});
    py::array_t<std::uint8_t> colors = new_colors(n);
    std::span<std::uint32_t> xs(reinterpret_cast<std::uint32_t*>(xyz.mutable_data()), 3 * n);
    std::span<Rgb8> cs(reinterpret_cast<Rgb8*>(colors.mutable_data()), n);
    // The GIL is released below: a second thread calling next() meanwhile must not touch the
    // cursor (checked and set while holding the GIL).
    if (busy_) throw py::value_error("VoxelIterator: next() called from two threads at once");
    busy_ = true;
    {
      py::gil_scoped_release release;
      const std::size_t got = cursor_.next(n, xs, cs);
      (void)got;  // == n: remaining() voxels are always there
    }
    busy_ = false;
    return py::make_tuple(std::move(xyz), std::move(colors));
  }
  std::uint64_t remaining() const { return cursor_.remaining(); }

 private:
  VoxelCursor cursor_;
  std::size_t chunk_;
  bool busy_ = false;
};

// ---- settings --------------------------------------------------------------------------------

BuildSettings build_settings(std::optional<std::uint32_t> resolution, const std::string& codec,
                             bool mips, const std::string& index, unsigned threads) {
  BuildSettings s;
  s.resolution = resolution.value_or(0);
  s.codec = codec;
  s.mips = mips;
  s.index = unwrap(parse_index_variant(index));
  s.threads = threads;
  if (auto c = find_codec(parse_codec_spec(codec).name); !c) throw LibraryError{c.error()};
  return s;
}

Vec3 vec3_arg(const py::handle& h, const char* what) {
  auto v = py::cast<std::vector<double>>(h);
  if (v.size() != 3)
    raise_error(ErrorCode::kInvalidArgument, fmt::format("camera {} needs 3 numbers", what));
  return {v[0], v[1], v[2]};
}

// ---- module functions ------------------------------------------------------------------------

std::unique_ptr<Scene> open_scene(const std::filesystem::path& path) {
  Result<Scene> r;
  {
    py::gil_scoped_release release;
    r = Scene::open(path);
  }
  return std::make_unique<Scene>(unwrap(std::move(r)));
}

std::unique_ptr<Scene> build_arrays(const py::object& coords_obj, const py::object& colors_obj,
                                    std::optional<std::uint32_t> resolution,
                                    const std::string& codec, bool mips, const std::string& index,
                                    const std::string& duplicates, unsigned threads,
                                    const py::object& progress) {
  Coords c = coords_arg(coords_obj, "coords");
  py::array colors_any = py::array::ensure(colors_obj);
  if (!colors_any || !py::isinstance<py::array_t<std::uint8_t>>(colors_any)) {
    throw py::type_error(
        "colors must be a uint8 array of shape (N, 3) (from floats in [0, 1]: "
        "(c * 255).round().astype(np.uint8))");
  }
  check_n3(colors_any, "colors");
  if (static_cast<std::size_t>(colors_any.shape(0)) != c.n) {
    raise_error(ErrorCode::kInvalidArgument,
                fmt::format("coords has {} rows, colors {}", c.n, colors_any.shape(0)));
  }
  auto colors = py::array_t<std::uint8_t, py::array::c_style>::ensure(colors_any);
  DuplicateRule rule;
  if (duplicates == "last") {
    rule = DuplicateRule::kLast;
  } else if (duplicates == "average") {
    rule = DuplicateRule::kAverage;
  } else {
    raise_error(ErrorCode::kInvalidArgument,
                fmt::format("duplicates must be \"last\" or \"average\", not \"{}\"", duplicates));
  }
  BuildSettings s = build_settings(resolution, codec, mips, index, threads);
  PyProgress pp(progress);
  s.progress = pp.function();
  Result<VdagContents> contents;
  {
    py::gil_scoped_release release;
    contents = [&]() -> Result<VdagContents> {
      // Extent and range checks, then the voxel set in input order.
      std::int64_t hi = -1;
      for (std::size_t i = 0; i < 3 * c.n; ++i) {
        const std::int64_t v = c.is32 ? static_cast<const std::int32_t*>(c.array.data())[i]
                                      : static_cast<const std::int64_t*>(c.array.data())[i];
        if (v < 0) {
          return fail(ErrorCode::kInvalidArgument,
                      fmt::format("coords[{}, {}] is negative ({})", i / 3, i % 3, v));
        }
        hi = std::max(hi, v);
      }
      std::uint32_t levels = kMinLevels;
      if (resolution) {
        const std::uint32_t r = *resolution;
        if (r < (1u << kMinLevels) || r > (1u << kMaxLevels) || (r & (r - 1)) != 0) {
          return fail(ErrorCode::kInvalidArgument,
                      fmt::format("resolution {} is not a power of two in [{}, {}]", r,
                                  1u << kMinLevels, 1u << kMaxLevels));
        }
        levels = static_cast<std::uint32_t>(std::countr_zero(r));
        if (hi >= static_cast<std::int64_t>(r)) {
          return fail(ErrorCode::kInvalidArgument,
                      fmt::format("coordinate {} outside the {}^3 grid", hi, r));
        }
      } else if (hi >= 0) {
        auto l = levels_for_extent(static_cast<std::uint64_t>(hi) + 1);
        VOXDAG_RETURN_IF_ERROR(l);
        levels = *l;
      }
      VoxelSet v;
      v.levels = levels;
      v.codes.reserve(c.n);
      v.colors.reserve(c.n);
      const auto* rgb = reinterpret_cast<const Rgb8*>(colors.data());
      for (std::size_t i = 0; i < c.n; ++i) {
        std::uint32_t p[3];
        for (int a = 0; a < 3; ++a) {
          const std::size_t k = 3 * i + a;
          p[a] = static_cast<std::uint32_t>(
              c.is32 ? static_cast<const std::int32_t*>(c.array.data())[k]
                     : static_cast<const std::int64_t*>(c.array.data())[k]);
        }
        v.add(p[0], p[1], p[2], rgb[i]);
      }
      VOXDAG_RETURN_IF_ERROR(v.normalize(rule));
      return build_contents(v, s, "numpy");
    }();
  }
  VdagContents built = pp.finish(std::move(contents));
  Result<Scene> scene;
  {
    py::gil_scoped_release release;
    scene = Scene::from_contents(std::move(built));
  }
  return std::make_unique<Scene>(unwrap(std::move(scene)));
}

std::unique_ptr<Scene> build_file(const std::filesystem::path& path,
                                  std::optional<std::uint32_t> resolution, const std::string& codec,
                                  bool mips, const std::string& index, std::uint64_t memory,
                                  const std::filesystem::path& spill_dir, unsigned threads,
                                  std::uint32_t chunk, const py::object& progress) {
  BuildSettings s = build_settings(resolution, codec, mips, index, threads);
  s.memory_budget = memory;
  s.spill_dir = spill_dir;
  s.chunk_size = chunk;
  PyProgress pp(progress);
  s.progress = pp.function();
  Result<VdagContents> contents;
  {
    py::gil_scoped_release release;
    contents = build_from_file(path, s);
  }
  VdagContents built = pp.finish(std::move(contents));
  Result<Scene> scene;
  {
    py::gil_scoped_release release;
    scene = Scene::from_contents(std::move(built));
  }
  return std::make_unique<Scene>(unwrap(std::move(scene)));
}

py::array render_scene(const Scene& scene, const std::string& view, const py::object& camera,
                       std::uint32_t width, std::uint32_t height, double lod,
                       const std::optional<std::string>& up, double fov,
                       const std::vector<int>& background, unsigned threads) {
  RenderSettings s;
  s.width = width;
  s.height = height;
  s.view = unwrap(parse_view_name(view));
  s.fov_deg = fov;
  s.lod_pixels = lod;
  s.threads = threads;
  if (background.size() != 3 ||
      std::any_of(background.begin(), background.end(), [](int v) { return v < 0 || v > 255; })) {
    raise_error(ErrorCode::kInvalidArgument, "background needs 3 integers in [0, 255]");
  }
  s.background = {static_cast<std::uint8_t>(background[0]),
                  static_cast<std::uint8_t>(background[1]),
                  static_cast<std::uint8_t>(background[2])};
  if (up) {
    s.up_axis = unwrap(parse_up_axis(*up));
  } else {
    auto meta_up = metadata_up_axis(scene.metadata_json());
    if (!meta_up) throw LibraryError{meta_up.error()};
    s.up_axis = meta_up->value_or(2);
  }
  if (!camera.is_none()) {
    py::dict d = camera.cast<py::dict>();
    for (auto item : d) {
      const auto key = py::cast<std::string>(item.first);
      if (key != "eye" && key != "target" && key != "up" && key != "fov") {
        raise_error(ErrorCode::kInvalidArgument,
                    fmt::format("camera: unknown key \"{}\" (eye, target, up, fov)", key));
      }
    }
    if (!d.contains("eye") || !d.contains("target")) {
      raise_error(ErrorCode::kInvalidArgument, "camera needs \"eye\" and \"target\"");
    }
    Camera cam;
    cam.eye = vec3_arg(d["eye"], "eye");
    cam.target = vec3_arg(d["target"], "target");
    Vec3 upv{0, 0, 0};
    upv[s.up_axis] = 1;
    cam.up = d.contains("up") ? vec3_arg(d["up"], "up") : upv;
    cam.fov_deg = d.contains("fov") ? py::cast<double>(d["fov"]) : fov;
    s.camera = cam;
  }
  Result<RenderResult> r;
  {
    py::gil_scoped_release release;
    r = render(scene.dag(), scene.colors(), s);
  }
  RenderResult image = unwrap(std::move(r));
  // The pixels stay in the library's vector; the array borrows them through a capsule.
  auto* pixels = new std::vector<Rgb8>(std::move(image.color));
  py::capsule owner(pixels, [](void* p) { delete static_cast<std::vector<Rgb8>*>(p); });
  return py::array_t<std::uint8_t>({static_cast<py::ssize_t>(image.height),
                                    static_cast<py::ssize_t>(image.width), py::ssize_t{3}},
                                   reinterpret_cast<std::uint8_t*>(pixels->data()), owner);
}

py::object json_loads(const std::string& text) {
  return py::module_::import("json").attr("loads")(text);
}

}  // namespace

PYBIND11_MODULE(_voxdag, m) {
  m.doc() = "voxdag: colored sparse voxel DAGs (the C++ extension; import voxdag instead).";

  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const LibraryError& le) {
      const Error& e = le.error;
      py::object errors = py::module_::import("voxdag.errors");
      py::object exc = errors.attr("_make")(
          static_cast<int>(e.code), std::string(error_code_name(e.code)), e.message,
          e.file.empty() ? py::object(py::none()) : py::object(py::str(e.file)),
          e.offset < 0 ? py::object(py::none()) : py::object(py::int_(e.offset)), e.to_string());
      PyErr_SetObject(reinterpret_cast<PyObject*>(Py_TYPE(exc.ptr())), exc.ptr());
    }
  });

  py::class_<VoxelIterator>(m, "VoxelIterator",
                            "Iterator over (coords, colors) pieces of a scene, in Morton order.\n\n"
                            "coords: (n, 3) int32 x, y, z; colors: (n, 3) uint8 sRGB. Every piece "
                            "but the last holds `chunk` voxels.")
      .def("__iter__", [](VoxelIterator& it) -> VoxelIterator& { return it; })
      .def("__next__", &VoxelIterator::next)
      .def(
          "__len__", [](const VoxelIterator& it) { return it.remaining(); },
          "Voxels still to come.");

  py::class_<Scene>(m, "Scene",
                    "An opened .vdag scene: the DAG and its decodable colors. Immutable; every "
                    "query is thread-safe and releases the GIL.")
      .def_property_readonly(
          "resolution", [](const Scene& s) { return s.dag().resolution(); },
          "Grid size per axis (2**levels).")
      .def_property_readonly(
          "levels", [](const Scene& s) { return s.dag().levels(); },
          "Tree levels L: the grid is 2**L per axis.")
      .def_property_readonly(
          "voxel_count", [](const Scene& s) { return s.dag().voxel_count(); },
          "Number of set voxels.")
      .def_property_readonly(
          "color_count", [](const Scene& s) { return s.dag().slot_count(); },
          "Number of color slots (voxels, plus every node with mips).")
      .def_property_readonly(
          "mips", [](const Scene& s) { return s.dag().mips(); },
          "True when every node has a color (3D mipmaps).")
      .def_property_readonly(
          "index",
          [](const Scene& s) { return std::string(index_variant_name(s.dag().index_variant())); },
          "The DAG's color index variant: \"counts\" or \"prefix\".")
      .def_property_readonly(
          "codec", [](const Scene& s) { return s.codec(); },
          "Name of the color codec (\"raw\", \"vbr\", \"bc1\", \"image\").")
      .def_property_readonly(
          "info",
          [](const Scene& s) {
            py::dict d = json_loads(s.info_json());
            // `voxdag info --json` adds the exact occupied box (inclusive; None when empty).
            py::object bounds = py::none();
            if (const auto b = voxel_box(s.dag())) {
              py::dict box;
              box["min"] = std::vector<std::uint32_t>{b->min.x, b->min.y, b->min.z};
              box["max"] = std::vector<std::uint32_t>{b->max.x, b->max.y, b->max.z};
              bounds = box;
            }
            d["occupied_bounds"] = bounds;
            return d;
          },
          "Sizes, counts and color error as a dict: the same object as `voxdag info --json` "
          "(occupied_bounds walks every voxel: O(voxels)).")
      .def_property_readonly(
          "metadata", [](const Scene& s) { return json_loads(s.metadata_json()); },
          "The file's META object (source, settings, timings) as a dict.")
      .def("__len__", [](const Scene& s) { return s.dag().voxel_count(); })
      .def("__repr__",
           [](const Scene& s) {
             return fmt::format("<voxdag.Scene {}^3, {} voxels, codec {}, index {}{}>",
                                s.dag().resolution(), s.dag().voxel_count(), s.codec(),
                                index_variant_name(s.dag().index_variant()),
                                s.dag().mips() ? ", mips" : "");
           })
      .def(
          "colors",
          [](const Scene& s, const py::object& xyz, std::optional<std::uint32_t> level) {
            Coords c = coords_arg(xyz, "xyz");
            py::array_t<std::uint8_t> colors = new_colors(c.n);
            py::array_t<bool> occupied(static_cast<py::ssize_t>(c.n));
            lookup_blocks(s, c, level, reinterpret_cast<Rgb8*>(colors.mutable_data()),
                          reinterpret_cast<std::uint8_t*>(occupied.mutable_data()));
            return py::make_tuple(std::move(colors), std::move(occupied));
          },
          py::arg("xyz"), py::arg("level") = py::none(),
          "Colors of N cells: xyz is an (N, 3) integer array (any layout; int32 and int64 "
          "C-contiguous arrays are read in place).\n\n"
          "Returns (colors, occupied): an (N, 3) uint8 array and an (N,) bool array. Empty cells "
          "and cells outside the grid (negative or >= 2**level) are not occupied and get color "
          "(0, 0, 0); they are no error. level=None asks for voxels; a smaller level for the "
          "node cells of that level (coordinates in its cell units), which needs a mips scene. "
          "Raises TypeError for non-integer arrays, InvalidArgumentError for another shape or "
          "a bad level. Releases the GIL; Ctrl-C is honoured every 65536 cells.")
      .def(
          "contains",
          [](const Scene& s, const py::object& xyz, std::optional<std::uint32_t> level) {
            Coords c = coords_arg(xyz, "xyz");
            py::array_t<bool> occupied(static_cast<py::ssize_t>(c.n));
            lookup_blocks(s, c, level, nullptr,
                          reinterpret_cast<std::uint8_t*>(occupied.mutable_data()));
            return occupied;
          },
          py::arg("xyz"), py::arg("level") = py::none(),
          "Occupancy of N cells as an (N,) bool array; no color is decoded. Arguments and "
          "out-of-grid rule as colors().")
      .def(
          "voxels",
          [](const Scene& s, std::size_t chunk) {
            if (chunk == 0) raise_error(ErrorCode::kInvalidArgument, "chunk must be positive");
            return VoxelIterator(s, chunk);
          },
          py::arg("chunk") = std::size_t{1} << 16, py::keep_alive<0, 1>(),
          "Every voxel in Morton order, as an iterator of (coords, colors) pairs of at most "
          "`chunk` voxels: coords an (n, 3) int32 array, colors (n, 3) uint8. Memory holds one "
          "piece at a time, so scenes of any size stream. Each piece releases the GIL. The default "
          "of "
          "65536 voxels (1 MB per piece) streams fastest: much larger pieces are fresh "
          "allocations the kernel must zero.")
      .def(
          "save",
          [](const Scene& s, const std::filesystem::path& path) {
            Result<void> r;
            {
              py::gil_scoped_release release;
              r = write_vdag(path, s.contents());
            }
            unwrap(std::move(r));
          },
          py::arg("path"),
          "Writes the scene as a .vdag file, atomically (a temporary file renamed into place: "
          "a failed write leaves nothing). Raises IoError.")
      .def(
          "recode",
          [](const Scene& s, const std::string& codec) {
            Result<Scene::Recoded> r;
            Result<Scene> scene;
            {
              py::gil_scoped_release release;
              r = s.recode(codec);
              if (r) scene = Scene::from_contents(std::move(r->contents));
            }
            if (!r) unwrap(std::move(r));
            return std::make_unique<Scene>(unwrap(std::move(scene)));
          },
          py::arg("codec"),
          "A new scene with the same DAG and the colors re-encoded by `codec` (a spec such as "
          "\"vbr:threshold=0.03\", \"bc1\", \"image:avif:q=60\"); its info's color_error "
          "measures the new colors. Not interruptible. Raises InvalidArgumentError for an "
          "unknown codec or bad options.")
      .def("render", &render_scene, py::arg("view") = "iso", py::arg("camera") = py::none(),
           py::arg("width") = 1024, py::arg("height") = 768, py::arg("lod") = 0.0,
           py::arg("up") = py::none(), py::arg("fov") = 50.0,
           py::arg("background") = std::vector<int>{40, 44, 52}, py::arg("threads") = 0,
           "Ray-casts the scene into an (height, width, 3) uint8 sRGB array (row 0 at the top), "
           "as `voxdag render` does.\n\n"
           "view: \"iso\", \"front\" or \"top\", framing the occupied bounds; camera: a dict "
           "{\"eye\": (x, y, z), \"target\": (x, y, z), \"up\": (x, y, z), \"fov\": degrees} in "
           "voxel units overrides it (up defaults to the scene's up axis, fov to `fov`). lod: "
           "stop at nodes smaller than this many pixels (needs mips). up: the scene's up axis "
           "\"x\", \"y\" or \"z\" (default: the file's META, else z). Runs on `threads` threads "
           "(0: all) without the GIL; not interruptible. Raises InvalidArgumentError.");

  m.def("open", &open_scene, py::arg("path"),
        "Opens a .vdag file. The DAG and the color payload are read once (the library's "
        "Scene::open); colors are decoded on demand. Raises an Error subclass naming the file "
        "and byte offset for a missing, truncated or corrupt file.");
  m.def("build", &build_arrays, py::arg("coords"), py::arg("colors"),
        py::arg("resolution") = py::none(), py::arg("codec") = "raw", py::arg("mips") = false,
        py::arg("index") = "counts", py::arg("duplicates") = "last", py::arg("threads") = 0,
        py::arg("progress") = py::none(),
        "Builds a scene from voxels: coords an (N, 3) array of non-negative integers, colors "
        "(N, 3) uint8 sRGB.\n\n"
        "resolution: a power of two holding every coordinate (None: the smallest one, at "
        "least 4). Cells given more than once keep the last color (duplicates=\"last\") or "
        "the linear-light mean (\"average\"). codec, mips, index as `voxdag build`. progress: "
        "callable(stage, done, total) -> bool|None, False stops the build "
        "(InterruptedError); an exception it raises propagates. Releases the GIL; Ctrl-C "
        "raises KeyboardInterrupt.");
  m.def("build_file", &build_file, py::arg("path"), py::arg("resolution") = py::none(),
        py::arg("codec") = "raw", py::arg("mips") = false, py::arg("index") = "counts",
        py::arg("memory") = 0, py::arg("spill_dir") = std::filesystem::path(),
        py::arg("threads") = 0, py::arg("chunk") = 0, py::arg("progress") = py::none(),
        "Builds a scene from a file, as `voxdag build` does: .vox, .ply, .binvox, meshes "
        "(glTF/GLB, OBJ, FBX, ...; voxelized at `resolution`, default 1024).\n\n"
        "memory: a budget in bytes past which mesh builds spill colors to temporary files in "
        "spill_dir (0: none). progress as build(). Releases the GIL; Ctrl-C raises "
        "KeyboardInterrupt.");
  m.def(
      "codecs",
      [] {
        std::vector<std::string> names;
        for (const ColorCodec* c : all_codecs()) names.emplace_back(c->name());
        return names;
      },
      "Names of the registered color codecs.");
}
