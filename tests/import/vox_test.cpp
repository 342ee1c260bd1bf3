// Tests of the MagicaVoxel .vox reader on hand-built buffers, the shared .vox corpus and random
// models written with the test writer.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <unordered_map>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "core/bytes.hpp"
#include "import/import_util.hpp"
#include "import/vox_default_palette.hpp"
#include "import/vox_writer.hpp"
#include "test_util.hpp"
#include "voxdag/import.hpp"

namespace voxdag {
namespace {

using test::append;
using test::Bytes;
using test::VoxModel;

Result<VoxelSet> parse(const Bytes& b, const ImportSettings& s = {}) {
  return parse_vox(b, "test.vox", s);
}

std::array<Rgb8, 256> gray_palette() {
  std::array<Rgb8, 256> p{};
  for (int i = 0; i < 256; ++i) {
    p[static_cast<std::size_t>(i)] = Rgb8{static_cast<std::uint8_t>(i), 7, 9};
  }
  return p;
}

TEST(VoxDefaultPalette, MatchesTheDocumentedStructure) {
  const auto& p = detail::kVoxDefaultPalette;
  const std::uint8_t cube[6] = {0xff, 0xcc, 0x99, 0x66, 0x33, 0x00};
  std::size_t i = 1;
  for (auto r : cube)
    for (auto g : cube)
      for (auto b : cube) {
        if (r == 0 && g == 0 && b == 0) continue;
        EXPECT_EQ(p[i], (Rgb8{r, g, b})) << "index " << i;
        ++i;
      }
  ASSERT_EQ(i, 216u);
  const std::uint8_t ramp[10] = {0xee, 0xdd, 0xbb, 0xaa, 0x88, 0x77, 0x55, 0x44, 0x22, 0x11};
  for (int channel = 0; channel < 4; ++channel) {
    for (auto v : ramp) {
      Rgb8 c{0, 0, 0};
      if (channel == 0 || channel == 3) c.r = v;
      if (channel == 1 || channel == 3) c.g = v;
      if (channel == 2 || channel == 3) c.b = v;
      EXPECT_EQ(p[i], c) << "index " << i;
      ++i;
    }
  }
  EXPECT_EQ(i, 256u);
}

TEST(Vox, SingleModelWithDefaultPalette) {
  VoxModel m;
  m.size[0] = 3, m.size[1] = 2, m.size[2] = 5;
  m.voxels = {{0, 0, 0, 1}, {2, 1, 4, 2}, {1, 0, 3, 216}};
  auto r = parse(test::vox_file(test::model_chunks(m)));
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->levels, 3u);  // extent 5 -> 8
  EXPECT_TRUE(r->is_normalized());
  const test::VoxelMap expect{{{0, 0, 0}, Rgb8{255, 255, 255}},
                              {{2, 1, 4}, Rgb8{255, 255, 204}},
                              {{1, 0, 3}, Rgb8{0xee, 0, 0}}};
  EXPECT_EQ(test::to_map(*r), expect);
}

TEST(Vox, RgbaEntryIIsColorIndexIPlusOne) {
  VoxModel m;
  m.voxels = {{0, 0, 0, 5}};
  Bytes body = test::model_chunks(m);
  Bytes rgba;
  for (int i = 0; i < 256; ++i) {
    rgba.insert(rgba.end(), {static_cast<std::uint8_t>(i), 1, 2, 255});
  }
  append(body, test::chunk("RGBA", rgba));
  auto r = parse(test::vox_file(body));
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_EQ(r->size(), 1u);
  EXPECT_EQ(r->colors[0], (Rgb8{4, 1, 2}));
  EXPECT_EQ(r->levels, kMinLevels);
}

TEST(Vox, SeveralModelsAtTheOriginLaterWins) {
  VoxModel a, b;
  a.size[0] = 4, a.size[1] = 4, a.size[2] = 4;
  a.voxels = {{0, 0, 0, 1}, {3, 3, 3, 1}};
  b.size[0] = 9, b.size[1] = 1, b.size[2] = 1;
  b.voxels = {{0, 0, 0, 2}, {8, 0, 0, 3}};
  Bytes body = test::model_chunks(a);
  append(body, test::model_chunks(b));
  append(body, test::rgba_chunk(gray_palette()));
  auto r = parse(test::vox_file(body));
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->levels, 4u);  // extent 9
  const test::VoxelMap expect{
      {{0, 0, 0}, Rgb8{2, 7, 9}}, {{3, 3, 3}, Rgb8{1, 7, 9}}, {{8, 0, 0}, Rgb8{3, 7, 9}}};
  EXPECT_EQ(test::to_map(*r), expect);
}

// Scene: root nTRN 0 -> nGRP 1 -> {nTRN 2 -> nSHP 3 (model 0), nTRN 4 -> nSHP 5 (model 1)}.
Bytes two_shape_scene(const test::Dict& f0, const test::Dict& f1, int layer0 = 0, int layer1 = 0,
                      const test::Dict& attrs1 = {}) {
  Bytes b;
  append(b, test::ntrn(0, 1, -1, {}));
  append(b, test::ngrp(1, {2, 4}));
  append(b, test::ntrn(2, 3, layer0, f0));
  append(b, test::nshp(3, 0));
  append(b, test::ntrn(4, 5, layer1, f1, attrs1));
  append(b, test::nshp(5, 1));
  return b;
}

TEST(Vox, SceneGraphTranslationCentersModels) {
  VoxModel a, b;
  a.size[0] = 2, a.size[1] = 2, a.size[2] = 2;
  a.voxels = {{0, 0, 0, 1}};
  b.size[0] = 3, b.size[1] = 3, b.size[2] = 3;
  b.voxels = {{2, 2, 2, 2}};
  Bytes body = test::model_chunks(a);
  append(body, test::model_chunks(b));
  append(body, two_shape_scene({{"_t", "5 0 0"}}, {}));
  append(body, test::rgba_chunk(gray_palette()));
  auto r = parse(test::vox_file(body));
  ASSERT_TRUE(r) << r.error().to_string();
  // a: (0,0,0) - (1,1,1) + (5,0,0) = (4,-1,-1); b: (2,2,2) - (1,1,1) = (1,1,1).
  // Boxes: a spans x 4..5, y,z -1..0; b spans -1..1. Min corner (-1,-1,-1), extent 7.
  EXPECT_EQ(r->levels, 3u);
  const test::VoxelMap expect{{{5, 0, 0}, Rgb8{1, 7, 9}}, {{2, 2, 2}, Rgb8{2, 7, 9}}};
  EXPECT_EQ(test::to_map(*r), expect);
}

// MagicaVoxel turns a model about the grid vertex floor(size / 2): an even-sized model turned by
// half a turn (_r = 52: rows -x, -y, +z) keeps its footprint. (T + R * (v - floor(size / 2))
// would shift it by one cell along x and y.)
TEST(Vox, HalfTurnOfAnEvenModelKeepsItsFootprint) {
  VoxModel m;
  m.size[0] = 2, m.size[1] = 2;
  m.voxels = {{0, 0, 0, 1}, {1, 0, 0, 2}};
  Bytes body = test::model_chunks(m);
  append(body, test::ntrn(0, 1, -1, {}));
  append(body, test::ngrp(1, {2, 4}));
  append(body, test::ntrn(2, 3, 0, {{"_t", "0 0 0"}}));
  append(body, test::nshp(3, 0));
  append(body, test::ntrn(4, 5, 0, {{"_r", "52"}, {"_t", "0 0 1"}}));
  append(body, test::nshp(5, 0));
  append(body, test::rgba_chunk(gray_palette()));
  auto r = parse(test::vox_file(body));
  ASSERT_TRUE(r) << r.error().to_string();
  // Bottom layer unturned; top layer: the same 2x2 footprint, voxels in the opposite corner.
  const test::VoxelMap expect{{{0, 0, 0}, Rgb8{1, 7, 9}},
                              {{1, 0, 0}, Rgb8{2, 7, 9}},
                              {{1, 1, 1}, Rgb8{1, 7, 9}},
                              {{0, 1, 1}, Rgb8{2, 7, 9}}};
  EXPECT_EQ(test::to_map(*r), expect);
}

TEST(Vox, RotationByte17TurnsXIntoY) {
  // _r = 17: row 0 = (0, -1, 0), row 1 = (1, 0, 0), row 2 = (0, 0, 1): (x, y, z) -> (-y, x, z).
  VoxModel m;
  m.size[0] = 3, m.size[1] = 1, m.size[2] = 1;
  m.voxels = {{0, 0, 0, 1}, {1, 0, 0, 2}, {2, 0, 0, 3}};
  Bytes body = test::model_chunks(m);
  append(body, test::ntrn(0, 1, 0, {{"_r", "17"}}));
  append(body, test::nshp(1, 0));
  append(body, test::rgba_chunk(gray_palette()));
  auto r = parse(test::vox_file(body));
  ASSERT_TRUE(r) << r.error().to_string();
  // Centered x in -1..1 lands on y in -1..1.
  const test::VoxelMap expect{
      {{0, 0, 0}, Rgb8{1, 7, 9}}, {{0, 1, 0}, Rgb8{2, 7, 9}}, {{0, 2, 0}, Rgb8{3, 7, 9}}};
  EXPECT_EQ(test::to_map(*r), expect);
}

TEST(Vox, EveryRotationKindMatchesTheReference) {
  VoxModel m;  // an asymmetric shape: no rotation maps it onto itself
  m.size[0] = 3, m.size[1] = 4, m.size[2] = 5;
  m.voxels = {{0, 0, 0, 1}, {1, 0, 0, 2}, {2, 0, 0, 3}, {0, 1, 0, 4},
              {0, 2, 0, 5}, {0, 0, 1, 6}, {2, 3, 4, 7}, {1, 2, 3, 8}};
  const auto palette = gray_palette();
  std::set<std::vector<std::uint64_t>> distinct;  // codes, then packed colors
  for (int rot : test::all_rotation_bytes()) {
    Bytes body = test::model_chunks(m);
    append(body, test::ntrn(0, 1, 0, {{"_r", std::to_string(rot)}, {"_t", "3 -2 7"}}));
    append(body, test::nshp(1, 0));
    append(body, test::rgba_chunk(palette));
    auto r = parse(test::vox_file(body, 200));
    ASSERT_TRUE(r) << "rotation " << rot << ": " << r.error().to_string();
    const auto expect = test::ref_scene({m}, {{0, rot, {3, -2, 7}, true}}, palette);
    EXPECT_EQ(test::to_map(*r), expect) << "rotation " << rot;
    EXPECT_EQ(r->size(), m.voxels.size());
    std::vector<std::uint64_t> key = r->codes;
    for (const Rgb8& c : r->colors) key.push_back(c.r << 16 | c.g << 8 | c.b);
    distinct.insert(key);
  }
  EXPECT_EQ(distinct.size(), 48u);
}

TEST(Vox, NestedTransformsCompose) {
  VoxModel m;
  m.voxels = {{0, 0, 0, 1}};
  Bytes body = test::model_chunks(m);
  // 0 -> grp 1 -> {trn 2 (rot 17, t 10 0 0) -> grp 3 -> trn 4 (t 1 0 0) -> shp 5, trn 6 -> shp 7}
  append(body, test::ntrn(0, 1, -1, {}));
  append(body, test::ngrp(1, {2, 6}));
  append(body, test::ntrn(2, 3, -1, {{"_r", "17"}, {"_t", "10 0 0"}}));
  append(body, test::ngrp(3, {4}));
  append(body, test::ntrn(4, 5, 0, {{"_t", "1 0 0"}}));
  append(body, test::nshp(5, 0));
  append(body, test::ntrn(6, 7, 0, {}));
  append(body, test::nshp(7, 0));
  auto r = parse(test::vox_file(body));
  ASSERT_TRUE(r) << r.error().to_string();
  // Inner voxel: T = R * (1, 0, 0) + (10, 0, 0) = (10, 1, 0), and the cell turns about its
  // center: floor(R * (1/2, 1/2, 1/2)) = (-1, 0, 0), so it lands at (9, 1, 0); outer at (0, 0, 0).
  const test::VoxelMap expect{{{0, 0, 0}, Rgb8{255, 255, 255}}, {{9, 1, 0}, Rgb8{255, 255, 255}}};
  EXPECT_EQ(test::to_map(*r), expect);
  EXPECT_EQ(r->levels, 4u);
}

TEST(Vox, HiddenLayerAndHiddenTransformAreSkipped) {
  VoxModel a, b;
  a.voxels = {{0, 0, 0, 1}};
  b.size[0] = 8;
  b.voxels = {{7, 0, 0, 2}};
  for (int variant = 0; variant < 3; ++variant) {
    Bytes body = test::model_chunks(a);
    append(body, test::model_chunks(b));
    append(body, test::layr(0, false));
    append(body, test::layr(1, variant == 1));
    append(body, two_shape_scene({}, {{"_t", "20 0 0"}}, 0, 1,
                                 variant == 2 ? test::Dict{{"_hidden", "1"}} : test::Dict{}));
    auto r = parse(test::vox_file(body, 200));
    ASSERT_TRUE(r) << r.error().to_string();
    if (variant == 0) {
      EXPECT_EQ(r->size(), 2u);
      EXPECT_EQ(r->levels, 5u);  // x from 0 to 23
    } else {
      EXPECT_EQ(r->size(), 1u) << "variant " << variant;
      EXPECT_EQ(r->levels, kMinLevels);
    }
  }
}

TEST(Vox, UnknownAndIgnoredChunksAreSkippedBySize) {
  VoxModel m;
  m.size[0] = 2;
  m.voxels = {{1, 0, 0, 3}};
  Bytes body = test::chunk("PACK", {1, 0, 0, 0});
  append(body, test::chunk("ABCD", {1, 2, 3, 4, 5}, test::chunk("XYZI", {9, 9, 9})));
  Bytes size_xyzi = test::model_chunks(m);
  // An unknown chunk between SIZE (24 bytes) and XYZI.
  append(body, Bytes(size_xyzi.begin(), size_xyzi.begin() + 24));
  append(body, test::chunk("NOTE", {0, 0, 0, 0}));
  append(body, Bytes(size_xyzi.begin() + 24, size_xyzi.end()));
  append(body, test::chunk("MATL", Bytes(40, 0xee)));
  append(body, test::chunk("rOBJ", Bytes(7, 0x11)));
  append(body, test::chunk("rCAM", {}));
  append(body, test::chunk("IMAP", Bytes(256, 0)));
  auto r = parse(test::vox_file(body));
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_EQ(r->size(), 1u);
  EXPECT_EQ(morton_decode3(r->codes[0]), (Coord3{1, 0, 0}));
  EXPECT_EQ(r->colors[0], (Rgb8{255, 255, 153}));
}

TEST(Vox, Version150And200ReadAlikeOthersAreUnsupported) {
  VoxModel m;
  m.size[0] = 5;
  m.voxels = {{4, 0, 0, 9}, {0, 0, 0, 10}};
  const Bytes body = test::model_chunks(m);
  auto a = parse(test::vox_file(body, 150));
  auto b = parse(test::vox_file(body, 200));
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->codes, b->codes);
  EXPECT_EQ(a->colors, b->colors);
  auto c = parse(test::vox_file(body, 151));
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, ErrorCode::kUnsupported);
  EXPECT_EQ(c.error().offset, 4);
}

TEST(Vox, ResolutionPadsOrIsRejected) {
  VoxModel m;
  m.size[0] = 9;
  m.voxels = {{8, 0, 0, 1}};
  const Bytes file = test::vox_file(test::model_chunks(m));
  ImportSettings s;
  s.resolution = 64;
  auto r = parse(file, s);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->levels, 6u);
  s.resolution = 8;
  EXPECT_EQ(parse(file, s).error().code, ErrorCode::kInvalidArgument);
  s.resolution = 48;
  EXPECT_EQ(parse(file, s).error().code, ErrorCode::kInvalidArgument);
}

TEST(Vox, SceneGraphErrors) {
  VoxModel m;
  m.voxels = {{0, 0, 0, 1}};
  auto run = [&](const Bytes& scene) {
    Bytes body = test::model_chunks(m);
    append(body, scene);
    return parse(test::vox_file(body));
  };
  auto unknown_node = run(test::ntrn(0, 7, 0, {}));
  ASSERT_FALSE(unknown_node);
  EXPECT_EQ(unknown_node.error().code, ErrorCode::kCorrupt);
  EXPECT_NE(unknown_node.error().message.find("unknown node id 7"), std::string::npos);
  EXPECT_EQ(unknown_node.error().offset, 8 + 12 + 24 + 20);  // the nTRN chunk

  Bytes unknown_model = test::ntrn(0, 1, 0, {});
  append(unknown_model, test::nshp(1, 3));
  EXPECT_NE(run(unknown_model).error().message.find("unknown model id 3"), std::string::npos);

  Bytes cycle = test::ntrn(0, 1, 0, {});
  append(cycle, test::ngrp(1, {2}));
  append(cycle, test::ntrn(2, 1, 0, {}));
  EXPECT_NE(run(cycle).error().message.find("cycle"), std::string::npos);

  Bytes deep;
  for (int i = 0; i < 70; ++i) append(deep, test::ntrn(i, i + 1, 0, {}));
  append(deep, test::nshp(70, 0));
  EXPECT_NE(run(deep).error().message.find("deeper than 64"), std::string::npos);

  // Shared subgraphs are legal (MagicaVoxel files reuse shapes), but their expansion is bounded:
  // 40 levels of groups listing the next one twice would be 2^40 visits.
  Bytes doubling = test::ntrn(0, 1, 0, {});
  for (int i = 1; i < 40; ++i) append(doubling, test::ngrp(i, {i + 1, i + 1}));
  append(doubling, test::nshp(40, 0));
  auto blowup = run(doubling);
  ASSERT_FALSE(blowup);
  EXPECT_EQ(blowup.error().code, ErrorCode::kTooLarge);

  Bytes root_missing = test::ntrn(5, 6, 0, {});
  append(root_missing, test::nshp(6, 0));
  EXPECT_NE(run(root_missing).error().message.find("no root node 0"), std::string::npos);

  EXPECT_NE(run(test::ntrn(0, 1, 0, {{"_r", "3"}})).error().message.find("invalid rotation"),
            std::string::npos);
  EXPECT_NE(run(test::ntrn(0, 1, 0, {{"_t", "1 2"}})).error().message.find("invalid translation"),
            std::string::npos);
}

TEST(Vox, ExtentBeyondTheLargestGridIsTooLarge) {
  VoxModel m;
  m.voxels = {{0, 0, 0, 1}};
  Bytes body = test::model_chunks(m);
  append(body, test::ntrn(0, 1, -1, {}));
  append(body, test::ngrp(1, {2, 4}));
  append(body, test::ntrn(2, 3, 0, {{"_t", "-600000 0 0"}}));
  append(body, test::nshp(3, 0));
  append(body, test::ntrn(4, 5, 0, {{"_t", "600000 0 0"}}));
  append(body, test::nshp(5, 0));
  auto r = parse(test::vox_file(body));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge);
}

TEST(Vox, VoxelLimitIsEnforced) {
  VoxModel m;
  m.size[0] = 4;
  m.voxels = {{0, 0, 0, 1}, {1, 0, 0, 1}, {2, 0, 0, 1}};
  ImportSettings s;
  s.max_voxels = 2;
  auto r = parse(test::vox_file(test::model_chunks(m)), s);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge);
}

// Random models, with or without a random scene graph, read back exactly as the reference
// placement says.
RC_GTEST_PROP(VoxProperty, WrittenModelsReadBackExactly, ()) {
  const bool scene = *rc::gen::arbitrary<bool>();
  const int model_count = *rc::gen::inRange(1, 4);
  std::vector<VoxModel> models;
  Bytes body;
  for (int i = 0; i < model_count; ++i) {
    VoxModel m;
    for (int k = 0; k < 3; ++k) m.size[k] = *rc::gen::inRange(1, 13);
    const int n = *rc::gen::inRange(0, 60);
    for (int j = 0; j < n; ++j) {
      m.voxels.push_back({static_cast<std::uint8_t>(*rc::gen::inRange(0, m.size[0])),
                          static_cast<std::uint8_t>(*rc::gen::inRange(0, m.size[1])),
                          static_cast<std::uint8_t>(*rc::gen::inRange(0, m.size[2])),
                          static_cast<std::uint8_t>(*rc::gen::inRange(1, 256))});
    }
    append(body, test::model_chunks(m));
    models.push_back(m);
  }
  std::array<Rgb8, 256> palette{};
  for (auto& c : palette) {
    c = Rgb8{*rc::gen::arbitrary<std::uint8_t>(), *rc::gen::arbitrary<std::uint8_t>(),
             *rc::gen::arbitrary<std::uint8_t>()};
  }
  append(body, test::rgba_chunk(palette));
  std::vector<test::RefInstance> instances;
  if (scene) {
    const auto rotations = test::all_rotation_bytes();
    const int shapes = *rc::gen::inRange(1, 5);
    std::vector<std::int32_t> children;
    Bytes nodes;
    for (int s = 0; s < shapes; ++s) {
      test::RefInstance in;
      in.model = *rc::gen::inRange(0, model_count);
      in.rotation = rotations[static_cast<std::size_t>(*rc::gen::inRange(0, 48))];
      for (auto& t : in.t) t = *rc::gen::inRange(-20, 21);
      const std::int32_t id = 2 + 2 * s;
      children.push_back(id);
      append(nodes, test::ntrn(id, id + 1, 0,
                               {{"_r", std::to_string(in.rotation)},
                                {"_t", fmt::format("{} {} {}", in.t[0], in.t[1], in.t[2])}}));
      append(nodes, test::nshp(id + 1, in.model));
      instances.push_back(in);
    }
    append(body, test::ntrn(0, 1, -1, {}));
    append(body, test::ngrp(1, children));
    append(body, nodes);
  } else {
    for (int i = 0; i < model_count; ++i) instances.push_back({i, 4, {0, 0, 0}, false});
  }
  auto r = parse_vox(test::vox_file(body, scene ? 200 : 150), "random.vox", {});
  RC_ASSERT(r.has_value());
  RC_ASSERT(r->is_normalized());
  RC_ASSERT(test::to_map(*r) == test::ref_scene(models, instances, palette));
}

// --- the shared corpus -------------------------------------------------------------------------

// Minimal trusting scan of a .vox file for the corpus check: XYZI voxels per model, the palette,
// and the scene graph's links, to count how often each model is placed.
struct VoxScan {
  std::vector<std::vector<std::array<std::uint8_t, 4>>> models;
  std::array<Rgb8, 256> palette = detail::kVoxDefaultPalette;
  std::map<std::uint32_t, std::vector<std::uint32_t>> links;  // nTRN / nGRP children
  std::map<std::uint32_t, std::uint32_t> shapes;              // nSHP node -> model
  bool scene = false;

  // Placements per model reachable from node 0, hidden or not (an upper bound).
  void count(std::uint32_t node, std::vector<std::size_t>& placed, int depth = 0) const {
    if (depth > 64) return;
    if (auto it = shapes.find(node); it != shapes.end()) ++placed[it->second];
    if (auto it = links.find(node); it != links.end()) {
      for (auto c : it->second) count(c, placed, depth + 1);
    }
  }
};

VoxScan scan(const std::vector<std::uint8_t>& b) {
  VoxScan s;
  auto u32 = [&](std::size_t p) { return bytes::load_le<std::uint32_t>(b.data() + p); };
  auto skip_dict = [&](std::size_t q) {
    const std::size_t pairs = u32(q);
    q += 4;
    for (std::size_t k = 0; k < 2 * pairs; ++k) q += 4 + u32(q);
    return q;
  };
  std::size_t p = 20;
  while (p + 12 <= b.size()) {
    const std::string id(b.begin() + static_cast<long>(p), b.begin() + static_cast<long>(p) + 4);
    const std::size_t n = u32(p + 4), c = p + 12;
    if (id == "XYZI") {
      s.models.emplace_back();
      for (std::size_t i = 0; i < u32(c); ++i) {
        s.models.back().push_back(
            {b[c + 4 + 4 * i], b[c + 5 + 4 * i], b[c + 6 + 4 * i], b[c + 7 + 4 * i]});
      }
    } else if (id == "RGBA") {
      for (std::size_t i = 0; i < 255; ++i)
        s.palette[i + 1] = {b[c + 4 * i], b[c + 4 * i + 1], b[c + 4 * i + 2]};
    } else if (id == "nTRN") {
      s.scene = true;
      s.links[u32(c)] = {u32(skip_dict(c + 4))};
    } else if (id == "nGRP") {
      const std::size_t q = skip_dict(c + 4);
      auto& children = s.links[u32(c)];
      for (std::size_t k = 0; k < u32(q); ++k) children.push_back(u32(q + 4 + 4 * k));
    } else if (id == "nSHP") {
      s.shapes[u32(c)] = u32(skip_dict(c + 4) + 4);
    }
    p = c + n + u32(p + 8);
  }
  return s;
}

TEST(VoxCorpus, EverySharedFileImportsWithAPlausibleCount) {
  VOXDAG_REQUIRE_SHARED_DATA();
  int files = 0;
  for (const auto& entry :
       std::filesystem::recursive_directory_iterator(test::shared_data() / "vox")) {
    if (entry.path().extension() != ".vox") continue;
    ++files;
    const std::string name = entry.path().filename().string();
    std::ifstream in(entry.path(), std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), {});
    auto r = import_file(entry.path(), {});
    ASSERT_TRUE(r) << r.error().to_string();
    EXPECT_TRUE(r->is_normalized()) << name;
    const VoxScan s = scan(bytes);
    if (!s.scene) {
      // Models at the origin: the distinct cells of all models, later models painting over.
      std::unordered_map<std::uint64_t, Rgb8> cells;
      for (const auto& m : s.models)
        for (const auto& v : m) cells[morton_encode3(v[0], v[1], v[2])] = s.palette[v[3]];
      std::vector<std::pair<std::uint64_t, Rgb8>> expect(cells.begin(), cells.end());
      std::sort(expect.begin(), expect.end(),
                [](const auto& a, const auto& b) { return a.first < b.first; });
      ASSERT_EQ(r->size(), expect.size()) << name;
      for (std::size_t i = 0; i < expect.size(); ++i) {
        ASSERT_EQ(r->codes[i], expect[i].first) << name;
        ASSERT_EQ(r->colors[i], expect[i].second) << name;
      }
    } else {
      std::vector<std::size_t> placed(s.models.size());
      s.count(0, placed);
      std::size_t upper = 0, largest = 0, instances = 0;
      for (std::size_t m = 0; m < placed.size(); ++m) {
        upper += placed[m] * s.models[m].size();
        if (placed[m]) largest = std::max(largest, s.models[m].size());
        instances += placed[m];
      }
      EXPECT_LE(r->size(), upper) << name;
      EXPECT_GT(r->size(), 0u) << name;
      if (name == "test_multiple_model_scene.vox") {
        // 104 parts of one assembly, 87 transforms with a rotation: placed right, no two overlap
        // (the rule T + R * (v - floor(size / 2)) would overlap 440 voxels).
        EXPECT_EQ(r->size(), upper);
      }
      if (instances == 1) {  // a single placement: exactly the model's distinct cells
        std::set<std::array<std::uint8_t, 3>> cells;
        for (std::size_t m = 0; m < placed.size(); ++m)
          if (placed[m])
            for (const auto& v : s.models[m]) cells.insert({v[0], v[1], v[2]});
        EXPECT_EQ(r->size(), cells.size()) << name;
      }
      std::cout << "  " << name << ": " << r->size() << " voxels from " << instances
                << " placements (at most " << upper << "), largest model " << largest << ", grid 2^"
                << r->levels << "\n";
    }
  }
  EXPECT_EQ(files, 34);
}

}  // namespace
}  // namespace voxdag
