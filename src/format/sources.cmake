target_sources(voxdag PRIVATE
  src/format/part_file.cpp
  src/format/vdag_read.cpp
  src/format/vdag_write.cpp)
