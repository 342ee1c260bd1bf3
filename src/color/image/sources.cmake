# The image codec: the color stream as a 2D Morton image through PNG, WebP, AVIF, JPEG XL or JPEG
# (Debian: libpng-dev libwebp-dev libavif-dev libjxl-dev libturbojpeg0-dev). Registered by
# register_image_codec() (include/voxdag/image_codec.hpp) or by the all-in-one voxdag::voxdag.
target_sources(voxdag_image_codec PRIVATE
  src/color/image/image_codec.cpp
  src/color/image/image_codec_formats.cpp)
pkg_check_modules(IMAGE_CODECS REQUIRED IMPORTED_TARGET libwebp libavif libjxl libjxl_threads
                  libturbojpeg)
target_link_libraries(voxdag_image_codec PUBLIC voxdag_core
                      PRIVATE voxdag_png TBB::tbb PkgConfig::PNG PkgConfig::IMAGE_CODECS)
