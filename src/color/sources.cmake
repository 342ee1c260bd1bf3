target_sources(voxdag PRIVATE
  src/color/codec_registry.cpp
  src/color/color_stream.cpp
  src/color/raw_codec.cpp
  src/color/vbr_codec.cpp
  src/color/bc1_codec.cpp
  src/color/metrics.cpp)
