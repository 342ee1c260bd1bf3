target_sources(voxdag PRIVATE
  src/format/metadata.cpp
  src/format/vdag_read.cpp
  src/format/vdag_write.cpp)
