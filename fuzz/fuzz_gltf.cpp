// libFuzzer target: detail::rewrite_gltf (EXT_meshopt_compression / KHR_mesh_quantization) on
// arbitrary bytes taken as a GLB or .gltf. An accepted input's rewrite must be a GLB that needs
// no further rewrite. (External buffer URIs resolve against the working directory.)
#include <cstdint>
#include <span>

#include "fuzz_util.hpp"
#include "import/gltf_meshopt.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> in(data, size);
  auto r = voxdag::detail::rewrite_gltf(in, "fuzz.glb", std::uint64_t{1} << 26);
  if (!r) {
    VOXDAG_FUZZ_CHECK(r.error().code != voxdag::ErrorCode::kOk);
    VOXDAG_FUZZ_CHECK(!r.error().message.empty());
    return 0;
  }
  if (!*r) return 0;
  const std::vector<std::uint8_t>& glb = **r;
  VOXDAG_FUZZ_CHECK(glb.size() >= 28 && glb.size() % 4 == 0 && glb[0] == 'g' && glb[3] == 'F');
  auto again = voxdag::detail::rewrite_gltf(glb, "fuzz.glb", std::uint64_t{1} << 26);
  VOXDAG_FUZZ_CHECK(again && !*again);
  return 0;
}
