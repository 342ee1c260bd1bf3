// The rejection corpus: every file under tests/data/import/reject/ (made by
// tests/data/import/make_reject.py) must fail with the code, message and offset its manifest says.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>
#include <nlohmann/json.hpp>

#include "import/vox_writer.hpp"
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

// Small valid files of each format: kind 0 .vox (scene graph), 1 binary PLY, 2 binvox.
test::Bytes base_file(int kind) {
  using namespace std::string_literals;
  if (kind == 0) {
    test::VoxModel m;
    m.size[0] = 3, m.size[1] = 2, m.size[2] = 2;
    m.voxels = {{0, 0, 0, 1}, {2, 1, 1, 7}};
    test::Bytes scene = test::model_chunks(m);
    test::append(scene, test::ntrn(0, 1, -1, {}));
    test::append(scene, test::ngrp(1, {2}));
    test::append(scene, test::ntrn(2, 3, 0, {{"_r", "17"}, {"_t", "1 2 3"}}));
    test::append(scene, test::nshp(3, 0));
    test::append(scene, test::layr(0, false));
    return test::vox_file(scene, 200);
  }
  const std::string text =
      kind == 1
          ? "ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uchar int i\n"
            "element vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
            "\x02\x01\0\0\0\x02\0\0\0"
            "\0\0\0\0\0\0\x80\x3f\0\0\0\x40\x10\x20\x30"
            "\0\0\x80\x3f\0\0\0\0\0\0\0\0\x40\x50\x60"s
          : "#binvox 1\ndim 4 4 4\ndata\n\x01\x05\x00\x3b"s;
  return test::Bytes(text.begin(), text.end());
}

Result<VoxelSet> parse_kind(int kind, const test::Bytes& b, const ImportSettings& s) {
  if (kind == 0) return parse_vox(b, "m", s);
  if (kind == 1) return parse_ply(b, "m", s);
  return parse_binvox(b, "m", s);
}

TEST(RejectProperty, BaseFilesAreValid) {
  const std::size_t voxels[3] = {2, 2, 5};
  for (int kind = 0; kind < 3; ++kind) {
    auto r = parse_kind(kind, base_file(kind), {});
    ASSERT_TRUE(r) << r.error().to_string();
    EXPECT_EQ(r->size(), voxels[kind]);
  }
}

// Random byte edits of valid files are read or rejected with a one-line message, never a crash
// (run under VOXDAG_SANITIZE=ON to catch out-of-bounds reads).
RC_GTEST_PROP(RejectProperty, MutatedFilesNeverCrash, ()) {
  const int kind = *rc::gen::inRange(0, 3);
  test::Bytes b = base_file(kind);
  const int edits = *rc::gen::inRange(1, 6);
  for (int i = 0; i < edits; ++i) {
    const auto at = *rc::gen::inRange<std::size_t>(0, b.size());
    b[at] = *rc::gen::arbitrary<std::uint8_t>();
  }
  if (*rc::gen::arbitrary<bool>()) b.resize(*rc::gen::inRange<std::size_t>(0, b.size() + 1));
  ImportSettings s;
  s.max_voxels = 1 << 20;
  auto r = parse_kind(kind, b, s);
  if (r) {
    RC_ASSERT(r->is_normalized());
  } else {
    RC_ASSERT(!r.error().message.empty());
    RC_ASSERT(r.error().message.find('\n') == std::string::npos);
    RC_ASSERT(r.error().file == "m");
  }
}

}  // namespace
}  // namespace voxdag
