# The query side (voxdag::query): open a .vdag, look voxels up, recode, compare.
target_sources(voxdag_query PRIVATE
  src/scene/batch.cpp
  src/scene/inspect.cpp
  src/scene/scene.cpp)
target_link_libraries(voxdag_query PUBLIC voxdag_core voxdag_format PRIVATE ${VOXDAG_HEADER_ONLY})
# The build pipeline (voxdag::build): inputs to .vdag contents, the demo scene.
target_sources(voxdag_build PRIVATE
  src/scene/build.cpp
  src/scene/dag_variant.cpp
  src/scene/demo.cpp
  src/scene/mesh_build.cpp
  src/scene/partition.cpp
  src/scene/stream_build.cpp)
target_link_libraries(voxdag_build PUBLIC voxdag_core voxdag_format voxdag_import voxdag_voxelize
                      PRIVATE ${VOXDAG_HEADER_ONLY} TBB::tbb PkgConfig::XXHASH)
