# owned by the voxelizer work
voxdag_test(voxdag_voxelize_tests voxelize/overlap_test.cpp voxelize/voxelize_test.cpp
            voxelize/mesh_test.cpp voxelize/alpha_test.cpp)
# Measurement program for docs/voxelize.md (not a test).
add_executable(voxelize_measure voxelize/measure.cpp)
target_link_libraries(voxelize_measure PRIVATE voxdag::voxdag)
