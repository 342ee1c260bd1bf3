target_sources(voxdag PRIVATE
  src/scene/batch.cpp
  src/scene/build.cpp
  src/scene/dag_variant.cpp
  src/scene/demo.cpp
  src/scene/export.cpp
  src/scene/inspect.cpp
  src/scene/mesh_build.cpp
  src/scene/scene.cpp
  src/scene/stream_build.cpp)
