target_sources(voxdag_core PRIVATE
  src/core/color.cpp
  src/core/error.cpp
  src/core/io.cpp
  src/core/process_stats.cpp
  src/core/spill.cpp
  src/core/voxels.cpp)
