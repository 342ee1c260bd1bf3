voxdag_test(voxdag_robustness_tests robustness/no_data_lost_test.cpp robustness/limits_test.cpp
            robustness/spill_robustness_test.cpp)
add_dependencies(voxdag_robustness_tests voxdag_cli)
