// Tests of the PLY point-cloud reader.
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "import/vox_writer.hpp"
#include "test_util.hpp"
#include "voxdag/import.hpp"

namespace voxdag {
namespace {

using test::Bytes;

Bytes text(std::string_view s) {
  return Bytes(s.begin(), s.end());
}

Result<VoxelSet> parse(std::string_view s, const ImportSettings& settings = {}) {
  return parse_ply(text(s), "test.ply", settings);
}

template <class T>
void put(Bytes& b, T v, bool big_endian) {
  std::uint8_t raw[sizeof(T)];
  std::memcpy(raw, &v, sizeof(T));
  if (big_endian) std::reverse(raw, raw + sizeof(T));
  b.insert(b.end(), raw, raw + sizeof(T));
}

const char* kAsciiCloud =
    "ply\n"
    "format ascii 1.0\n"
    "comment made by hand\n"
    "obj_info nothing\n"
    "element vertex 4\n"
    "property float x\n"
    "property float y\n"
    "property float z\n"
    "property uchar red\n"
    "property uchar green\n"
    "property uchar blue\n"
    "element face 1\n"
    "property list uchar int vertex_indices\n"
    "end_header\n"
    "0 0 0 255 0 0\n"
    "1 0.5 0 0 255 0\n"
    "0.25 1 0.999 0 0 255\n"
    "-0 0.125 0.5 10 20 30\n"
    "3 0 1 2\n";

TEST(Ply, AsciiFloatCloudMapsTheBoundingCube) {
  ImportSettings s;
  s.resolution = 8;
  auto r = parse(kAsciiCloud, s);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->levels, 3u);
  // Extent 1 on every axis: cell = min(7, floor(p * 8)).
  const test::VoxelMap expect{{{0, 0, 0}, Rgb8{255, 0, 0}},
                              {{7, 4, 0}, Rgb8{0, 255, 0}},
                              {{2, 7, 7}, Rgb8{0, 0, 255}},
                              {{0, 1, 4}, Rgb8{10, 20, 30}}};
  EXPECT_EQ(test::to_map(*r), expect);
  auto d = parse(kAsciiCloud);  // default resolution 1024
  ASSERT_TRUE(d);
  EXPECT_EQ(d->levels, 10u);
  // The (0.25, 1, 0.999) point has the largest code: z = floor(0.999 * 1024).
  EXPECT_EQ(morton_decode3(d->codes.back()), (Coord3{256, 1023, 1022}));
}

// The same cloud in both binary byte orders, with a face element before the vertices whose
// lists must be skipped by their counts, and colors as float, ushort and uchar.
Bytes binary_cloud(bool big_endian) {
  std::string header = std::string("ply\nformat ") +
                       (big_endian ? "binary_big_endian" : "binary_little_endian") +
                       " 1.0\n"
                       "element face 2\n"
                       "property list uchar int vertex_indices\n"
                       "property uchar flags\n"
                       "element vertex 3\n"
                       "property double x\n"
                       "property float y\n"
                       "property short z\n"
                       "property float diffuse_red\n"
                       "property ushort diffuse_green\n"
                       "property uchar diffuse_blue\n"
                       "property list ushort float extra\n"
                       "end_header\n";
  Bytes b = text(header);
  // faces: [3: 0 1 2] flags 7, [0] flags 1
  b.push_back(3);
  for (int i : {0, 1, 2}) put<std::int32_t>(b, i, big_endian);
  b.push_back(7);
  b.push_back(0);
  b.push_back(1);
  const double xs[3] = {0.0, 2.0, 1.0};
  const float ys[3] = {0.0f, 1.0f, 2.0f};
  const std::int16_t zs[3] = {0, 2, 1};
  for (int i = 0; i < 3; ++i) {
    put<double>(b, xs[i], big_endian);
    put<float>(b, ys[i], big_endian);
    put<std::int16_t>(b, zs[i], big_endian);
    put<float>(b, i == 0 ? 1.0f : 0.5f, big_endian);
    put<std::uint16_t>(b, i == 1 ? 65535 : 0, big_endian);
    b.push_back(static_cast<std::uint8_t>(40 * i));
    put<std::uint16_t>(b, static_cast<std::uint16_t>(i), big_endian);  // i floats follow
    for (int k = 0; k < i; ++k) put<float>(b, 9.0f, big_endian);
  }
  return b;
}

TEST(Ply, BinaryLittleAndBigEndianAgree) {
  ImportSettings s;
  s.resolution = 4;
  auto le = parse_ply(binary_cloud(false), "le.ply", s);
  auto be = parse_ply(binary_cloud(true), "be.ply", s);
  ASSERT_TRUE(le) << le.error().to_string();
  ASSERT_TRUE(be) << be.error().to_string();
  EXPECT_EQ(le->codes, be->codes);
  EXPECT_EQ(le->colors, be->colors);
  // Extent 2: cell = min(3, floor(p / 2 * 4)).
  const test::VoxelMap expect{
      {{0, 0, 0}, Rgb8{255, 0, 0}}, {{3, 2, 3}, Rgb8{128, 255, 40}}, {{2, 3, 2}, Rgb8{128, 0, 80}}};
  EXPECT_EQ(test::to_map(*le), expect);
}

TEST(Ply, IntegerCoordinatesKeepTheirGrid) {
  const char* src =
      "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty int x\r\nproperty int y\r\n"
      "property int z\r\nproperty uchar r\r\nproperty uchar g\r\nproperty uchar b\r\n"
      "end_header\r\n-3 5 2 1 2 3\r\n4 5 2 4 5 6\r\n-3 6 9 7 8 9\r\n";
  auto r = parse(src);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->levels, 3u);  // extent 8 on x
  const test::VoxelMap expect{
      {{0, 0, 0}, Rgb8{1, 2, 3}}, {{7, 0, 0}, Rgb8{4, 5, 6}}, {{0, 1, 7}, Rgb8{7, 8, 9}}};
  EXPECT_EQ(test::to_map(*r), expect);
  ImportSettings s;
  s.resolution = 32;
  auto padded = parse(src, s);
  ASSERT_TRUE(padded);
  EXPECT_EQ(padded->levels, 5u);
  EXPECT_EQ(padded->codes, r->codes);
  s.resolution = 4;
  EXPECT_EQ(parse(src, s).error().code, ErrorCode::kInvalidArgument);
}

TEST(Ply, DuplicatesAreAveragedInLinearLight) {
  const char* src =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty uchar x\nproperty uchar y\n"
      "property uchar z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
      "end_header\n1 1 1 0 0 0\n1 1 1 255 255 255\n0 0 0 9 9 9\n";
  auto r = parse(src);
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ(r->colors[1], (Rgb8{188, 188, 188}));
}

TEST(Ply, NoColorsGiveTheDefaultColorAndAPointLandsInCellZero) {
  const char* src =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n0.5 0.5 0.5\n0.5 0.5 0.5\n";
  ImportSettings s;
  s.default_color = {1, 2, 3};
  auto r = parse(src, s);
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_EQ(r->size(), 1u);
  EXPECT_EQ(r->codes[0], 0u);
  EXPECT_EQ(r->colors[0], (Rgb8{1, 2, 3}));
  EXPECT_EQ(r->levels, 10u);
}

TEST(Ply, Rejections) {
  auto code = [](std::string_view src) { return parse(src).error().code; };
  EXPECT_EQ(code("plx\nformat ascii 1.0\nend_header\n"), ErrorCode::kBadMagic);
  EXPECT_EQ(code("ply\nformat binary_middle_endian 1.0\nend_header\n"), ErrorCode::kUnsupported);
  EXPECT_EQ(code("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"),
            ErrorCode::kTruncated);
  auto missing = parse(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "end_header\n1 2\n");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::kCorrupt);
  EXPECT_NE(missing.error().message.find("'z'"), std::string::npos);
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n";
  auto nan = parse(head + "1 2 3\n1 nan 3\n");
  ASSERT_FALSE(nan);
  EXPECT_EQ(nan.error().code, ErrorCode::kCorrupt);
  EXPECT_NE(nan.error().message.find("non-finite"), std::string::npos);
  EXPECT_EQ(nan.error().offset, static_cast<std::int64_t>(head.size() + 6));
  auto bad = parse(head + "1 2 3\n1 2.5.1 3\n");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("malformed number '2.5.1'"), std::string::npos);
  EXPECT_EQ(bad.error().offset, static_cast<std::int64_t>(head.size() + 8));
  EXPECT_EQ(code(head + "1 2 3\n10 20\n"), ErrorCode::kTruncated);
  // Too short for the count even at one digit per value: refused before reading.
  EXPECT_EQ(code(head + "1 2 3\n1 2\n"), ErrorCode::kTooLarge);
  // A vertex count the file cannot hold is refused before allocating.
  auto huge = parse(
      "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000000\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n");
  ASSERT_FALSE(huge);
  EXPECT_EQ(huge.error().code, ErrorCode::kTooLarge);
  // An element with no properties and a huge count costs nothing and holds nothing.
  auto empty = parse(
      "ply\nformat binary_little_endian 1.0\nelement nothing 18446744073709551615\n"
      "element vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n");
  ASSERT_TRUE(empty) << empty.error().to_string();
  EXPECT_TRUE(empty->empty());
  auto face_past_end = parse(
      "ply\nformat binary_little_endian 1.0\nelement face 1000\nproperty int a\n"
      "element vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n");
  EXPECT_EQ(face_past_end.error().code, ErrorCode::kTruncated);
}

// Slow reference for the shared meshes: their vertices are float x, y, z then uchar r, g, b, a
// (16 bytes, little endian); map them with the documented rule and average duplicates.
void check_shared_mesh(const std::string& file, std::size_t vertices) {
  const auto path = test::shared_data() / "mesh" / "small" / file;
  std::ifstream in(path, std::ios::binary);
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), {});
  const std::string_view all(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  const std::size_t data = all.find("end_header\n") + 11;
  std::vector<std::array<float, 3>> p(vertices);
  std::vector<Rgb8> c(vertices);
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (std::size_t i = 0; i < vertices; ++i) {
    std::memcpy(p[i].data(), bytes.data() + data + 16 * i, 12);
    c[i] = {bytes[data + 16 * i + 12], bytes[data + 16 * i + 13], bytes[data + 16 * i + 14]};
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[i][k]), hi[k] = std::max(hi[k], p[i][k]);
  }
  double extent = 0;
  for (int k = 0; k < 3; ++k) extent = std::max<double>(extent, double(hi[k]) - lo[k]);
  std::map<std::tuple<std::uint32_t, std::uint32_t, std::uint32_t>, LinearAccumulator> cells;
  for (std::size_t i = 0; i < vertices; ++i) {
    std::uint32_t q[3];
    for (int k = 0; k < 3; ++k) {
      q[k] = static_cast<std::uint32_t>(
          std::min(1023.0, std::floor((double(p[i][k]) - lo[k]) / extent * 1024)));
    }
    cells[{q[0], q[1], q[2]}].add(c[i]);
  }
  test::VoxelMap expect;
  for (const auto& [k, acc] : cells) expect[k] = acc.mean();
  auto r = import_file(path, {});
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->levels, 10u);
  EXPECT_EQ(test::to_map(*r), expect) << file;
  EXPECT_GT(r->size(), vertices / 2) << file;
}

TEST(PlyShared, FuzeAndCycloidalVerticesImportAsPoints) {
  VOXDAG_REQUIRE_SHARED_DATA();
  check_shared_mesh("fuze.ply", 502);
  check_shared_mesh("cycloidal.ply", 21384);
}

}  // namespace
}  // namespace voxdag
