voxdag_test(voxdag_render_tests render/render_test.cpp render/reference_marcher.cpp
            render/golden_test.cpp render/up_axis_test.cpp
            render/occlusion_test.cpp render/lighting_test.cpp render/camera_fit_test.cpp
            render/packed_render_test.cpp render/render_exact_test.cpp
            render/beam_test.cpp)
add_dependencies(voxdag_render_tests voxdag_cli)  # RenderCli runs the voxdag binary
