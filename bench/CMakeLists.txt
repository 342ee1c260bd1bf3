# benchmark programs are added here
add_executable(voxdag_bench_dag bench_dag.cpp)
target_link_libraries(voxdag_bench_dag PRIVATE voxdag::voxdag fmt::fmt nlohmann_json::nlohmann_json)
set_target_properties(voxdag_bench_dag PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
add_executable(voxdag_bench_codecs bench_codecs.cpp)
target_link_libraries(voxdag_bench_codecs PRIVATE voxdag::voxdag fmt::fmt nlohmann_json::nlohmann_json)
target_include_directories(voxdag_bench_codecs PRIVATE ${PROJECT_SOURCE_DIR}/src)
set_target_properties(voxdag_bench_codecs PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
# The ray-casting benchmark compares against Embree 3 (Debian libembree-dev); built only when found.
find_package(embree 3 QUIET)
if(embree_FOUND)
  add_executable(voxdag_bench_render bench_render.cpp)
  target_link_libraries(voxdag_bench_render PRIVATE voxdag::voxdag embree TBB::tbb tsl::robin_map
                                                    PkgConfig::XXHASH fmt::fmt nlohmann_json::nlohmann_json)
  set_target_properties(voxdag_bench_render PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
else()
  message(STATUS "Embree 3 not found: voxdag_bench_render is not built (apt-get install libembree-dev)")
endif()
