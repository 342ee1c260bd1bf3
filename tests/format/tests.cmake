# owned by the format work
voxdag_test(voxdag_format_tests format/vdag_test.cpp format/golden_test.cpp
            format/open_vdag_test.cpp format/metadata_test.cpp)
