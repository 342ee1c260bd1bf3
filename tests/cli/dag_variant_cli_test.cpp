// `--dag` end to end: build and recode store a DAG variant (section DVAR), info reports it, and
// query, export and render give the plain file's answers byte for byte.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_util.hpp"

namespace voxdag {
namespace {

int cli(const std::string& args, std::string* out = nullptr) {
  const auto [code, text] = test::run_shell(std::string(VOXDAG_CLI) + " " + args + " 2>/dev/null");
  if (out) *out = text;
  return code;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

TEST(CliDagVariant, BuildRecodeInfoQueryExportRender) {
  test::TempDir dir;
  const auto plain = (dir / "plain.vdag").string();
  ASSERT_EQ(cli("demo -q --resolution 64 --mips -o " + plain), 0);
  const auto ss = (dir / "ss.vdag").string(), back = (dir / "back.vdag").string();
  ASSERT_EQ(cli("recode -q " + plain + " -o " + ss + " --dag ssvdag"), 0);
  ASSERT_EQ(cli("recode -q " + ss + " -o " + back + " --dag svdag"), 0);
  std::string a, b, c;
  ASSERT_EQ(cli("info --json " + plain, &a), 0);
  ASSERT_EQ(cli("info --json " + ss, &b), 0);
  ASSERT_EQ(cli("info --json " + back, &c), 0);
  const auto ja = nlohmann::json::parse(a), jb = nlohmann::json::parse(b),
             jc = nlohmann::json::parse(c);
  EXPECT_EQ(ja["dag_variant"], "svdag");
  EXPECT_EQ(jb["dag_variant"], "ssvdag");
  EXPECT_EQ(jc["dag_variant"], "svdag");
  EXPECT_LT(jb["dag_bytes"].get<std::uint64_t>(), ja["dag_bytes"].get<std::uint64_t>());
  EXPECT_EQ(jc["dag_bytes"], ja["dag_bytes"]);
  EXPECT_EQ(jb["voxel_count"], ja["voxel_count"]);
  EXPECT_EQ(jb["bytes_per_level"].size(), ja["bytes_per_level"].size());
  std::uint64_t parts = 0;
  for (const char* k : {"dag_mask_bytes", "dag_count_bytes", "dag_pointer_bytes",
                        "dag_mirror_bytes", "dag_brick_bytes"})
    parts += jb[k].get<std::uint64_t>();
  EXPECT_GE(parts, jb["dag_bytes"].get<std::uint64_t>());
  EXPECT_LE(parts, jb["dag_bytes"].get<std::uint64_t>() + 3);
  // Same answers from both files.
  for (const char* q : {" 10 20 30", " 0 0 63", " 32 32 32", " --level 3 2 2 2"}) {
    std::string qa, qb;
    EXPECT_EQ(cli("query " + plain + q, &qa), cli("query " + ss + q, &qb));
    EXPECT_EQ(qa, qb) << q;
  }
  const auto pa = dir / "a.ply", pb = dir / "b.ply";
  ASSERT_EQ(cli("export -q " + plain + " -o " + pa.string()), 0);
  ASSERT_EQ(cli("export -q " + ss + " -o " + pb.string()), 0);
  EXPECT_EQ(slurp(pa), slurp(pb));
  const auto ia = dir / "a.png", ib = dir / "b.png";
  ASSERT_EQ(cli("render -q " + plain + " -o " + ia.string() + " --width 64 --height 48"), 0);
  ASSERT_EQ(cli("render -q " + ss + " -o " + ib.string() + " --width 64 --height 48"), 0);
  EXPECT_EQ(slurp(ia), slurp(ib));
  // A bad variant name is a usage error and writes nothing.
  const auto bad = (dir / "bad.vdag").string();
  EXPECT_EQ(cli("recode -q " + plain + " -o " + bad + " --dag octree"), 2);
  EXPECT_FALSE(std::filesystem::exists(bad));
}

}  // namespace
}  // namespace voxdag
