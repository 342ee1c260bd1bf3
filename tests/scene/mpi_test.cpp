// build --mpi under mpirun (1..4 ranks, oversubscribed): byte-identical (META aside) to the
// single-process build; a failed rank fails the job with its error and no output. Skips when
// voxdag was built without the MPI component or mpirun is absent.
#include <cstdlib>

#include <gtest/gtest.h>

#include "scene/partition_fixtures.hpp"

namespace voxdag {
namespace {

using test::TempDir;

// mpirun with what running as root needs (OpenMPI refuses root otherwise). Under the
// sanitizer build the ranks run without LeakSanitizer: OpenMPI's plugins keep allocations until
// exit and are unloaded before LSan looks, so their frames cannot be named or suppressed.
std::string mpirun(int ranks) {
  return fmt::format(
      "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 "
      "OMPI_MCA_rmaps_base_oversubscribe=1 ASAN_OPTIONS=detect_leaks=0 "
      "mpirun -np {} --oversubscribe ",
      ranks);
}

void require_mpi() {
#ifndef VOXDAG_HAVE_MPI
  GTEST_SKIP() << "voxdag built without the MPI component (VOXDAG_MPI)";
#endif
  if (std::system("command -v mpirun > /dev/null 2>&1") != 0) GTEST_SKIP() << "no mpirun";
}

TEST(MpiBuild, ByteIdenticalToTheSingleBuildFor1To4Ranks) {
  require_mpi();
  if (::testing::Test::IsSkipped()) return;
  TempDir dir;
  test::write_shapes_ply(dir / "shapes.ply");
  for (const char* codec : {"raw", "vbr"}) {
    const auto single = dir / fmt::format("single-{}.vdag", codec);
    auto r = test::run_shell(fmt::format("{} -q build {} -r 256 --codec {} -o {} > /dev/null",
                                         VOXDAG_CLI, (dir / "shapes.ply").string(), codec,
                                         single.string()));
    ASSERT_EQ(r.first, 0);
    for (int ranks = 1; ranks <= 4; ++ranks) {
      if (std::string(codec) != "raw" && ranks != 3) continue;  // vbr: one count is enough
      SCOPED_TRACE(fmt::format("{} ranks, {}", ranks, codec));
      const auto out = dir / fmt::format("mpi-{}-{}.vdag", codec, ranks);
      auto m = test::run_shell(fmt::format("{} {} -q build {} -r 256 --codec {} -o {} --mpi --json",
                                           mpirun(ranks), VOXDAG_CLI, (dir / "shapes.ply").string(),
                                           codec, out.string()));
      ASSERT_EQ(m.first, 0) << m.second;
      EXPECT_NE(m.second.find(fmt::format("\"ranks\":{}", ranks)), std::string::npos) << m.second;
      const auto a = test::sections_without_meta(single), b = test::sections_without_meta(out);
      ASSERT_EQ(a.size(), 5u);
      EXPECT_EQ(a, b);
    }
  }
}

// Distributed encoding: every rank encodes the codec blocks of its range (the straddling ones
// where their colors meet), rank 0 stitches; the block codec's sample gathered, its step and
// table broadcast, the PSNR retries' errors summed. block=65536 leaves most ranks of a 256³
// scene without a whole block (empty ranges, colors passed over several ranks). "block" is payload
// version 4 (the default); versions 3 and 1 write their heads through the same payload_head.
TEST(MpiBuild, DistributedEncodingIsByteIdenticalForEveryCodecThatCuts) {
  require_mpi();
  if (::testing::Test::IsSkipped()) return;
  TempDir dir;
  test::write_shapes_ply(dir / "shapes.ply");
  struct Case {
    const char* codec;
    int ranks_from, ranks_to;
  };
  for (const Case& k :
       {Case{"block:lossless", 1, 4}, Case{"block", 2, 3}, Case{"bc1", 3, 3},
        Case{"vbr:threshold=0.02", 4, 4}, Case{"vbr:threshold=0.02,version=2", 3, 3},
        Case{"block:lossless,block=65536", 4, 4}, Case{"block:step=9,block=256", 3, 3},
        Case{"block:step=9,block=256,version=3", 2, 2},
        Case{"block:step=9,block=256,version=1", 2, 2}}) {
    const auto single = dir / "single.vdag";
    auto r = test::run_shell(fmt::format("{} -q build {} -r 256 --codec {} -o {} > /dev/null",
                                         VOXDAG_CLI, (dir / "shapes.ply").string(), k.codec,
                                         single.string()));
    ASSERT_EQ(r.first, 0) << k.codec;
    for (int ranks = k.ranks_from; ranks <= k.ranks_to; ++ranks) {
      SCOPED_TRACE(fmt::format("{} ranks, {}", ranks, k.codec));
      const auto out = dir / fmt::format("mpi-{}.vdag", ranks);
      auto m = test::run_shell(fmt::format("{} {} -q build {} -r 256 --codec {} -o {} --mpi --json",
                                           mpirun(ranks), VOXDAG_CLI, (dir / "shapes.ply").string(),
                                           k.codec, out.string()));
      ASSERT_EQ(m.first, 0) << m.second;
      EXPECT_NE(m.second.find("\"distributed_encoding\":true"), std::string::npos) << m.second;
      const auto a = test::sections_without_meta(single), b = test::sections_without_meta(out);
      ASSERT_EQ(a.size(), 5u);
      EXPECT_EQ(a, b);
    }
  }
}

TEST(MpiBuild, AFailedRankFailsTheJobWithoutOutput) {
  require_mpi();
  if (::testing::Test::IsSkipped()) return;
  TempDir dir;
  test::write_shapes_ply(dir / "shapes.ply");
  const auto out = dir / "out.vdag";
  auto m = test::run_shell(fmt::format(
      "VOXDAG_MPI_FAIL_RANK=2 {} -x VOXDAG_MPI_FAIL_RANK {} -q build {} -r 64 -o {} --mpi 2>&1",
      mpirun(3), VOXDAG_CLI, (dir / "shapes.ply").string(), out.string()));
  EXPECT_NE(m.first, 0);
  EXPECT_NE(m.second.find("MPI rank 2 of 3 failed"), std::string::npos) << m.second;
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace voxdag
