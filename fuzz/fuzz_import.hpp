// One body for the three import targets: parse, and when the parser accepts, check the result's
// invariants (normalized, inside the grid, one color per code).
#pragma once

#include <cstdint>
#include <span>

#include "fuzz_util.hpp"
#include "voxdag/import.hpp"

namespace voxdag::fuzz {

template <class Parse>
int import_one(const std::uint8_t* data, std::size_t size, Parse parse) {
  ImportSettings settings;
  // Legitimate files may ask for up to 2^28 voxels; keep each run fast and within libFuzzer's
  // memory limit. The limit itself is exercised: kTooLarge is a normal answer.
  settings.max_voxels = 1u << 22;
  auto r = parse(std::span<const std::uint8_t>(data, size), "fuzz", settings);
  if (!r) {
    VOXDAG_FUZZ_CHECK(r.error().code != ErrorCode::kOk);
    VOXDAG_FUZZ_CHECK(!r.error().message.empty());
    VOXDAG_FUZZ_CHECK(r.error().offset <= static_cast<std::int64_t>(size));
    return 0;
  }
  VOXDAG_FUZZ_CHECK(r->codes.size() == r->colors.size());
  VOXDAG_FUZZ_CHECK(r->is_normalized());
  VOXDAG_FUZZ_CHECK(r->size() <= settings.max_voxels);
  return 0;
}

}  // namespace voxdag::fuzz
