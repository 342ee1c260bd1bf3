target_sources(voxdag_format PRIVATE
  src/format/metadata.cpp
  src/format/part_file.cpp
  src/format/vdag_read.cpp
  src/format/vdag_variant.cpp
  src/format/vdag_write.cpp)
target_link_libraries(voxdag_format PUBLIC voxdag_core PRIVATE ${VOXDAG_HEADER_ONLY} PkgConfig::XXHASH)
