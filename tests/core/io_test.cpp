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
