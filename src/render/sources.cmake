target_sources(voxdag PRIVATE
  src/render/png.cpp
  src/render/render.cpp)
