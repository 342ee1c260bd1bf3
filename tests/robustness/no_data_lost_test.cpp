// No data lost: the voxdag CLI, interrupted (SIGINT, SIGTERM) during a long build, out of disk
// space (RLIMIT_FSIZE), or writing into a read-only folder, exits non-zero with a clear error,
// leaves a pre-existing output byte-for-byte intact, and leaves no temporary file behind.
#include <sys/resource.h>

#include <algorithm>
#include <cerrno>
#include <csignal>

#include <gtest/gtest.h>

#include "robustness/cli_child.hpp"
#include "test_util.hpp"

namespace voxdag {
namespace {

using test::list_dir;
using test::read_all;

const std::string kPrevious = "previous output, must survive\n";

class Interrupt : public ::testing::TestWithParam<int> {};

// A 1024^3 demo build takes seconds (the optimized build: about 3 s on 2 cores); the signal comes
// during it.
TEST_P(Interrupt, DuringBuildKeepsPreviousOutputAndNoTemporaries) {
  const int sig = GetParam();
  test::TempDir dir, logs;
  const auto out = dir / "scene.vdag";
  test::write_all(out, kPrevious);
  auto child =
      test::spawn_cli({"demo", "-q", "--resolution", "1024", "-o", out.string()}, logs.path);
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  ASSERT_EQ(::kill(child.pid, sig), 0);
  const int code = child.wait();
  if (code == 0) GTEST_SKIP() << "the build finished before the signal arrived";
  EXPECT_EQ(code, 1) << child.stderr_text();
  EXPECT_NE(child.stderr_text().find("interrupted"), std::string::npos) << child.stderr_text();
  EXPECT_EQ(read_all(out), kPrevious);
  EXPECT_EQ(list_dir(dir.path), std::vector<std::string>{"scene.vdag"});
}

INSTANTIATE_TEST_SUITE_P(Signals, Interrupt, ::testing::Values(SIGINT, SIGTERM),
                         [](const auto& info) {
                           return info.param == SIGINT ? "SIGINT" : "SIGTERM";
                         });

// In the child: files may not grow past 4 KiB (ulimit -f). The CLI ignores SIGXFSZ, so a write
// past the limit fails with EFBIG, as a full disk fails it with ENOSPC.
void small_file_limit() {
  rlimit lim{4096, 4096};
  ::setrlimit(RLIMIT_FSIZE, &lim);
}

TEST(DiskFull, VdagWriteFailsCleanly) {
  test::TempDir dir, logs;
  const auto out = dir / "scene.vdag";
  test::write_all(out, kPrevious);
  std::string err;
  const int code = test::run_cli_child({"demo", "-q", "--resolution", "64", "-o", out.string()},
                                       logs.path, &err, small_file_limit);
  EXPECT_EQ(code, 1) << err;
  EXPECT_NE(err.find(out.string()), std::string::npos) << err;
  EXPECT_NE(err.find("[io]"), std::string::npos) << err;
  EXPECT_EQ(read_all(out), kPrevious);
  EXPECT_EQ(list_dir(dir.path), std::vector<std::string>{"scene.vdag"});
}

TEST(DiskFull, StreamedExportFailsCleanly) {
  test::TempDir dir, logs;
  const auto vdag = dir / "scene.vdag";
  ASSERT_EQ(
      test::run_cli_child({"demo", "-q", "--resolution", "64", "-o", vdag.string()}, logs.path), 0);
  const auto ply = dir / "scene.ply";
  test::write_all(ply, kPrevious);
  const auto before = list_dir(dir.path);
  std::string err;
  const int code = test::run_cli_child({"export", "-q", vdag.string(), "-o", ply.string()},
                                       logs.path, &err, small_file_limit);
  EXPECT_EQ(code, 1) << err;
  EXPECT_NE(err.find(ply.string()), std::string::npos) << err;
  EXPECT_EQ(read_all(ply), kPrevious);
  EXPECT_EQ(list_dir(dir.path), before);
}

// A folder where even root cannot create files (sysfs, procfs), or "" when there is none.
std::filesystem::path read_only_folder() {
  for (const char* cand : {"/sys", "/proc", "/sys/kernel"}) {
    const std::string probe = std::string(cand) + "/voxdag-probe";
    const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd < 0) return cand;
    ::close(fd);
    ::unlink(probe.c_str());
  }
  return {};
}

TEST(ReadOnlyTarget, BuildAndExportFailWithAClearError) {
  const auto ro = read_only_folder();
  if (ro.empty()) GTEST_SKIP() << "no read-only folder found";
  test::TempDir dir, logs;
  std::string err;
  const auto target = ro / "scene.vdag";
  EXPECT_EQ(test::run_cli_child({"demo", "-q", "--resolution", "16", "-o", target.string()},
                                logs.path, &err),
            1)
      << err;
  EXPECT_NE(err.find(target.string()), std::string::npos) << err;
  EXPECT_NE(err.find("[io]"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(target));

  const auto vdag = dir / "scene.vdag";
  ASSERT_EQ(
      test::run_cli_child({"demo", "-q", "--resolution", "16", "-o", vdag.string()}, logs.path), 0);
  const auto ply = ro / "scene.ply";
  EXPECT_EQ(
      test::run_cli_child({"export", "-q", vdag.string(), "-o", ply.string()}, logs.path, &err), 1)
      << err;
  EXPECT_NE(err.find(ply.string()), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(ply));
}

}  // namespace
}  // namespace voxdag
