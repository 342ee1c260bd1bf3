# owned by the voxelizer work
voxdag_test(voxdag_voxelize_tests voxelize/overlap_test.cpp voxelize/voxelize_test.cpp
            voxelize/mesh_test.cpp voxelize/alpha_test.cpp)
# Measurement program for docs/voxelize.md (not a test).
add_executable(voxelize_measure voxelize/measure.cpp)
target_link_libraries(voxelize_measure PRIVATE voxdag::voxdag)
# EXT_meshopt_compression / KHR_mesh_quantization: the twins are made with the meshoptimizer
# encoder, so this executable links the library itself.
voxdag_test(voxdag_meshopt_tests voxelize/meshopt_test.cpp)
target_link_libraries(voxdag_meshopt_tests PRIVATE meshoptimizer::meshoptimizer)
add_dependencies(voxdag_meshopt_tests voxdag_cli)  # CliBuildsACompressedGlb runs the voxdag binary
