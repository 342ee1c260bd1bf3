// The README's C++ blocks (compiled by tests/docs/tests.cmake) run in a folder holding the files
// they name: model.vox, a small MagicaVoxel model written here.
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include <fmt/format.h>

#include <gtest/gtest.h>

#include "test_util.hpp"
#include "voxdag/scene.hpp"

namespace {

std::vector<std::string> snippets() {
  std::vector<std::string> out;
  std::stringstream list(VOXDAG_README_SNIPPETS);
  for (std::string s; std::getline(list, s, ',');) out.push_back(s);
  return out;
}

TEST(ReadmeSnippets, CompileAndRunOnAModel) {
  const auto all = snippets();
  ASSERT_FALSE(all.empty());
  for (const std::string& exe : all) {
    voxdag::test::TempDir dir;
    voxdag::VoxelSet v;
    v.levels = 6;
    for (std::uint32_t i = 0; i < 48; ++i) v.add(i, 40 - i % 7, 7 + i % 3, {200, 20, 20});
    v.add(12, 40, 7, {1, 2, 3});
    ASSERT_TRUE(v.normalize(voxdag::DuplicateRule::kLast));
    ASSERT_TRUE(voxdag::export_vox(v, dir / "model.vox"));
    const int rc = std::system(fmt::format("cd '{}' && '{}'", dir.path.string(), exe).c_str());
    EXPECT_EQ(rc, 0) << exe;
    EXPECT_TRUE(std::filesystem::exists(dir / "model.vdag")) << exe;
  }
}

}  // namespace
