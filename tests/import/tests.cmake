# owned by the importer work
voxdag_test(voxdag_import_tests import/vox_test.cpp import/ply_test.cpp import/binvox_test.cpp
            import/reject_test.cpp)
