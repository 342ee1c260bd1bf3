#include "import/image_decode.hpp"

#include <cstring>
#include <limits>

#include <fmt/format.h>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
// Compiled here with static linkage so that no other module's copy of stb_image can clash.
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_NO_STDIO
#define STBI_FAILURE_USERMSG
#include <stb/stb_image.h>
#pragma GCC diagnostic pop

namespace voxdag::detail {

Result<Image> decode_image(std::span<const std::uint8_t> bytes, const std::string& name,
                           std::uint64_t max_texels) {
  if (bytes.empty()) return fail(ErrorCode::kTruncated, "image file is empty", name, 0);
  if (bytes.size() > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    return fail(ErrorCode::kTooLarge, "image file larger than 2 GiB", name, 0);
  }
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int len = static_cast<int>(bytes.size());
  int w = 0, h = 0, comp = 0;
  if (!stbi_info_from_memory(data, len, &w, &h, &comp)) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("not a decodable image: {}", stbi_failure_reason()), name, 0);
  }
  if (w <= 0 || h <= 0 ||
      static_cast<std::uint64_t>(w) * static_cast<std::uint64_t>(h) > max_texels) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("image of {}x{} texels exceeds the limit of {}", w, h, max_texels),
                name, 0);
  }
  stbi_uc* pixels = stbi_load_from_memory(data, len, &w, &h, &comp, 4);
  if (!pixels) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("image decoding failed: {}", stbi_failure_reason()), name, 0);
  }
  Image img;
  img.width = static_cast<std::uint32_t>(w);
  img.height = static_cast<std::uint32_t>(h);
  img.name = name;
  img.rgba.assign(pixels, pixels + static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4);
  stbi_image_free(pixels);
  return img;
}

}  // namespace voxdag::detail
