// Tests of the binvox reader and of import_file's dispatch.
#include <fstream>
#include <set>

#include <gtest/gtest.h>

#include "import/vox_writer.hpp"
#include "test_util.hpp"
#include "voxdag/import.hpp"

namespace voxdag {
namespace {

using test::Bytes;

Bytes binvox(std::string_view header, std::initializer_list<std::uint8_t> runs) {
  Bytes b(header.begin(), header.end());
  b.insert(b.end(), runs);
  return b;
}

TEST(Binvox, RunsFollowTheXZYOrder) {
  // index = x * 16 + z * 4 + y: 5 -> (x 0, z 1, y 1), 6 -> (0, 1, 2), 48..63 -> the x = 3 slab.
  const Bytes b =
      binvox("#binvox 1\ndim 4 4 4\ntranslate 0 0 0\nscale 1\ndata\n", {0, 5, 1, 2, 0, 41, 1, 16});
  ImportSettings s;
  s.default_color = {9, 8, 7};
  auto r = parse_binvox(b, "t.binvox", s);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->levels, 2u);
  test::VoxelMap expect{{{0, 1, 1}, Rgb8{9, 8, 7}}, {{0, 2, 1}, Rgb8{9, 8, 7}}};
  for (std::uint32_t y = 0; y < 4; ++y)
    for (std::uint32_t z = 0; z < 4; ++z) expect[{3, y, z}] = Rgb8{9, 8, 7};
  EXPECT_EQ(test::to_map(*r), expect);
  s.resolution = 16;
  auto padded = parse_binvox(b, "t.binvox", s);
  ASSERT_TRUE(padded);
  EXPECT_EQ(padded->levels, 4u);
  EXPECT_EQ(padded->size(), 18u);
}

TEST(Binvox, Rejections) {
  auto code = [](const Bytes& b) { return parse_binvox(b, "t.binvox", {}).error().code; };
  EXPECT_EQ(code(binvox("#binvax 1\ndim 1 1 1\ndata\n", {1, 1})), ErrorCode::kBadMagic);
  EXPECT_EQ(code(binvox("#binvox 2\ndim 1 1 1\ndata\n", {1, 1})), ErrorCode::kUnsupported);
  EXPECT_EQ(code(binvox("#binvox 1\ndim 2 2 4\ndata\n", {1, 16})), ErrorCode::kUnsupported);
  EXPECT_EQ(code(binvox("#binvox 1\ndim 2097152 2097152 2097152\ndata\n", {})),
            ErrorCode::kTooLarge);
  EXPECT_EQ(code(binvox("#binvox 1\ndim 2 2 2\ndata\n", {1, 7})), ErrorCode::kTruncated);
  EXPECT_EQ(code(binvox("#binvox 1\ndim 2 2 2\ndata\n", {1, 7, 0, 2})), ErrorCode::kCorrupt);
  EXPECT_EQ(code(binvox("#binvox 1\ndim 2 2 2\ndata\n", {1, 8, 0, 1})), ErrorCode::kCorrupt);
  EXPECT_EQ(code(binvox("#binvox 1\ndim 2 2 2\ndata\n", {1, 0, 1, 8})), ErrorCode::kCorrupt);
  EXPECT_EQ(code(binvox("#binvox 1\ndim 2 2 2\ndata\n", {2, 8})), ErrorCode::kCorrupt);
  EXPECT_EQ(code(binvox("#binvox 1\ndim 2 2 2\n", {})), ErrorCode::kTruncated);
  EXPECT_EQ(code(binvox("#binvox 1\nscale 1\ndata\n", {1, 8})), ErrorCode::kCorrupt);
  EXPECT_EQ(code(binvox("#binvox 1\ndim 2 2 2\ncolor 1\ndata\n", {1, 8})), ErrorCode::kCorrupt);
  // The zero run is reported at the count byte.
  auto zero = parse_binvox(binvox("#binvox 1\ndim 2 2 2\ndata\n", {1, 4, 1, 0}), "t.binvox", {});
  ASSERT_FALSE(zero);
  EXPECT_EQ(zero.error().offset, 25 + 3);
  // A huge grid of empty runs holds nothing to allocate; the voxel limit bounds filled runs.
  ImportSettings small;
  small.max_voxels = 10;
  EXPECT_EQ(parse_binvox(binvox("#binvox 1\ndim 4 4 4\ndata\n", {1, 64}), "t", small).error().code,
            ErrorCode::kTooLarge);
}

TEST(BinvoxShared, ChairMatchesAReferenceDecode) {
  VOXDAG_REQUIRE_SHARED_DATA();
  const auto path = test::shared_data() / "mesh" / "small" / "chair_model.binvox";
  std::ifstream in(path, std::ios::binary);
  const Bytes bytes((std::istreambuf_iterator<char>(in)), {});
  const std::string_view all(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  std::size_t p = all.find("data\n") + 5;
  std::set<std::array<std::uint32_t, 3>> cells;
  std::uint32_t index = 0;
  for (; p + 1 < bytes.size(); p += 2) {
    for (std::uint32_t k = 0; k < bytes[p + 1]; ++k, ++index) {
      if (bytes[p]) cells.insert({index / 1024, index % 32, (index / 32) % 32});
    }
  }
  ASSERT_EQ(index, 32u * 32u * 32u);
  auto r = import_file(path, {});
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->levels, 5u);
  ASSERT_EQ(r->size(), cells.size());
  std::set<std::array<std::uint32_t, 3>> got;
  for (auto c : r->codes) {
    const Coord3 q = morton_decode3(c);
    got.insert({q.x, q.y, q.z});
  }
  EXPECT_EQ(got, cells);
  EXPECT_GT(cells.size(), 100u);
}

TEST(ImportFile, DispatchesByExtensionCaseInsensitively) {
  test::TempDir dir;
  const Bytes b = binvox("#binvox 1\ndim 2 2 2\ndata\n", {1, 1, 0, 7});
  {
    std::ofstream out(dir / "Chair.BinVox", std::ios::binary);
    out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    std::ofstream bad(dir / "broken.PLY", std::ios::binary);
    bad << "ply\nformat ascii 1.0\nelement vertex 1\nend_header\n";
    std::ofstream txt(dir / "notes.txt");
    txt << "hello";
  }
  auto r = import_file(dir / "Chair.BinVox", {});
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->size(), 1u);
  auto bad = import_file(dir / "broken.PLY", {});
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ErrorCode::kCorrupt);
  EXPECT_EQ(bad.error().file, (dir / "broken.PLY").string());
  EXPECT_EQ(bad.error().to_string().rfind((dir / "broken.PLY").string(), 0), 0u);
  auto txt = import_file(dir / "notes.txt", {});
  EXPECT_EQ(txt.error().code, ErrorCode::kUnsupported);
  EXPECT_EQ(txt.error().file, (dir / "notes.txt").string());
  auto missing = import_file(dir / "absent.vox", {});
  EXPECT_EQ(missing.error().code, ErrorCode::kIo);
  EXPECT_NE(missing.error().file.find("absent.vox"), std::string::npos);
}

}  // namespace
}  // namespace voxdag
