// open_vdag / Scene::open: the file mapped, the DAG checked at open, the color payload borrowed
// and its checksum checked only on request (docs/format.md, "Opening in place").
#include <sys/stat.h>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "format/format_fixtures.hpp"
#include "test_util.hpp"
#include "voxdag/format.hpp"
#include "voxdag/io.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {
namespace {

namespace fs = std::filesystem;

// A raw-colored scene of `n` voxels at Morton codes 0..n-1 of a 256^3 grid (a DAG of a few
// nodes, a payload of 3n bytes), colors a hash of the index.
VdagContents raw_scene(std::uint64_t n) {
  VoxelSet v;
  v.levels = 8;
  v.codes.resize(n);
  v.colors.resize(n);
  for (std::uint64_t i = 0; i < n; ++i) {
    v.codes[i] = i;
    const std::uint64_t h = (i + 1) * 0x9E3779B97F4A7C15ull;
    v.colors[i] = {static_cast<std::uint8_t>(h >> 40), static_cast<std::uint8_t>(h >> 48),
                   static_cast<std::uint8_t>(h >> 56)};
  }
  auto c = build_contents(v, BuildSettings{}, "raw_scene");
  EXPECT_TRUE(c.has_value()) << c.error().to_string();
  return c ? std::move(*c) : VdagContents{};
}

TEST(OpenVdag, RejectionCorpusGivesTheReadingPathsErrors) {
  const fs::path dir = test::test_data() / "format" / "reject";
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".vdag") continue;
    SCOPED_TRACE(e.path().filename().string());
    auto want = read_vdag(e.path());
    ASSERT_FALSE(want.has_value());
    for (bool map : {true, false}) {
      for (bool verify : {true, false}) {
        auto got = open_vdag(e.path(), {.verify_colors = verify, .map = map});
        ASSERT_FALSE(got.has_value()) << "map " << map << " verify " << verify;
        EXPECT_EQ(got.error().code, want.error().code);
        EXPECT_EQ(got.error().message, want.error().message);
        EXPECT_EQ(got.error().offset, want.error().offset);
        EXPECT_EQ(got.error().file, e.path().string());
      }
    }
  }
}

TEST(OpenVdag, GoldenFilesOpenAsTheyRead) {
  for (const auto& g : test::golden_cases()) {
    SCOPED_TRACE(g.file);
    const fs::path path = test::test_data() / "format" / "v1" / g.file;
    auto read = read_vdag(path);
    ASSERT_TRUE(read.has_value()) << read.error().to_string();
    for (bool map : {true, false}) {
      auto opened = open_vdag(path, {.verify_colors = false, .map = map});
      ASSERT_TRUE(opened.has_value()) << opened.error().to_string();
      ASSERT_TRUE(opened->payload_source);
      const auto bytes = opened->payload_source->contiguous();
      ASSERT_TRUE(bytes.has_value());
      EXPECT_TRUE(std::equal(bytes->begin(), bytes->end(), read->color_payload.begin(),
                             read->color_payload.end()));
      EXPECT_EQ(opened->metadata_json, read->metadata_json);
      EXPECT_EQ(opened->codec, read->codec);
      EXPECT_EQ(opened->dag.node_count(), read->dag.node_count());
      // Written back, the same bytes.
      EXPECT_EQ(*serialize_vdag(*opened), *serialize_vdag(*read));
      EXPECT_TRUE(verify_vdag_colors(*opened).has_value());
    }
  }
}

TEST(OpenVdag, CorruptPayloadIsFoundByVerifyOnly) {
  test::TempDir dir;
  const fs::path path = dir / "c.vdag";
  auto c = raw_scene(5000);
  ASSERT_TRUE(write_vdag(path, c).has_value());
  auto bytes = read_file_bytes(path);
  ASSERT_TRUE(bytes.has_value());
  (*bytes)[bytes->size() - 100] ^= 0x5a;  // inside the raw payload (the last section)
  ASSERT_TRUE(write_file_atomic(path, *bytes).has_value());

  auto strict = read_vdag(path);
  ASSERT_FALSE(strict.has_value());
  EXPECT_EQ(strict.error().code, ErrorCode::kChecksum);
  auto verified = Scene::open(path, {.verify_colors = true});
  ASSERT_FALSE(verified.has_value());
  EXPECT_EQ(verified.error().code, ErrorCode::kChecksum);
  EXPECT_EQ(verified.error().message, strict.error().message);
  EXPECT_EQ(verified.error().offset, strict.error().offset);

  auto lazy = Scene::open(path);  // the DAG is fine: it opens, and verify finds the payload
  ASSERT_TRUE(lazy.has_value()) << lazy.error().to_string();
  // The payload was not read at open: a voxel whose color lies elsewhere keeps its color, and the
  // one whose bytes changed decodes to the changed bytes.
  auto good = Scene::from_contents(raw_scene(5000));
  ASSERT_TRUE(good.has_value());
  EXPECT_EQ(lazy->color(0, 0, 0), good->color(0, 0, 0));
  std::uint64_t changed = 0;
  for (std::uint64_t i = 0; i < 5000; ++i) changed += lazy->colors().at(i) != good->colors().at(i);
  EXPECT_EQ(changed, 1u);
  auto v = lazy->verify_colors();
  ASSERT_FALSE(v.has_value());
  EXPECT_EQ(v.error().code, ErrorCode::kChecksum);
  EXPECT_EQ(v.error().message, strict.error().message);
  EXPECT_EQ(v.error().file, path.string());
}

// open_vdag's DAG borrows its arrays from a copy of the file's DAG sections (mapped:
// FileBytes::hold) or from the bytes read, which live as long as the DAG or any copy of it;
// parse_vdag's owns them. The borrowed DAG answers as the read one does.
TEST(OpenVdag, DagBorrowsTheFileAndKeepsItAlive) {
  test::TempDir dir;
  const fs::path path = dir / "b.vdag";
  ASSERT_TRUE(write_vdag(path, raw_scene(3000)).has_value());
  auto read = read_vdag(path);
  ASSERT_TRUE(read.has_value()) << read.error().to_string();
  EXPECT_FALSE(read->dag.parts().words.borrowed());
  for (bool map : {true, false}) {
    SCOPED_TRACE(map);
    std::optional<Dag> copy;
    {
      auto opened = open_vdag(path, {.map = map});
      ASSERT_TRUE(opened.has_value()) << opened.error().to_string();
      const DagParts& p = opened->dag.parts();
      EXPECT_TRUE(p.words.borrowed());
      EXPECT_TRUE(p.bricks.borrowed());
      EXPECT_TRUE(p.words == read->dag.parts().words);
      EXPECT_TRUE(p.bricks == read->dag.parts().bricks);
      copy = opened->dag;
    }  // the contents (and the payload source) are gone: the copy keeps the file's bytes
    ASSERT_TRUE(copy->parts().words.borrowed());
    std::vector<std::pair<std::uint64_t, std::uint64_t>> a, b;
    copy->for_each_voxel(
        [&](std::uint64_t code, std::uint64_t slot) { a.emplace_back(code, slot); });
    read->dag.for_each_voxel(
        [&](std::uint64_t code, std::uint64_t slot) { b.emplace_back(code, slot); });
    EXPECT_EQ(a, b);
    EXPECT_TRUE(copy->validate().has_value());
  }
}

// Resident bytes of this process's mappings of `path` (/proc/self/smaps, the Rss of each).
std::uint64_t mapped_resident_bytes(const fs::path& path) {
  std::ifstream in("/proc/self/smaps");
  std::string line;
  bool ours = false;
  std::uint64_t kib = 0;
  const std::string name = fs::canonical(path).string();
  while (std::getline(in, line)) {
    if (!line.empty() && std::isxdigit(static_cast<unsigned char>(line[0])) &&
        line.find('-') < line.find(' ')) {  // a mapping's header line
      ours = line.size() >= name.size() &&
             line.compare(line.size() - name.size(), name.size(), name) == 0;
    } else if (ours && line.rfind("Rss:", 0) == 0) {
      kib += std::stoull(line.substr(4));
    }
  }
  return kib * 1024;
}

// The open cost: opening a mapped file with a 24 MiB raw payload and querying reads the DAG and a
// few payload pages, not the payload. Not a timing: the mapping's resident pages (smaps) are the
// pages that were touched (kernel fault-around maps a few more beside each); verify_colors, which
// reads the whole payload, is the control that the measure sees reads.
TEST(OpenVdag, PayloadPagesAreNotReadAtOpen) {
  test::TempDir dir;
  const fs::path path = dir / "big.vdag";
  constexpr std::uint64_t kColors = std::uint64_t{8} << 20;
  std::vector<Rgb8> expected;
  {
    auto c = raw_scene(kColors);
    ASSERT_EQ(c.color_count, kColors);
    ASSERT_TRUE(write_vdag(path, c).has_value());
    auto s = Scene::from_contents(std::move(c));
    ASSERT_TRUE(s.has_value());
    expected = {s->colors().at(12345), s->colors().at(kColors - 7)};
  }
  auto scene = Scene::open(path);
  ASSERT_TRUE(scene.has_value()) << scene.error().to_string();
  ASSERT_TRUE(scene->color(0, 0, 0).has_value());
  EXPECT_EQ(scene->colors().at(12345), expected[0]);
  EXPECT_EQ(scene->colors().at(kColors - 7), expected[1]);
  const std::uint64_t touched = mapped_resident_bytes(path);
  EXPECT_LT(touched, std::uint64_t{1} << 20)
      << touched << " bytes of the mapping resident after open and three queries of a "
      << 3 * kColors << "-byte payload";
  // verify_colors reads the whole payload (and it checks out): the measure sees it.
  EXPECT_TRUE(scene->verify_colors().has_value());
  EXPECT_GT(mapped_resident_bytes(path), 3 * kColors * 9 / 10);
}

// hold() of a mapped file is a copy of its own, read without faulting the mapping in, that
// outlives the FileBytes; of a file that was read, a view of the bytes read.
TEST(FileBytes, HoldCopiesMappedBytesAndViewsReadOnes) {
  test::TempDir dir;
  const fs::path path = dir / "f.bin";
  std::vector<std::uint8_t> data(9 << 20);
  for (std::size_t i = 0; i < data.size(); ++i)
    data[i] = static_cast<std::uint8_t>(i * 7 + i / 4099);
  ASSERT_TRUE(write_file_atomic(path, data).has_value());
  constexpr std::uint64_t kAt = 1000, kSize = (9 << 20) - 3000;  // more than two 4 MiB pieces
  FileBytes::Held held;
  {
    auto m = FileBytes::open(path);
    ASSERT_TRUE(m.has_value());
    auto h = (*m)->hold(kAt, kSize);
    ASSERT_TRUE(h.has_value()) << h.error().to_string();
    const auto mapped = (*m)->bytes();
    EXPECT_TRUE(h->bytes.data() < mapped.data() ||
                h->bytes.data() >= mapped.data() + mapped.size());
    EXPECT_LT(mapped_resident_bytes(path), std::uint64_t{1} << 20);
    held = *h;
  }  // the FileBytes is gone; the copy stays
  ASSERT_EQ(held.bytes.size(), kSize);
  EXPECT_TRUE(std::equal(held.bytes.begin(), held.bytes.end(), data.begin() + kAt));
  auto r = FileBytes::open(path, false);
  ASSERT_TRUE(r.has_value());
  auto v = (*r)->hold(kAt, kSize);
  ASSERT_TRUE(v.has_value());
  EXPECT_EQ(v->bytes.data(), (*r)->bytes().data() + kAt);  // no copy
  EXPECT_EQ(v->owner.get(), static_cast<const void*>(r->get()));
}

TEST(FileBytes, MapsRegularFilesAndReadsPipes) {
  test::TempDir dir;
  const fs::path path = dir / "f.bin";
  const std::vector<std::uint8_t> data{1, 2, 3, 4, 5};
  ASSERT_TRUE(write_file_atomic(path, data).has_value());
  auto m = FileBytes::open(path);
  ASSERT_TRUE(m.has_value());
  EXPECT_TRUE((*m)->mapped());
  EXPECT_TRUE(std::equal(data.begin(), data.end(), (*m)->bytes().begin(), (*m)->bytes().end()));
  (*m)->release(0, 5);  // a hint: the bytes stay readable
  EXPECT_EQ((*m)->bytes()[4], 5);
  auto r = FileBytes::open(path, false);
  ASSERT_TRUE(r.has_value());
  EXPECT_FALSE((*r)->mapped());
  EXPECT_TRUE(std::equal(data.begin(), data.end(), (*r)->bytes().begin(), (*r)->bytes().end()));
  // A FIFO cannot be mapped: it is read.
  const fs::path fifo = dir / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::thread writer([&] {
    std::FILE* f = std::fopen(fifo.c_str(), "wb");
    std::fwrite(data.data(), 1, data.size(), f);
    std::fclose(f);
  });
  auto p = FileBytes::open(fifo);
  writer.join();
  ASSERT_TRUE(p.has_value()) << p.error().to_string();
  EXPECT_FALSE((*p)->mapped());
  EXPECT_TRUE(std::equal(data.begin(), data.end(), (*p)->bytes().begin(), (*p)->bytes().end()));
  auto missing = FileBytes::open(dir / "nope");
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().code, ErrorCode::kIo);
}

}  // namespace
}  // namespace voxdag
