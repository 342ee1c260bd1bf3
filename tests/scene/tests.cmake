voxdag_test(voxdag_batch_tests scene/batch_test.cpp scene/lookup_test.cpp)
