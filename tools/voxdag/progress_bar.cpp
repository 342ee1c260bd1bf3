#include "progress_bar.hpp"

#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>

#include <fmt/format.h>

namespace voxdag::cli {

namespace {
std::atomic<bool> g_interrupted{false};
extern "C" void on_signal(int) {
  g_interrupted = true;
}
}  // namespace

void install_interrupt_handler() {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
}

bool interrupted() {
  return g_interrupted;
}

ProgressBar::ProgressBar(bool enabled) : enabled_(enabled && ::isatty(STDERR_FILENO)) {}

ProgressBar::~ProgressBar() {
  finish();
}

ProgressFn ProgressBar::callback() {
  return [this](std::string_view stage, std::uint64_t done, std::uint64_t total) {
    if (g_interrupted) return false;
    return !enabled_ || update(stage, done, total);
  };
}

void ProgressBar::finish() {
  if (drawn_) std::fputs("\r\033[K", stderr);
  drawn_ = false;
}

bool ProgressBar::update(std::string_view stage, std::uint64_t done, std::uint64_t total) {
  const auto now = std::chrono::steady_clock::now();
  if (total == 0) {  // a count within the current stage: shown as a rate on the next draw
    unit_ = std::string(stage);
    count_ = done;
    return true;
  }
  if (stage != stage_) {
    stage_ = std::string(stage);
    stage_start_ = now;
    unit_.clear();
    count_ = 0;
  } else if (now - last_draw_ < std::chrono::milliseconds(100) && done < total) {
    return true;
  }
  last_draw_ = now;
  const double frac = total ? static_cast<double>(done) / static_cast<double>(total) : 1.0;
  const int width = 30;
  const int filled = static_cast<int>(frac * width);
  const double elapsed = std::chrono::duration<double>(now - stage_start_).count();
  std::string eta;
  if (frac > 0.02 && frac < 1.0 && elapsed > 0.5) {
    eta = fmt::format(" ETA {:.0f}s", elapsed * (1 - frac) / frac);
  }
  std::string rate;
  if (!unit_.empty() && elapsed > 0.2) {
    rate = fmt::format("  {:.1f} M {}/s", static_cast<double>(count_) / elapsed / 1e6, unit_);
  }
  fmt::print(stderr, "\r\033[K{:<9} [{}{}] {:3.0f}%  {:.1f}s{}{}", stage_, std::string(filled, '#'),
             std::string(width - filled, '.'), 100 * frac, elapsed, eta, rate);
  std::fflush(stderr);
  drawn_ = true;
  return true;
}

}  // namespace voxdag::cli
