# owned by the importer work
voxdag_test(voxdag_import_tests import/vox_test.cpp import/ply_test.cpp import/binvox_test.cpp
            import/reject_test.cpp import/detect_input_test.cpp)
# EXT_meshopt_compression / KHR_mesh_quantization: the twins are made with the meshoptimizer
# encoder, so this executable links the library itself.
voxdag_test(voxdag_meshopt_tests import/meshopt_test.cpp)
target_link_libraries(voxdag_meshopt_tests PRIVATE meshoptimizer::meshoptimizer)
add_dependencies(voxdag_meshopt_tests voxdag_cli)  # CliBuildsACompressedGlb runs the voxdag binary
