// voxdag view / export-web: the browser viewer (the site and server are src/web/, web.hpp).
#include <chrono>
#include <memory>
#include <thread>

#include <fmt/format.h>

#include "commands.hpp"
#include "progress_bar.hpp"
#include "voxdag/web.hpp"

namespace voxdag::cli {
namespace {

// Opens the file and builds its site; prints what a transcoding costs.
Result<std::shared_ptr<const WebSite>> open_site(const GlobalOptions& g, const std::string& file) {
  auto scene = Scene::open(file);
  VOXDAG_RETURN_IF_ERROR(scene);
  const std::string codec = scene->codec();
  auto site = make_web_site(std::make_shared<const Scene>(std::move(*scene)),
                            std::filesystem::path(file).filename().string());
  if (!site) return tl::unexpected(with_file(site.error(), file));
  if ((*site)->transcoded() && !g.quiet) {
    fmt::print("colors    {} is not decoded on the GPU: transcoded to raw for the viewer\n", codec);
  }
  return site;
}

}  // namespace

int run_view(const GlobalOptions& g, const ViewOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  auto site = open_site(g, o.file);
  if (!site) return report_error(site.error());
  ViewServerSettings s;
  s.host = o.host;
  s.port = o.port;
  auto server = ViewServer::start(*site, s);
  if (!server) return report_error(server.error());
  const double ready = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const bool v6 = o.host.find(':') != std::string::npos;
  fmt::print("serving   {} at http://{}{}{}:{}/ (ready in {:.2f} s; Ctrl-C stops)\n", o.file,
             v6 ? "[" : "", o.host, v6 ? "]" : "", (*server)->port(), ready);
  std::fflush(stdout);
  while (!interrupted()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  (*server)->stop();
  if (!g.quiet) fmt::print("stopped\n");
  return 0;
}

int run_export_web(const GlobalOptions& g, const ExportWebOptions& o) {
  auto site = open_site(g, o.file);
  if (!site) return report_error(site.error());
  if (auto w = export_web_site(**site, o.output); !w) return report_error(w.error());
  if (!g.quiet) {
    fmt::print(
        "exported  {} -> {}/ ({} files; serve it with any static server, e.g. "
        "python3 -m http.server -d {})\n",
        o.file, o.output, (*site)->files().size(), o.output);
  }
  return 0;
}

}  // namespace voxdag::cli
