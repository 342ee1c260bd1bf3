// export_vox: every voxel with its color out to MagicaVoxel .vox (the reader is vox.cpp).
#include <map>

#include <fmt/format.h>

#include "core/bytes.hpp"
#include "voxdag/import.hpp"
#include "voxdag/io.hpp"
#include "voxdag/morton.hpp"

namespace voxdag {
namespace {

void put_tag(std::vector<std::uint8_t>& out, const char (&tag)[5]) {
  out.insert(out.end(), tag, tag + 4);
}
void put_string(std::vector<std::uint8_t>& out, std::string_view s) {
  bytes::append_le<std::uint32_t>(out, static_cast<std::uint32_t>(s.size()));
  out.insert(out.end(), s.begin(), s.end());
}
// A chunk without children: tag, content size, 0, content.
void put_chunk(std::vector<std::uint8_t>& out, const char (&tag)[5],
               const std::vector<std::uint8_t>& content) {
  put_tag(out, tag);
  bytes::append_le<std::uint32_t>(out, static_cast<std::uint32_t>(content.size()));
  bytes::append_le<std::uint32_t>(out, 0);
  out.insert(out.end(), content.begin(), content.end());
}

}  // namespace

Result<void> export_vox(const VoxelSet& voxels, const std::filesystem::path& path) {
  // Palette: distinct colors in order of first appearance; index 1..255.
  std::map<std::uint32_t, std::uint8_t> index_of;
  std::vector<Rgb8> palette;
  std::vector<std::uint8_t> voxel_index(voxels.size());
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    const Rgb8 c = voxels.colors[i];
    const std::uint32_t key = c.r | c.g << 8 | c.b << 16;
    auto it = index_of.find(key);
    if (it == index_of.end()) {
      if (palette.size() == 255) {
        return fail(
            ErrorCode::kUnsupported,
            "more than 255 distinct colors do not fit a MagicaVoxel palette; export to .ply",
            path.string());
      }
      palette.push_back(c);
      it = index_of.emplace(key, static_cast<std::uint8_t>(palette.size())).first;
    }
    voxel_index[i] = it->second;
  }
  // Tiles of side min(256, N), keyed by tile coordinate; voxels in Morton order stay grouped
  // enough that a map of per-tile lists is cheap.
  const std::uint32_t side = std::min(256u, voxels.resolution());
  std::map<std::uint64_t, std::vector<std::uint8_t>> tiles;  // morton of tile -> XYZI content
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    const Coord3 c = morton_decode3(voxels.codes[i]);
    auto& t = tiles[morton_encode3(c.x / side, c.y / side, c.z / side)];
    t.insert(t.end(), {static_cast<std::uint8_t>(c.x % side), static_cast<std::uint8_t>(c.y % side),
                       static_cast<std::uint8_t>(c.z % side), voxel_index[i]});
  }
  if (tiles.empty()) tiles[0] = {};

  std::vector<std::uint8_t> children;
  for (const auto& [key, xyzi] : tiles) {
    std::vector<std::uint8_t> size;
    bytes::append_le<std::uint32_t>(size, side);
    bytes::append_le<std::uint32_t>(size, side);
    bytes::append_le<std::uint32_t>(size, side);
    put_chunk(children, "SIZE", size);
    std::vector<std::uint8_t> content;
    bytes::append_le<std::uint32_t>(content, static_cast<std::uint32_t>(xyzi.size() / 4));
    content.insert(content.end(), xyzi.begin(), xyzi.end());
    put_chunk(children, "XYZI", content);
  }
  // Scene graph: nTRN 0 -> nGRP 1 -> (nTRN 2+2k -> nSHP 3+2k -> model k).
  const auto model_count = static_cast<std::int32_t>(tiles.size());
  auto transform = [&](std::int32_t id, std::int32_t child, const std::string& t) {
    std::vector<std::uint8_t> c;
    bytes::append_le<std::int32_t>(c, id);
    bytes::append_le<std::uint32_t>(c, 0);  // no node attributes
    bytes::append_le<std::int32_t>(c, child);
    bytes::append_le<std::int32_t>(c, -1);                // reserved
    bytes::append_le<std::int32_t>(c, id == 0 ? -1 : 0);  // layer
    bytes::append_le<std::uint32_t>(c, 1);                // one frame
    if (t.empty()) {
      bytes::append_le<std::uint32_t>(c, 0);
    } else {
      bytes::append_le<std::uint32_t>(c, 1);
      put_string(c, "_t");
      put_string(c, t);
    }
    put_chunk(children, "nTRN", c);
  };
  transform(0, 1, "");
  {
    std::vector<std::uint8_t> c;
    bytes::append_le<std::int32_t>(c, 1);
    bytes::append_le<std::uint32_t>(c, 0);
    bytes::append_le<std::uint32_t>(c, static_cast<std::uint32_t>(model_count));
    for (std::int32_t k = 0; k < model_count; ++k) bytes::append_le<std::int32_t>(c, 2 + 2 * k);
    put_chunk(children, "nGRP", c);
  }
  std::int32_t k = 0;
  const std::uint32_t half = side / 2;
  for (const auto& [key, xyzi] : tiles) {
    const Coord3 t = morton_decode3(key);
    // MagicaVoxel centres a model on its translation: voxel v lands at T + v - size/2.
    transform(2 + 2 * k, 3 + 2 * k,
              fmt::format("{} {} {}", t.x * side + half, t.y * side + half, t.z * side + half));
    std::vector<std::uint8_t> c;
    bytes::append_le<std::int32_t>(c, 3 + 2 * k);
    bytes::append_le<std::uint32_t>(c, 0);
    bytes::append_le<std::uint32_t>(c, 1);
    bytes::append_le<std::int32_t>(c, k);
    bytes::append_le<std::uint32_t>(c, 0);
    put_chunk(children, "nSHP", c);
    ++k;
  }
  {
    std::vector<std::uint8_t> c;  // layer 0, referenced by the model transforms
    bytes::append_le<std::int32_t>(c, 0);
    bytes::append_le<std::uint32_t>(c, 0);
    bytes::append_le<std::int32_t>(c, -1);
    put_chunk(children, "LAYR", c);
  }
  std::vector<std::uint8_t> rgba;
  for (int i = 0; i < 256; ++i) {
    const Rgb8 c = i < static_cast<int>(palette.size()) ? palette[i] : Rgb8{0, 0, 0};
    rgba.insert(rgba.end(), {c.r, c.g, c.b, 255});
  }
  put_chunk(children, "RGBA", rgba);

  std::vector<std::uint8_t> file;
  put_tag(file, "VOX ");
  bytes::append_le<std::uint32_t>(file, 200);
  put_tag(file, "MAIN");
  bytes::append_le<std::uint32_t>(file, 0);
  bytes::append_le<std::uint32_t>(file, static_cast<std::uint32_t>(children.size()));
  file.insert(file.end(), children.begin(), children.end());
  return write_file_atomic(path, file);
}

}  // namespace voxdag
