// Shared helpers for the test suite: paths to test data and the shared models.
#pragma once

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace voxdag::test {

inline std::filesystem::path test_data() {
  return VOXDAG_TEST_DATA;
}
inline std::filesystem::path shared_data() {
  return VOXDAG_SHARED_DATA;
}

// A fresh empty folder under the system temp dir, removed by the destructor.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "voxdag-test-XXXXXX").string();
    path = mkdtemp(tmpl.data());
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::filesystem::path operator/(const std::string& name) const { return path / name; }
};

}  // namespace voxdag::test

// Skips the current test when ../shared/data is absent.
#define VOXDAG_REQUIRE_SHARED_DATA()                                       \
  do {                                                                     \
    if (!std::filesystem::exists(::voxdag::test::shared_data()))           \
      GTEST_SKIP() << "shared data folder absent: " << VOXDAG_SHARED_DATA; \
  } while (0)
