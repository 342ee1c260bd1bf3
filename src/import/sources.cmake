target_sources(voxdag PRIVATE
  src/import/import_file.cpp)
