target_sources(voxdag_core PRIVATE
  src/color/codec_registry.cpp
  src/color/color_stream.cpp
  src/color/stream_encode.cpp
  src/color/color_quality.cpp
  src/color/metrics.cpp
  src/color/quality_search.cpp
  src/color/auto_codec.cpp
  # one folder per codec
  src/color/raw/raw_codec.cpp
  src/color/vbr/vbr_codec.cpp
  src/color/vbr/vbr_decode.cpp
  src/color/vbr/vbr_decode_v2.cpp
  src/color/vbr/vbr_decode_v3.cpp
  src/color/vbr/vbr_encode.cpp
  src/color/vbr/vbr_format.cpp
  src/color/vbr/vbr_format_v3.cpp
  src/color/vbr/vbr_options.cpp
  src/color/vbr/vbr_stream.cpp
  src/color/vbr/vbr_psnr.cpp
  src/color/bc1/bc1_codec.cpp
  src/color/palette/palette_codec.cpp
  src/color/block/block_codec.cpp
  src/color/block/block_decoder.cpp
  src/color/block/block_encoder.cpp
  src/color/block/block_options.cpp
  src/color/block/block_payload.cpp
  src/color/block/block_search.cpp
  src/color/block/block_stream_encoder.cpp
  src/color/block/block_transform.cpp
  src/color/block/coef_coder.cpp)
# The image codec (its own component, needing the format libraries): src/color/image/sources.cmake.
