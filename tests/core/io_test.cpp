#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "test_util.hpp"
#include "voxdag/io.hpp"

namespace voxdag {
namespace {

std::size_t files_in(const std::filesystem::path& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++n;
  return n;
}

TEST(Io, AtomicWriteThenRead) {
  test::TempDir dir;
  const std::vector<std::uint8_t> bytes{1, 2, 3, 4};
  ASSERT_TRUE(write_file_atomic(dir / "a.bin", bytes));
  auto back = read_file_bytes(dir / "a.bin");
  ASSERT_TRUE(back);
  EXPECT_EQ(*back, bytes);
  EXPECT_EQ(files_in(dir.path), 1u);  // no temporary left
}

TEST(Io, FailedProducerLeavesPreviousFileIntact) {
  test::TempDir dir;
  const std::vector<std::uint8_t> old{9, 9};
  ASSERT_TRUE(write_file_atomic(dir / "a.bin", old));
  auto r = write_file_atomic_stream(dir / "a.bin", [](const ByteSink& sink) -> Result<void> {
    const std::uint8_t part[3] = {1, 2, 3};
    if (auto ok = sink(part); !ok) return ok;
    return fail(ErrorCode::kInterrupted, "stopped half way");
  });
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kInterrupted);
  EXPECT_EQ(*read_file_bytes(dir / "a.bin"), old);
  EXPECT_EQ(files_in(dir.path), 1u);
}

TEST(Io, SymlinkIsFollowedAndKept) {
  test::TempDir dir;
  const std::vector<std::uint8_t> old{9}, bytes{1, 2, 3};
  ASSERT_TRUE(write_file_atomic(dir / "real.bin", old));
  std::filesystem::create_directory(dir / "sub");
  std::filesystem::create_symlink("../real.bin", dir / "sub/link.bin");
  ASSERT_TRUE(write_file_atomic(dir / "sub/link.bin", bytes));
  EXPECT_TRUE(std::filesystem::is_symlink(dir / "sub/link.bin"));
  EXPECT_EQ(*read_file_bytes(dir / "real.bin"), bytes);
  EXPECT_EQ(files_in(dir.path), 2u);  // real.bin and sub/: no temporary left
  EXPECT_EQ(files_in(dir / "sub"), 1u);
  // A dangling link: the file it names is created.
  std::filesystem::create_symlink("new.bin", dir / "dangling");
  ASSERT_TRUE(write_file_atomic(dir / "dangling", bytes));
  EXPECT_TRUE(std::filesystem::is_symlink(dir / "dangling"));
  EXPECT_EQ(*read_file_bytes(dir / "new.bin"), bytes);
}

TEST(Io, DeviceIsWrittenInPlaceNotReplaced) {
  if (!std::filesystem::is_character_file("/dev/null")) GTEST_SKIP() << "no /dev/null";
  const std::vector<std::uint8_t> bytes(100000, 7);
  ASSERT_TRUE(write_file_atomic("/dev/null", bytes));
  EXPECT_TRUE(std::filesystem::is_character_file("/dev/null"));
  test::TempDir dir;
  auto r = write_file_atomic(dir.path, bytes);  // a directory
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kIo);
}

TEST(Io, MissingFolderAndFileAreIoErrors) {
  test::TempDir dir;
  auto w = write_file_atomic(dir / "no/such/dir/a.bin", std::vector<std::uint8_t>{1});
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, ErrorCode::kIo);
  auto r = read_file_bytes(dir / "missing.bin");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kIo);
  EXPECT_NE(r.error().to_string().find("missing.bin"), std::string::npos);
}

TEST(Io, ReadRespectsLimit) {
  test::TempDir dir;
  ASSERT_TRUE(write_file_atomic(dir / "a.bin", std::vector<std::uint8_t>(100, 0)));
  auto r = read_file_bytes(dir / "a.bin", 10);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kTooLarge);
}

}  // namespace
}  // namespace voxdag
