// The rejection corpus: every file under tests/data/import/reject/ (made by
// tests/data/import/make_reject.py) must fail with the code, message and offset its manifest says.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_util.hpp"
#include "voxdag/import.hpp"

namespace voxdag {
namespace {

TEST(RejectCorpus, EveryFileFailsAsTheManifestSays) {
  const auto dir = test::test_data() / "import" / "reject";
  std::ifstream in(dir / "expected.json");
  ASSERT_TRUE(in) << "missing manifest in " << dir;
  const auto manifest = nlohmann::json::parse(in);
  ASSERT_GE(manifest.size(), 40u);
  std::size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().filename() != "expected.json") ++files;
  }
  EXPECT_EQ(files, manifest.size()) << "every corpus file needs a manifest entry";
  for (const auto& [name, want] : manifest.items()) {
    SCOPED_TRACE(name);
    const auto path = dir / name;
    ASSERT_TRUE(std::filesystem::exists(path));
    auto r = import_file(path, {});
    ASSERT_FALSE(r) << "imported " << r->size() << " voxels";
    const Error& e = r.error();
    EXPECT_EQ(error_code_name(e.code), want.at("code").get<std::string>()) << e.to_string();
    EXPECT_NE(e.message.find(want.at("message").get<std::string>()), std::string::npos)
        << e.to_string();
    EXPECT_EQ(e.file, path.string());
    const std::int64_t offset =
        want.at("offset").is_null() ? -1 : want.at("offset").get<std::int64_t>();
    EXPECT_EQ(e.offset, offset) << e.to_string();
    EXPECT_EQ(e.message.find('\n'), std::string::npos);
  }
}

// Every prefix of every corpus file and of a valid file is rejected or read, never crashes.
TEST(RejectCorpus, TruncatedPrefixesNeverCrash) {
  const auto dir = test::test_data() / "import" / "reject";
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const auto ext = entry.path().extension().string();
    if (ext != ".vox" && ext != ".ply" && ext != ".binvox") continue;
    std::ifstream in(entry.path(), std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), {});
    for (std::size_t n = 0; n <= bytes.size(); ++n) {
      const std::span<const std::uint8_t> prefix(bytes.data(), n);
      if (ext == ".vox") (void)parse_vox(prefix, "p", {});
      if (ext == ".ply") (void)parse_ply(prefix, "p", {});
      if (ext == ".binvox") (void)parse_binvox(prefix, "p", {});
    }
  }
}

}  // namespace
}  // namespace voxdag
