target_sources(voxdag PRIVATE
  src/import/binvox.cpp
  src/import/import_file.cpp
  src/import/ply.cpp
  src/import/vox.cpp
  src/import/vox_default_palette.cpp)
