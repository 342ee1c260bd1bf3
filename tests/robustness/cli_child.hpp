// Runs the voxdag CLI (VOXDAG_CLI) as a child process for the robustness tests: fork + execv,
// stdout and stderr to files, an optional hook run in the child before exec (resource limits,
// signal dispositions), and helpers to signal and reap it.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

namespace voxdag::test {

struct Child {
  pid_t pid = -1;
  std::filesystem::path out, err;

  // Waits for the child; returns the exit code, or 128 + signal when it was killed by one.
  int wait() {
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    pid = -1;
    if (WIFEXITED(status)) return WEXITSTATUS(status);
    return WIFSIGNALED(status) ? 128 + WTERMSIG(status) : -1;
  }
  std::string stderr_text() const {
    std::ifstream f(err);
    return {std::istreambuf_iterator<char>(f), {}};
  }
};

// Starts VOXDAG_CLI with `args`; its output goes to `logs`/cli.out and cli.err. `in_child` runs
// after fork, before exec (async-signal-safe calls only).
inline Child spawn_cli(const std::vector<std::string>& args, const std::filesystem::path& logs,
                       const std::function<void()>& in_child = {}) {
  Child c;
  c.out = logs / "cli.out";
  c.err = logs / "cli.err";
  std::vector<std::string> argv_s{VOXDAG_CLI};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  const std::string out = c.out.string(), err = c.err.string();
  c.pid = ::fork();
  if (c.pid == 0) {
    const int o = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(o, 1);
    ::dup2(e, 2);
    if (in_child) in_child();
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return c;
}

// Runs to completion and returns the exit code.
inline int run_cli_child(const std::vector<std::string>& args, const std::filesystem::path& logs,
                         std::string* err_text = nullptr,
                         const std::function<void()>& in_child = {}) {
  Child c = spawn_cli(args, logs, in_child);
  const int code = c.wait();
  if (err_text) *err_text = c.stderr_text();
  return code;
}

inline std::string read_all(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

inline void write_all(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary);
  f << bytes;
}

// Names of the entries of a folder, sorted.
inline std::vector<std::string> list_dir(const std::filesystem::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace voxdag::test
