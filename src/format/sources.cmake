target_sources(voxdag PRIVATE
  src/format/vdag.cpp)
