// voxdag/progress.hpp — progress reporting from long library calls.
//
// Library calls that can take more than a second accept a ProgressFn. They call it from the calling
// thread only, at most a few hundred times per stage, with `done` non-decreasing and <= `total`.
// An empty function is allowed and costs nothing. Returning false asks the call to stop early; the
// call then fails with ErrorCode::kInterrupted.
//
// A call with total == 0 is a count, not a fraction: `done` items of the kind named by `stage`
// (e.g. "voxels") produced so far in the current stage, non-decreasing, for showing a rate.
// report_count() makes such calls; callbacks that only draw fractions can ignore them.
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

// A count report (total == 0): `count` items of kind `what` made so far in the current stage.
inline bool report_count(const ProgressFn& fn, std::string_view what, std::uint64_t count) {
  return !fn || fn(what, count, 0);
}

}  // namespace voxdag
