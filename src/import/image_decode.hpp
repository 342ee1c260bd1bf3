// Internal: image decoding for the mesh loader (stb_image, compiled privately in image_decode.cpp).
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "voxdag/error.hpp"
#include "voxdag/mesh.hpp"

namespace voxdag::detail {

// Decodes PNG, JPEG, BMP, TGA, GIF (first frame), PSD, HDR or PNM bytes into RGBA8.
// kCorrupt with stb_image's reason when the bytes are not a decodable image; kTooLarge when the
// header declares more than `max_texels` texels (checked before decoding). Reentrant.
Result<Image> decode_image(std::span<const std::uint8_t> bytes, const std::string& name,
                           std::uint64_t max_texels);

}  // namespace voxdag::detail
