// libFuzzer target: parse_ply on arbitrary bytes (see fuzz_import.hpp for the checks).
#include "fuzz_import.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return voxdag::fuzz::import_one(data, size, voxdag::parse_ply);
}
