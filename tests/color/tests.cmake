voxdag_test(voxdag_color_tests color/color_stream_test.cpp color/raw_codec_test.cpp
            color/spill_test.cpp)
voxdag_test(voxdag_codec_tests color/vbr_test.cpp color/vbr_v2_test.cpp color/vbr_v3_test.cpp color/bc1_test.cpp
            color/metrics_test.cpp)
voxdag_test(voxdag_image_codec_tests color/image_codec_test.cpp)
voxdag_test(voxdag_block_codec_tests color/block_codec_test.cpp)
voxdag_test(voxdag_palette_tests color/palette_test.cpp)
voxdag_test(voxdag_quality_tests color/quality_target_test.cpp)
