# owned by the voxelizer work
target_sources(voxdag PRIVATE
  src/voxelize/chunk_voxelizer.cpp
  src/voxelize/texture.cpp
  src/voxelize/triangle_box.cpp
  src/voxelize/voxelize.cpp)
