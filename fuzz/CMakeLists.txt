# libFuzzer targets (clang-19: -DCMAKE_CXX_COMPILER=clang++-19 -DVOXDAG_FUZZ=ON). The whole
# library is built with -fsanitize=fuzzer-no-link,address,undefined (top-level CMakeLists); each
# target links libFuzzer's main. scripts/fuzz.sh builds and runs them.
set(VOXDAG_FUZZ_TARGETS fuzz_vox fuzz_ply fuzz_binvox fuzz_vdag fuzz_codec_raw fuzz_codec_bc1
                        fuzz_codec_vbr fuzz_codec_palette fuzz_codec_image fuzz_codec_block fuzz_block
                        fuzz_roundtrip fuzz_gltf)

foreach(target ${VOXDAG_FUZZ_TARGETS})
  if(target MATCHES "^fuzz_codec_(.*)$")
    add_executable(${target} fuzz_codec.cpp)
    target_compile_definitions(${target} PRIVATE VOXDAG_FUZZ_CODEC="${CMAKE_MATCH_1}")
  else()
    add_executable(${target} ${target}.cpp)
  endif()
  target_link_libraries(${target} PRIVATE voxdag::voxdag fmt::fmt)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
endforeach()

# Writes seed inputs for the codec and round-trip targets (payloads made by the encoders).
add_executable(fuzz_seeds fuzz_seeds.cpp)
target_link_libraries(fuzz_seeds PRIVATE voxdag::voxdag fmt::fmt)
set_target_properties(fuzz_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
add_custom_target(fuzz_all DEPENDS ${VOXDAG_FUZZ_TARGETS} fuzz_seeds)
