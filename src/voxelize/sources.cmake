# owned by the voxelizer work
find_package(assimp REQUIRED)
find_package(meshoptimizer REQUIRED)  # Debian 12: 0.18, CMake package config
target_sources(voxdag PRIVATE
  src/voxelize/chunk_voxelizer.cpp
  src/voxelize/gltf_meshopt.cpp
  src/voxelize/image_decode.cpp
  src/voxelize/mesh_load.cpp
  src/voxelize/texture.cpp
  src/voxelize/triangle_box.cpp
  src/voxelize/voxelize.cpp)
target_link_libraries(voxdag PRIVATE assimp::assimp meshoptimizer::meshoptimizer)
