// Up axis of the automatic views: parsing, the META "up_axis" key, the rotated cameras, and the
// CLI default taken from a hand-made META.
#include <cstdio>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "render/reference_marcher.hpp"
#include "test_util.hpp"
#include "voxdag/format.hpp"
#include "voxdag/render.hpp"
#include "voxdag/scene.hpp"
#include "voxdag/up_axis.hpp"

namespace voxdag {
namespace {

TEST(RenderUp, ParsesNamesAndMetadata) {
  EXPECT_EQ(parse_up_axis("x").value(), 0u);
  EXPECT_EQ(parse_up_axis("y").value(), 1u);
  EXPECT_EQ(parse_up_axis("z").value(), 2u);
  EXPECT_FALSE(parse_up_axis("Y"));
  EXPECT_FALSE(parse_up_axis(""));
  EXPECT_EQ(metadata_up_axis("{}").value(), std::nullopt);
  EXPECT_EQ(metadata_up_axis("not json").value(), std::nullopt);
  EXPECT_EQ(metadata_up_axis("[1, 2]").value(), std::nullopt);
  EXPECT_EQ(metadata_up_axis(R"({"source": "a.gltf", "up_axis": "y"})").value(), 1u);
  EXPECT_EQ(metadata_up_axis(R"({"up_axis": "x"})").value(), 0u);
  const auto bad = metadata_up_axis(R"({"up_axis": "w"})");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ErrorCode::kCorrupt);
  EXPECT_NE(bad.error().message.find("up_axis"), std::string::npos);
  EXPECT_FALSE(metadata_up_axis(R"({"up_axis": 1})"));
}

// Direction from the target to the eye, rounded to the nearest integer per component (the views
// look along axes or diagonals).
std::array<int, 3> eye_side(const Camera& c) {
  std::array<int, 3> s{};
  for (int a = 0; a < 3; ++a) {
    const double d = c.eye[a] - c.target[a];
    s[a] = std::abs(d) < 1e-6 * (1 + std::abs(c.eye[a])) ? 0 : (d > 0 ? 1 : -1);
  }
  return s;
}

TEST(RenderUp, ViewsAreRotatedToTheUpAxis) {
  Bounds b;
  b.empty = false;
  b.lo = {10, 20, 30};
  b.hi = {50, 40, 60};
  using A = std::array<int, 3>;
  const struct {
    std::uint32_t up;
    ViewName view;
    A side;
    Vec3 camera_up;
  } cases[] = {
      {2, ViewName::kFront, A{0, -1, 0}, {0, 0, 1}}, {2, ViewName::kIso, A{1, -1, 1}, {0, 0, 1}},
      {2, ViewName::kTop, A{0, 0, 1}, {0, 1, 0}},    {1, ViewName::kFront, A{0, 0, 1}, {0, 1, 0}},
      {1, ViewName::kIso, A{1, 1, 1}, {0, 1, 0}},    {1, ViewName::kTop, A{0, 1, 0}, {0, 0, -1}},
      {0, ViewName::kFront, A{0, 0, -1}, {1, 0, 0}}, {0, ViewName::kTop, A{1, 0, 0}, {0, 0, 1}},
  };
  for (const auto& c : cases) {
    const Camera cam = auto_camera(b, 64, c.view, 50, 1.0, c.up);
    EXPECT_EQ(eye_side(cam), c.side) << "up " << c.up << " view " << int(c.view);
    for (int a = 0; a < 3; ++a) EXPECT_DOUBLE_EQ(cam.up[a], c.camera_up[a]);
    EXPECT_TRUE(validate_camera(cam));
    EXPECT_DOUBLE_EQ(cam.target[0], 30);
    EXPECT_DOUBLE_EQ(cam.target[1], 30);
    EXPECT_DOUBLE_EQ(cam.target[2], 45);
  }
  // Rotating the view keeps the framing distance when the box is symmetric.
  Bounds cube;
  cube.empty = false;
  cube.lo = {0, 0, 0};
  cube.hi = {8, 8, 8};
  const Camera z = auto_camera(cube, 8, ViewName::kIso, 50, 1.0, 2);
  const Camera y = auto_camera(cube, 8, ViewName::kIso, 50, 1.0, 1);
  auto dist = [](const Camera& c) {
    return std::hypot(c.eye[0] - c.target[0], c.eye[1] - c.target[1], c.eye[2] - c.target[2]);
  };
  EXPECT_NEAR(dist(z), dist(y), 1e-9);
}

// The iso view shows the faces towards the camera: with y up the +y tops, with z up the -y sides.
TEST(RenderUp, IsoViewSeesTheTopFacesOfTheUpAxis) {
  VoxelSet v;
  v.levels = 4;
  for (std::uint32_t x = 4; x < 12; ++x)
    for (std::uint32_t y = 4; y < 12; ++y)
      for (std::uint32_t z = 4; z < 12; ++z) v.add(x, y, z, {200, 100, 50});
  const test::TestScene sc = test::make_scene(v, IndexVariant::kCounts, false);
  for (const std::uint32_t up : {1u, 2u}) {
    RenderSettings s;
    s.width = s.height = 32;
    s.up_axis = up;
    auto r = render(sc.dag, *sc.colors, s);
    ASSERT_TRUE(r);
    int plus_y = 0, minus_y = 0;
    for (const RayHit& h : r->hits) {
      if (h.hit && h.axis == 1) (h.normal > 0 ? plus_y : minus_y)++;
    }
    if (up == 1) {
      EXPECT_GT(plus_y, 0);
      EXPECT_EQ(minus_y, 0);
    } else {
      EXPECT_GT(minus_y, 0);
      EXPECT_EQ(plus_y, 0);
    }
  }
  RenderSettings s;
  s.up_axis = 3;
  EXPECT_FALSE(render(sc.dag, *sc.colors, s));
}

// The light turns with the up axis: the faces facing up are the brightest for every up axis.
TEST(RenderUp, LightFollowsTheUpAxis) {
  const Rgb8 c{200, 200, 200};
  const Rgb8 top_z = shade(c, 2, 1, 2);
  EXPECT_EQ(shade(c, 1, 1, 1), top_z);
  EXPECT_EQ(shade(c, 0, 1, 0), top_z);
  EXPECT_EQ(shade(c, 2, 1), top_z);  // z up by default
  // With y up, glTF's front (+z) takes the light z-up scenes give their front (-y).
  EXPECT_EQ(shade(c, 2, 1, 1), shade(c, 1, -1, 2));
  for (const std::uint32_t up : {0u, 1u}) {
    for (std::uint32_t axis = 0; axis < 3; ++axis) {
      for (const int n : {-1, 1}) {
        if (axis != up || n != 1) EXPECT_LT(shade(c, axis, n, up).r, top_z.r);
      }
    }
  }
}

// Runs the CLI; returns its exit status and stdout.
std::pair<int, std::string> run_cli_output(const std::string& args) {
  const std::string cmd = std::string(VOXDAG_CLI) + " " + args + " 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {-1, ""};
  std::string out;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int rc = pclose(p);
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, out};
}

// A .vdag of the demo scene whose META holds `up_axis` (a JSON value), or no key when empty.
std::string write_demo_with_up(const test::TempDir& dir, const std::string& name,
                               const std::string& up_axis) {
  auto contents = build_contents(demo_voxels(5), BuildSettings{}, "demo");
  EXPECT_TRUE(contents);
  auto meta = nlohmann::json::parse(contents->metadata_json);
  if (!up_axis.empty()) meta["up_axis"] = nlohmann::json::parse(up_axis);
  contents->metadata_json = meta.dump();
  const std::string path = (dir / name).string();
  EXPECT_TRUE(write_vdag(path, *contents));
  return path;
}

TEST(RenderUp, CliTakesTheDefaultFromMeta) {
  test::TempDir dir;
  const std::string ydag = write_demo_with_up(dir, "y.vdag", R"("y")");
  const std::string plain = write_demo_with_up(dir, "plain.vdag", "");
  const std::string bad = write_demo_with_up(dir, "bad.vdag", R"("up")");
  const std::string png = (dir / "a.png").string();
  auto render_json = [&](const std::string& file, const std::string& extra) {
    auto [rc, out] =
        run_cli_output("render " + file + " -o " + png + " --width 24 --height 16 --json " + extra);
    EXPECT_EQ(rc, 0) << file << " " << extra;
    return rc == 0 ? nlohmann::json::parse(out) : nlohmann::json::object();
  };
  const auto from_meta = render_json(ydag, "");
  const auto forced_y = render_json(plain, "--up y");
  const auto default_z = render_json(plain, "");
  const auto forced_z = render_json(ydag, "--up z");
  EXPECT_EQ(from_meta["up_axis"], "y");
  EXPECT_EQ(default_z["up_axis"], "z");
  EXPECT_EQ(forced_z["up_axis"], "z");
  EXPECT_EQ(from_meta["camera"], forced_y["camera"]);
  EXPECT_EQ(default_z["camera"], forced_z["camera"]);
  EXPECT_NE(from_meta["camera"], default_z["camera"]);
  // A bad META value is a library error naming the file unless --up overrides it; a bad --up
  // value is a usage error.
  EXPECT_EQ(run_cli_output("render " + bad + " -o " + png).first, 1);
  EXPECT_EQ(run_cli_output("render " + bad + " -o " + png + " --up x").first, 0);
  EXPECT_EQ(run_cli_output("render " + plain + " -o " + png + " --up w").first, 2);
}

}  // namespace
}  // namespace voxdag
