// The commands `voxdag` does not run itself (tools/voxdag/commands.hpp): each replaces this
// process with `voxdag-full` and the same command line, after main.cpp parsed and checked it.
// `voxdag-full` is looked for beside this executable (the build tree's bin/), then where the
// install puts it (VOXDAG_FULL_FROM_BIN, relative to this executable's folder: by default
// ../libexec/voxdag/voxdag-full). Nothing is written to stdout before the hand-over, and
// open descriptors (stdin, stdout, stderr) are inherited.
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.hpp"

namespace voxdag::cli {
namespace {

namespace fs = std::filesystem;

// Runs voxdag-full with this process's arguments (/proc/self/cmdline); returns only when it
// cannot be run, with the error printed (exit code 1).
int hand_over() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return print_error(fmt::format("cannot find this executable: {}", ec.message()), 1);
  const fs::path beside = self.parent_path() / "voxdag-full";
  fs::path full = beside;
  if (!fs::exists(full, ec)) full = self.parent_path() / VOXDAG_FULL_FROM_BIN;
  if (!fs::exists(full, ec)) {
    // A lone copy of bin/voxdag: say what is missing and where it was looked for.
    return print_error(fmt::format("this command needs voxdag-full, which is neither beside this "
                                   "executable ({}) nor installed ({}); copy both executables "
                                   "or use `cmake --install` (README, \"The command-line tool\")",
                                   beside.string(), full.lexically_normal().string()),
                       1);
  }
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  const std::string cmdline{std::istreambuf_iterator<char>(in), {}};
  std::vector<char*> argv;
  for (std::size_t at = 0; at < cmdline.size(); at += std::strlen(cmdline.data() + at) + 1)
    argv.push_back(const_cast<char*>(cmdline.data() + at));
  if (argv.empty()) return print_error("cannot read this process's command line", 1);
  argv.push_back(nullptr);
  std::fflush(stdout);
  ::execv(full.c_str(), argv.data());
  return print_error(fmt::format("cannot run {}: {}", full.string(), std::strerror(errno)), 1);
}

}  // namespace

void apply_global_options(const GlobalOptions&) {}

std::optional<int> unregistered_codec(std::string_view) {
  return hand_over();
}

int run_build(const GlobalOptions&, BuildOptions&) {
  return hand_over();
}
int run_merge(const GlobalOptions&, const MergeOptions&) {
  return hand_over();
}
int run_export(const GlobalOptions&, const ExportOptions&) {
  return hand_over();
}
int run_recode(const GlobalOptions&, const RecodeOptions&) {
  return hand_over();
}
int run_demo(const GlobalOptions&, const DemoOptions&) {
  return hand_over();
}
int run_render(const GlobalOptions&, const RenderOptions&) {
  return hand_over();
}
int run_diff(const GlobalOptions&, const DiffOptions&) {
  return hand_over();
}
int run_export_image(const GlobalOptions&, const ExportImageOptions&) {
  return hand_over();
}
int run_view(const GlobalOptions&, const ViewOptions&) {
  return hand_over();
}
int run_export_web(const GlobalOptions&, const ExportWebOptions&) {
  return hand_over();
}

}  // namespace voxdag::cli
