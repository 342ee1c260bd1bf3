// Internal: the MagicaVoxel default palette (see vox_default_palette.cpp).
#pragma once

#include <array>

#include "voxdag/srgb.hpp"

namespace voxdag::detail {

// Color of each .vox color index when the file has no RGBA chunk; entry 0 is unused (black).
extern const std::array<Rgb8, 256> kVoxDefaultPalette;

}  // namespace voxdag::detail
