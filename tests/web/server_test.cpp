// The viewer's site table, export-web and the `voxdag view` server: exact paths only (404 for
// unknown paths and traversal attempts, raw and percent-encoded), bounded requests, the bound
// address only, the data files equal to the scene's arrays, transcoding of codecs the GPU cannot
// decode, and the CLI stopping on SIGINT.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstring>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "robustness/cli_child.hpp"
#include "test_util.hpp"
#include "voxdag/web.hpp"

namespace voxdag {
namespace {

std::shared_ptr<const Scene> demo_scene(const std::string& codec, bool mips = false) {
  BuildSettings s;
  s.codec = codec;
  s.mips = mips;
  auto c = build_contents(demo_voxels(6), s, "demo");
  EXPECT_TRUE(c) << c.error().to_string();
  auto scene = Scene::from_contents(std::move(*c));
  EXPECT_TRUE(scene) << scene.error().to_string();
  return std::make_shared<const Scene>(std::move(*scene));
}

std::shared_ptr<const WebSite> site_of(std::shared_ptr<const Scene> scene) {
  auto site = make_web_site(std::move(scene), "demo.vdag");
  EXPECT_TRUE(site) << site.error().to_string();
  return *site;
}

std::string text(std::span<const std::uint8_t> b) {
  return {b.begin(), b.end()};
}

TEST(WebSite, ServesTheScenesArraysAndTheAssets) {
  auto scene = demo_scene("raw");
  auto site = site_of(scene);
  for (const char* p :
       {"/", "/index.html", "/viewer.js", "/gpu.js", "/camera.js", "/raycast.frag.glsl",
        "/fullscreen.vert.glsl", "/data/scene.json", "/data/nodes.bin", "/data/bricks.bin",
        "/data/big.bin", "/data/colors.bin"}) {
    EXPECT_NE(site->find(p), nullptr) << p;
  }
  EXPECT_EQ(site->find("/")->bytes.data(), site->find("/index.html")->bytes.data());
  EXPECT_NE(text(site->find("/index.html")->bytes).find("viewer.js"), std::string::npos);
  const Dag& dag = scene->dag();
  const auto nodes = site->find("/data/nodes.bin")->bytes;
  ASSERT_EQ(nodes.size(), dag.words().size() * 4);
  EXPECT_EQ(std::memcmp(nodes.data(), dag.words().data(), nodes.size()), 0);
  const auto bricks = site->find("/data/bricks.bin")->bytes;
  ASSERT_EQ(bricks.size(), dag.bricks().size() * 8);
  EXPECT_EQ(std::memcmp(bricks.data(), dag.bricks().data(), bricks.size()), 0);
  const auto colors = site->find("/data/colors.bin")->bytes;
  EXPECT_TRUE(std::equal(colors.begin(), colors.end(), scene->contents().color_payload.begin(),
                         scene->contents().color_payload.end()));
  const auto j = nlohmann::json::parse(site->scene_json());
  EXPECT_EQ(j["levels"], 6);
  EXPECT_EQ(j["slots"], dag.slot_count());
  EXPECT_EQ(j["voxels"], dag.voxel_count());
  EXPECT_EQ(j["codec"], "raw");
  EXPECT_TRUE(j["transcoded_from"].is_null());
  EXPECT_EQ(j["index"], "counts");
  EXPECT_EQ(j["up_axis"], 2);
  EXPECT_EQ(j["metadata"], nlohmann::json::parse(scene->metadata_json()));
  EXPECT_FALSE(site->transcoded());
}

TEST(WebSite, GpuCodecsAreServedAsStoredOthersAsRaw) {
  for (const char* codec : {"vbr", "bc1"}) {
    auto scene = demo_scene(codec);
    auto site = site_of(scene);
    EXPECT_FALSE(site->transcoded()) << codec;
    EXPECT_EQ(nlohmann::json::parse(site->scene_json())["codec"], codec);
    const auto colors = site->find("/data/colors.bin")->bytes;
    EXPECT_EQ(colors.size(), scene->contents().color_payload.size()) << codec;
  }
  // vbr payload version 2 has no shader yet: transcoded, to the colors it decodes to.
  {
    auto v2 = demo_scene("vbr:threshold=0.05,version=2");
    auto v2_site = site_of(v2);
    EXPECT_TRUE(v2_site->transcoded());
    const auto bytes = v2_site->find("/data/colors.bin")->bytes;
    const std::vector<Rgb8> decoded = v2->decoded_colors();
    ASSERT_EQ(bytes.size(), decoded.size() * 3);
    for (std::size_t i = 0; i < decoded.size(); ++i) ASSERT_EQ(bytes[3 * i + 1], decoded[i].g);
  }
  auto scene = demo_scene("image:png");
  auto site = site_of(scene);
  EXPECT_TRUE(site->transcoded());
  const auto j = nlohmann::json::parse(site->scene_json());
  EXPECT_EQ(j["codec"], "raw");
  EXPECT_EQ(j["transcoded_from"], "image");
  const auto colors = site->find("/data/colors.bin")->bytes;
  const std::vector<Rgb8> decoded = scene->decoded_colors();
  ASSERT_EQ(colors.size(), decoded.size() * 3);
  for (std::size_t i = 0; i < decoded.size(); ++i) {
    ASSERT_EQ(colors[3 * i], decoded[i].r);
    ASSERT_EQ(colors[3 * i + 1], decoded[i].g);
    ASSERT_EQ(colors[3 * i + 2], decoded[i].b);
  }
}

TEST(WebSite, OnlyExactPathsExist) {
  auto site = site_of(demo_scene("raw"));
  for (const char* p : {"", "index.html", "/index.html/", "/INDEX.HTML", "//index.html",
                        "/./index.html", "/../index.html", "/data/../index.html", "/data/", "/data",
                        "/%2e%2e/index.html", "/data/%2e%2e/index.html", "/web/index.html",
                        "/data/scene.json?x", "/data/nodes.bin/..", "/etc/passwd"}) {
    EXPECT_EQ(site->find(p), nullptr) << p;
  }
}

TEST(WebSite, ExportWritesEveryFile) {
  auto site = site_of(demo_scene("vbr"));
  test::TempDir dir;
  ASSERT_TRUE(export_web_site(*site, dir / "site"));
  for (const auto& [path, file] : site->files()) {
    const std::string on_disk = test::read_all(dir.path / "site" / path.substr(1));
    EXPECT_EQ(on_disk, text(file.bytes)) << path;
  }
  // A file where the folder should be: an error, not a crash.
  test::write_all(dir / "file", "x");
  EXPECT_FALSE(export_web_site(*site, dir / "file"));
}

// One raw HTTP exchange with 127.0.0.1:port (or `addr`); returns the status code, 0 when the
// connection failed, and the response in *response.
int http(std::uint16_t port, const std::string& request, std::string* response = nullptr,
         const char* addr = "127.0.0.1", int timeout_s = 10) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  ::inet_pton(AF_INET, addr, &a.sin_addr);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return 0;
  }
  std::size_t sent = 0;
  while (sent < request.size()) {
    const ssize_t n = ::send(fd, request.data() + sent, request.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;
    sent += static_cast<std::size_t>(n);
  }
  std::string out;
  char buf[65536];
  timeval tv{timeout_s, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  for (;;) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  if (response) *response = out;
  if (out.rfind("HTTP/1.", 0) != 0 || out.size() < 12) return -1;
  return std::stoi(out.substr(9, 3));
}

std::string get(const std::string& path) {
  return "GET " + path + " HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n";
}

struct ServerFixture : ::testing::Test {
  void SetUp() override {
    scene = demo_scene("raw");
    site = site_of(scene);
    ViewServerSettings s;
    s.port = 0;
    auto srv = ViewServer::start(site, s);
    ASSERT_TRUE(srv) << srv.error().to_string();
    server = std::move(*srv);
  }
  std::shared_ptr<const Scene> scene;
  std::shared_ptr<const WebSite> site;
  std::unique_ptr<ViewServer> server;
};

TEST_F(ServerFixture, AnswersTheSitesPathsAnd404Otherwise) {
  const std::uint16_t port = server->port();
  ASSERT_NE(port, 0);
  std::string r;
  EXPECT_EQ(http(port, get("/"), &r), 200);
  EXPECT_NE(r.find("<canvas"), std::string::npos);
  EXPECT_EQ(http(port, get("/data/nodes.bin"), &r), 200);
  EXPECT_EQ(r.size() - r.find("\r\n\r\n") - 4, scene->dag().words().size() * 4);
  EXPECT_EQ(http(port, get("/data/big.bin"), &r), 200);  // empty body
  EXPECT_NE(r.find("Content-Length: 0"), std::string::npos);
  EXPECT_EQ(http(port, "HEAD /data/scene.json HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"),
            200);
  for (const char* p :
       {"/nope", "/../CMakeLists.txt", "/../../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd",
        "/..%2f..%2fetc%2fpasswd", "/data/..%2f..%2fREADME.md", "/%2E%2E%2F%2E%2E%2FREADME.md",
        "/data/", "/data", "/web/index.html", "/index.html%00.js", "/./index.html", "//etc/passwd",
        "/..\\..\\etc\\passwd", "/%252e%252e/etc/passwd"}) {
    EXPECT_EQ(http(port, get(p)), 404) << p;
  }
  // A request target that is not a path at all.
  const int status = http(port, get("../../etc/passwd"));
  EXPECT_TRUE(status == 404 || status == 400) << status;
}

TEST_F(ServerFixture, RejectsOversizedRequestsAndOtherMethods) {
  const std::uint16_t port = server->port();
  const std::string body(4096, 'x');
  EXPECT_EQ(http(port,
                 "POST / HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Length: 4096"
                 "\r\n\r\n" +
                     body),
            413);
  EXPECT_EQ(http(port,
                 "GET / HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Length: "
                 "99999999999999999999999\r\n\r\n"),
            413);
  EXPECT_EQ(http(port,
                 "POST / HTTP/1.1\r\nHost: x\r\nConnection: close\r\nTransfer-Encoding: "
                 "chunked\r\n\r\n1000\r\n" +
                     body + "\r\n0\r\n\r\n"),
            413);
  EXPECT_EQ(http(port, get("/" + std::string(20000, 'a'))), 414);
  const int big_header =
      http(port, "GET / HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(20000, 'b') + "\r\n\r\n",
           nullptr, "127.0.0.1", 2);
  EXPECT_NE(big_header, 200);  // httplib drops the connection (0/-1) or answers 4xx
  EXPECT_EQ(http(port, "DELETE /index.html HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"), 405);
  // Still serving afterwards.
  EXPECT_EQ(http(port, get("/index.html")), 200);
}

TEST_F(ServerFixture, ListensOnlyOnTheRequestedAddress) {
  const std::uint16_t port = server->port();
  EXPECT_EQ(http(port, get("/"), nullptr, "127.0.0.1"), 200);
  // 127.0.0.2 reaches this machine's loopback too, but the server is bound to 127.0.0.1 only.
  EXPECT_EQ(http(port, get("/"), nullptr, "127.0.0.2"), 0);
  // The port is taken: a second server there fails with an error naming it.
  ViewServerSettings s;
  s.port = port;
  auto second = ViewServer::start(site, s);
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().code, ErrorCode::kIo);
  EXPECT_NE(second.error().message.find(std::to_string(port)), std::string::npos);
  server->stop();
  server->stop();  // idempotent
  EXPECT_EQ(http(port, get("/")), 0);
}

TEST(ViewCli, PrintsTheUrlServesAndStopsOnSigint) {
  test::TempDir dir;
  const auto file = dir / "demo.vdag";
  ASSERT_EQ(test::run_cli_child({"-q", "demo", "-o", file.string(), "-r", "64"}, dir.path), 0);
  test::Child c = test::spawn_cli({"view", file.string(), "--port", "0"}, dir.path);
  std::uint16_t port = 0;
  for (int i = 0; i < 300 && !port; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const std::string out = test::read_all(c.out);
    const auto at = out.find("http://127.0.0.1:");
    if (at != std::string::npos && out.find('/', at + 17) != std::string::npos) {
      port = static_cast<std::uint16_t>(std::stoi(out.substr(at + 17)));
    }
  }
  ASSERT_NE(port, 0) << test::read_all(c.out) << c.stderr_text();
  EXPECT_EQ(http(port, get("/data/scene.json")), 200);
  EXPECT_EQ(http(port, get("/../demo.vdag")), 404);
  ::kill(c.pid, SIGINT);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(c.wait(), 0) << c.stderr_text();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
  EXPECT_EQ(http(port, get("/")), 0);
}

TEST(ViewCli, ExportWebWritesASiteAndRejectsBadInput) {
  test::TempDir dir;
  const auto file = dir / "demo.vdag";
  ASSERT_EQ(test::run_cli_child({"-q", "demo", "-o", file.string(), "-r", "64"}, dir.path), 0);
  ASSERT_EQ(test::run_cli_child({"-q", "export-web", file.string(), "-o", (dir / "site").string()},
                                dir.path),
            0);
  EXPECT_TRUE(std::filesystem::exists(dir / "site/index.html"));
  EXPECT_TRUE(std::filesystem::exists(dir / "site/data/colors.bin"));
  const auto j = nlohmann::json::parse(test::read_all(dir / "site/data/scene.json"));
  EXPECT_EQ(j["resolution"], 64);
  test::write_all(dir / "bad.vdag", "not a vdag file");
  std::string err;
  EXPECT_EQ(test::run_cli_child(
                {"export-web", (dir / "bad.vdag").string(), "-o", (dir / "site2").string()},
                dir.path, &err),
            1);
  EXPECT_NE(err.find("bad.vdag"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(dir / "site2"));
}

}  // namespace
}  // namespace voxdag
