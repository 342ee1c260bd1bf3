# owned by the voxelizer work
voxdag_test(voxdag_voxelize_tests voxelize/overlap_test.cpp voxelize/voxelize_test.cpp
            voxelize/mesh_test.cpp)
