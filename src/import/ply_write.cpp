// export_ply: every voxel with its color out to PLY (the reader is ply.cpp).
#include <fmt/format.h>

#include "core/bytes.hpp"
#include "voxdag/import.hpp"
#include "voxdag/io.hpp"
#include "voxdag/morton.hpp"

namespace voxdag {

Result<void> export_ply(const VoxelSet& voxels, const std::filesystem::path& path, bool ascii) {
  return write_file_atomic_stream(path, [&](const ByteSink& sink) -> Result<void> {
    const std::string header = fmt::format(
        "ply\nformat {} 1.0\ncomment voxdag export: integer grid coordinates, grid {}^3\n"
        "element vertex {}\nproperty int x\nproperty int y\nproperty int z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        ascii ? "ascii" : "binary_little_endian", voxels.resolution(), voxels.size());
    if (auto r = sink({reinterpret_cast<const std::uint8_t*>(header.data()), header.size()}); !r) {
      return r;
    }
    std::vector<std::uint8_t> buf;
    buf.reserve(1 << 20);
    for (std::size_t i = 0; i < voxels.size(); ++i) {
      const Coord3 c = morton_decode3(voxels.codes[i]);
      const Rgb8 col = voxels.colors[i];
      if (ascii) {
        const std::string line =
            fmt::format("{} {} {} {} {} {}\n", c.x, c.y, c.z, col.r, col.g, col.b);
        buf.insert(buf.end(), line.begin(), line.end());
      } else {
        bytes::append_le<std::uint32_t>(buf, c.x);
        bytes::append_le<std::uint32_t>(buf, c.y);
        bytes::append_le<std::uint32_t>(buf, c.z);
        buf.insert(buf.end(), {col.r, col.g, col.b});
      }
      if (buf.size() >= (1 << 20) - 64) {
        if (auto r = sink(buf); !r) return r;
        buf.clear();
      }
    }
    return sink(buf);
  });
}

}  // namespace voxdag
