voxdag_test(voxdag_core_tests core/morton_test.cpp core/voxels_test.cpp core/io_test.cpp)
