target_sources(voxdag PRIVATE
  src/format/vdag_read.cpp
  src/format/vdag_variant.cpp
  src/format/vdag_write.cpp)
