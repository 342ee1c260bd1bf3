// A terminal progress bar for library ProgressFn callbacks: one line on stderr, redrawn at most
// ten times a second, only when stderr is a terminal and the user did not ask for quiet output.
// It shows the stage, the fraction done, the elapsed time, an ETA and, for stages that report a
// count (total == 0, see progress.hpp), its rate, e.g. "12.3 M voxels/s".
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

#include "voxdag/progress.hpp"

namespace voxdag::cli {

// SIGINT/SIGTERM set a flag that makes every ProgressBar callback ask the library call to stop;
// the call then fails with kInterrupted and writes no output.
void install_interrupt_handler();
bool interrupted();

class ProgressBar {
 public:
  explicit ProgressBar(bool enabled);
  ~ProgressBar();
  // The callback to pass to library settings (also when the bar is hidden: it carries
  // interruption); valid while this object lives.
  ProgressFn callback();
  // Clears the bar line (before printing results).
  void finish();

 private:
  bool update(std::string_view stage, std::uint64_t done, std::uint64_t total);
  bool enabled_;
  bool drawn_ = false;
  std::string stage_;
  std::string unit_;  // what the current stage counts ("voxels"), if it reports a count
  std::uint64_t count_ = 0;
  std::chrono::steady_clock::time_point stage_start_, last_draw_;
};

}  // namespace voxdag::cli
