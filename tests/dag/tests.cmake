voxdag_test(voxdag_dag_tests dag/dag_test.cpp dag/naive_dag.cpp)
voxdag_test(voxdag_dag_view_tests dag/dag_view_test.cpp dag/naive_dag.cpp)
voxdag_test(voxdag_packed_dag_tests dag/packed_dag_test.cpp dag/naive_dag.cpp)
