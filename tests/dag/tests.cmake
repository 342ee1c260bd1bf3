voxdag_test(voxdag_dag_tests dag/dag_test.cpp dag/naive_dag.cpp)
