# PNG encoding (libpng; Debian: libpng-dev): the one PNG writer, used by the renderer, the image
# codec and export-image (include/voxdag/png.hpp).
target_sources(voxdag_png PRIVATE src/png/png.cpp)
target_link_libraries(voxdag_png PUBLIC voxdag_core PRIVATE PkgConfig::PNG)
