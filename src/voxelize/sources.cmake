# owned by the voxelizer work
target_sources(voxdag_voxelize PRIVATE
  src/voxelize/chunk_voxelizer.cpp
  src/voxelize/texture.cpp
  src/voxelize/triangle_box.cpp
  src/voxelize/voxelize.cpp)
target_link_libraries(voxdag_voxelize PUBLIC voxdag_core voxdag_import PRIVATE TBB::tbb)
