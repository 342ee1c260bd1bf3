target_sources(voxdag_core PRIVATE
  src/dag/build.cpp
  src/dag/dag.cpp
  src/dag/dag_validate.cpp
  src/dag/packed_dag.cpp
  src/dag/packed_io.cpp
  src/dag/packed_validate.cpp)
