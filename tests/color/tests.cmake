voxdag_test(voxdag_color_tests color/color_stream_test.cpp color/raw_codec_test.cpp)
