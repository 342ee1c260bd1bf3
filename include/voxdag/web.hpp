// voxdag/web.hpp — the browser viewer: a scene's parts for the GPU, the viewer's site (embedded
// assets + data) as a fixed table of URLs, the `voxdag view` HTTP server and `export-web`.
//
// The viewer (web/: index.html, ES modules, GLSL; compiled into the library at build time) ray
// casts the DAG in a WebGL2 fragment shader from four arrays it fetches:
//   data/scene.json   levels, index variant, mips, counts, codec, up axis, occupied bounds and
//                     cells (occupied_cells, what the automatic views frame), sizes,
//                     and the file's META object as "metadata"
//   data/nodes.bin    the DAG's u32 words (docs/format.md), little-endian
//   data/bricks.bin   the u64 brick masks, little-endian
//   data/big.bin      the u64 escaped counts (counts variant; may be empty)
//   data/colors.bin   the color payload of a codec the shader decodes: raw, vbr or bc1. Scenes
//                     stored with another codec (image, ...) are decoded once and served as raw;
//                     scene.json says so ("transcoded_from").
// A WebSite maps exactly these paths (plus "/", "/index.html" and the assets) to bytes; nothing
// from a request ever reaches the filesystem. docs/web.md describes the viewer and the tests.
//
// Thread safety: a WebSite is immutable after make_web_site; lookups are reentrant. A ViewServer
// serves on its own threads; stop() may be called from any thread.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "voxdag/error.hpp"
#include "voxdag/scene.hpp"

namespace voxdag {

// One embedded file of the viewer: its URL path ("/index.html", "/viewer.js", ...), MIME type
// and bytes (static storage, generated from web/ at build time).
struct WebAsset {
  std::string_view path;
  std::string_view content_type;
  std::span<const std::uint8_t> bytes;
};

// The viewer's embedded assets, in a stable order. No allocation.
std::span<const WebAsset> web_assets();

// True when the codec says capabilities().gpu_decodable: the shader decodes its payload as it
// is (today raw, vbr, bc1); the others, and payloads the codec says its shader cannot read
// (ColorCodec::gpu_decodes: vbr version 2), are transcoded to raw at start.
bool gpu_decodes_codec(std::string_view codec);

// The viewer's site for one scene: the assets plus the scene's data files. Holds the scene (its
// arrays are served without a copy) and, for a transcoded scene, the raw payload.
class WebSite {
 public:
  // A response body: bytes owned by the site (valid while it lives) and their MIME type.
  struct File {
    std::string_view content_type;
    std::span<const std::uint8_t> bytes;
  };
  // The file at a request path (exact match, no decoding, no normalization: "/data/../x" and
  // "/%2e%2e/x" are simply not in the table); "/" is "/index.html". nullptr when absent. O(files).
  const File* find(std::string_view path) const;
  // Every (path, file) of the site, "/" excluded, in a stable order.
  const std::vector<std::pair<std::string, File>>& files() const { return files_; }
  // data/scene.json's text.
  const std::string& scene_json() const { return scene_json_; }
  // True when the scene's codec was transcoded to raw for the GPU.
  bool transcoded() const { return transcoded_; }

 private:
  friend Result<std::shared_ptr<const WebSite>> make_web_site(std::shared_ptr<const Scene>,
                                                              std::string_view);
  std::shared_ptr<const Scene> scene_;
  std::vector<std::uint8_t> payload_;  // transcoded colors (raw), when needed
  std::string scene_json_;
  bool transcoded_ = false;
  std::vector<std::pair<std::string, File>> files_;
};

// Builds the site of an opened scene; `name` (e.g. the file name) is shown by the viewer. A codec
// the GPU cannot decode costs one decode of every color (3 bytes per slot allocated). Errors:
// kTooLarge when an array exceeds what the viewer can address (slots or words >= 2^32, payload
// >= 2^32 bytes); the decoder's. Cost O(slots) when transcoding, else O(1) plus the bounds walk
// (occupied_bounds: at most 8^7 node visits; occupied_cells: at most 8^5 cells).
Result<std::shared_ptr<const WebSite>> make_web_site(std::shared_ptr<const Scene> scene,
                                                     std::string_view name);

// Writes the site as a static folder: DIR/index.html, the assets beside it, DIR/data/*. The
// folder is created when missing; each file is written atomically (write_file_atomic). kIo on
// failure (naming the file); files written before a failure stay.
Result<void> export_web_site(const WebSite& site, const std::filesystem::path& dir);

struct ViewServerSettings {
  std::string host = "127.0.0.1";  // address to bind: loopback unless asked otherwise
  std::uint16_t port = 8080;       // 0: any free port (see ViewServer::port)
  // Requests larger than these are refused: 413 for a declared body over max_body_bytes or any
  // chunked body (the viewer sends none; bodies are never read), 414 for a request line over
  // 8 KiB, and a header line over 8 KiB closes the connection (httplib's limits).
  std::size_t max_body_bytes = 1024;
};

// An HTTP server (cpp-httplib) answering GET/HEAD for the site's paths (200 with the bytes,
// Cache-Control: no-store), 404 for every other path, 405 for other methods. The socket gets
// SO_REUSEADDR only (no SO_REUSEPORT: no second server can share the port).
class ViewServer {
 public:
  // Binds host:port and starts serving on background threads. kIo when the address cannot be
  // bound (in use, not local) naming it.
  static Result<std::unique_ptr<ViewServer>> start(std::shared_ptr<const WebSite> site,
                                                   const ViewServerSettings& settings);
  ~ViewServer();  // stops and joins
  ViewServer(const ViewServer&) = delete;
  ViewServer& operator=(const ViewServer&) = delete;
  // The bound port (the chosen one when settings.port was 0).
  std::uint16_t port() const;
  // Stops accepting and joins the serving threads. Idempotent, thread-safe.
  void stop();

 private:
  struct Impl;
  explicit ViewServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace voxdag
