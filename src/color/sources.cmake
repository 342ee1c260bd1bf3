target_sources(voxdag PRIVATE
  src/color/codec_registry.cpp
  src/color/color_stream.cpp
  src/color/raw_codec.cpp)
