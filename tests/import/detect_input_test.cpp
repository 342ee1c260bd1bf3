// detect_input (include/voxdag/import.hpp): the reader a file goes to, PLY headers read by the
// PLY reader's own header parser.
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "test_util.hpp"
#include "voxdag/import.hpp"

namespace {

using voxdag::detect_input;
using voxdag::InputKind;

std::filesystem::path write(const voxdag::test::TempDir& dir, const std::string& name,
                            const std::string& text) {
  const auto p = dir / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

const std::string kVertices =
    "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";

TEST(DetectInput, ExtensionsCaseInsensitive) {
  EXPECT_EQ(detect_input("a/b/Model.GLB"), InputKind::kMesh);
  EXPECT_EQ(detect_input("x.gltf"), InputKind::kMesh);
  EXPECT_EQ(detect_input("x.obj"), InputKind::kMesh);
  EXPECT_EQ(detect_input("x.STL"), InputKind::kMesh);
  EXPECT_EQ(detect_input("x.vox"), InputKind::kVox);
  EXPECT_EQ(detect_input("x.BinVox"), InputKind::kBinvox);
  EXPECT_EQ(detect_input("x.txt"), InputKind::kUnknown);
  EXPECT_EQ(detect_input("noext"), InputKind::kUnknown);
}

TEST(DetectInput, PlyWithFacesIsAMesh) {
  voxdag::test::TempDir dir;
  const auto p = write(dir, "m.ply",
                       "ply\nformat ascii 1.0\n" + kVertices +
                           "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                           "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(detect_input(p), InputKind::kMesh);
  EXPECT_TRUE(voxdag::is_mesh_file(p));
}

TEST(DetectInput, PlyWithoutFacesIsAPointCloud) {
  voxdag::test::TempDir dir;
  EXPECT_EQ(detect_input(
                write(dir, "p.ply",
                      "ply\nformat ascii 1.0\n" + kVertices + "end_header\n0 0 0\n1 0 0\n0 1 0\n")),
            InputKind::kPly);
  // Zero faces, a face element named only in a comment, a header never ended, not a PLY, a
  // missing file: the point reader's (which then says what is wrong).
  EXPECT_EQ(detect_input(write(dir, "z.ply",
                               "ply\nformat ascii 1.0\n" + kVertices +
                                   "element face 0\nproperty list uchar int vertex_indices\n"
                                   "end_header\n0 0 0\n1 0 0\n0 1 0\n")),
            InputKind::kPly);
  EXPECT_EQ(detect_input(write(dir, "c.ply",
                               "ply\nformat ascii 1.0\ncomment element face 3\n" + kVertices +
                                   "end_header\n0 0 0\n1 0 0\n0 1 0\n")),
            InputKind::kPly);
  EXPECT_EQ(detect_input(write(dir, "t.ply", "ply\nformat ascii 1.0\nelement face 3\n")),
            InputKind::kPly);
  EXPECT_EQ(detect_input(write(dir, "n.ply", "solid x\nelement face 3\nend_header\n")),
            InputKind::kPly);
  EXPECT_EQ(detect_input(dir / "missing.ply"), InputKind::kPly);
}

}  // namespace
