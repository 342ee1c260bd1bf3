voxdag_test(voxdag_render_tests render/render_test.cpp render/reference_marcher.cpp
            render/golden_test.cpp render/up_axis_test.cpp
            render/occlusion_test.cpp render/lighting_test.cpp render/camera_fit_test.cpp
            render/packed_render_test.cpp render/render_exact_test.cpp
            render/beam_test.cpp render/embree_agreement_test.cpp)
add_dependencies(voxdag_render_tests voxdag_cli)  # RenderCli runs the voxdag binary
# The Embree agreement test runs when Embree 3 is found (libembree-dev, as for
# voxdag_bench_render); without it the test reports itself skipped.
find_package(embree 3 QUIET)
if(embree_FOUND)
  target_link_libraries(voxdag_render_tests PRIVATE embree)
  target_compile_definitions(voxdag_render_tests PRIVATE VOXDAG_HAVE_EMBREE=1)
endif()
