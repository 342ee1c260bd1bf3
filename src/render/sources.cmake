target_sources(voxdag PRIVATE
  src/render/camera.cpp
  src/render/png.cpp
  src/render/render.cpp
  src/render/up_axis.cpp)
