target_sources(voxdag_core PRIVATE
  src/dag/build.cpp
  src/dag/dag.cpp
  src/dag/dag_validate.cpp)
