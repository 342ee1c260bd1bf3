target_sources(voxdag_render PRIVATE
  src/render/beam.cpp
  src/render/camera.cpp
  src/render/render_png.cpp
  src/render/render.cpp
  src/render/up_axis.cpp)
target_link_libraries(voxdag_render PUBLIC voxdag_core voxdag_format voxdag_png
                      PRIVATE ${VOXDAG_HEADER_ONLY} TBB::tbb)
