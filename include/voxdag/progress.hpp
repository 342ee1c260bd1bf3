// voxdag/progress.hpp — progress reporting from long library calls.
//
// Library calls that can take more than a second accept a ProgressFn. They call it from the calling
// thread only, at most a few hundred times per stage, with `done` non-decreasing and <= `total`.
// An empty function is allowed and costs nothing. Returning false asks the call to stop early; the
// call then fails with ErrorCode::kInterrupted.
#pragma once

#include <cstdint>
#include <functional>
#include <string_view>

namespace voxdag {

using ProgressFn =
    std::function<bool(std::string_view stage, std::uint64_t done, std::uint64_t total)>;

// Calls `fn` when it is set; returns true (go on) when it is not.
inline bool report(const ProgressFn& fn, std::string_view stage, std::uint64_t done,
                   std::uint64_t total) {
  return !fn || fn(stage, done, total);
}

}  // namespace voxdag
