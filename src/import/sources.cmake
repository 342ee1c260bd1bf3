target_sources(voxdag_import PRIVATE
  src/import/binvox.cpp
  src/import/detect_input.cpp
  src/import/import_file.cpp
  src/import/ply.cpp
  src/import/vox.cpp
  src/import/vox_default_palette.cpp
  src/import/ply_write.cpp
  src/import/vox_write.cpp)
# Mesh loading: assimp (libassimp-dev) and meshoptimizer (Debian 12: 0.18, CMake package config)
# for gltfpack's EXT_meshopt_compression; textures through stb_image (libstb-dev).
find_package(assimp REQUIRED)
find_package(meshoptimizer REQUIRED)
target_sources(voxdag_import PRIVATE
  src/import/gltf_meshopt.cpp
  src/import/image_decode.cpp
  src/import/mesh_load.cpp)
target_link_libraries(voxdag_import PUBLIC voxdag_core
                      PRIVATE ${VOXDAG_HEADER_ONLY} TBB::tbb spdlog::spdlog assimp::assimp
                              meshoptimizer::meshoptimizer)
