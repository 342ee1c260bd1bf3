// The `voxdag view` HTTP server: cpp-httplib answering from a WebSite's fixed table.
#include <sys/socket.h>

#include <algorithm>
#include <cstdlib>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <httplib.h>

#include "voxdag/web.hpp"

namespace voxdag {

struct ViewServer::Impl {
  std::shared_ptr<const WebSite> site;
  httplib::Server server;
  std::thread thread;
  std::uint16_t port = 0;
  std::mutex mutex;
  bool stopped = false;
};

namespace {

// Every request is answered here, before httplib's own routing (which has no routes: no mount
// point, so no request path can reach the filesystem).
httplib::Server::HandlerResponse answer(const WebSite& site, std::size_t max_body,
                                        const httplib::Request& req, httplib::Response& res) {
  res.set_header("X-Content-Type-Options", "nosniff");
  // This handler runs before httplib reads a body (it never does here): refuse large ones.
  const std::string length = req.get_header_value("Content-Length");
  if (length.size() > 18 ||
      (!length.empty() && std::strtoull(length.c_str(), nullptr, 10) > max_body) ||
      req.has_header("Transfer-Encoding")) {
    res.status = 413;
    res.set_header("Connection", "close");
    res.set_content("request too large\n", "text/plain");
    return httplib::Server::HandlerResponse::Handled;
  }
  if (req.method != "GET" && req.method != "HEAD") {
    res.status = 405;
    res.set_header("Allow", "GET, HEAD");
    res.set_content("method not allowed\n", "text/plain");
    return httplib::Server::HandlerResponse::Handled;
  }
  const WebSite::File* f = site.find(req.path);
  if (!f) {
    res.status = 404;
    res.set_content("not found\n", "text/plain");
    return httplib::Server::HandlerResponse::Handled;
  }
  res.status = 200;
  res.set_header("Cache-Control", "no-store");
  const std::span<const std::uint8_t> bytes = f->bytes;
  if (bytes.empty()) {  // httplib's content providers need a length > 0
    res.set_content("", std::string(f->content_type));
    return httplib::Server::HandlerResponse::Handled;
  }
  res.set_content_provider(
      bytes.size(), std::string(f->content_type),
      [bytes](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
        const std::size_t n = std::min<std::size_t>(length, std::size_t{1} << 20);
        return sink.write(reinterpret_cast<const char*>(bytes.data() + offset), n);
      });
  return httplib::Server::HandlerResponse::Handled;
}

}  // namespace

ViewServer::ViewServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ViewServer::~ViewServer() {
  stop();
}

std::uint16_t ViewServer::port() const {
  return impl_->port;
}

void ViewServer::stop() {
  std::lock_guard lock(impl_->mutex);
  if (impl_->stopped) return;
  impl_->stopped = true;
  impl_->server.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

Result<std::unique_ptr<ViewServer>> ViewServer::start(std::shared_ptr<const WebSite> site,
                                                      const ViewServerSettings& settings) {
  auto impl = std::make_unique<Impl>();
  impl->site = std::move(site);
  httplib::Server& svr = impl->server;
  svr.set_payload_max_length(settings.max_body_bytes);
  svr.set_read_timeout(10, 0);
  svr.set_write_timeout(30, 0);
  // SO_REUSEADDR only: httplib's default adds SO_REUSEPORT, which would let a second process
  // bind the same port and take a share of the connections.
  svr.set_socket_options([](socket_t sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  const WebSite* s = impl->site.get();
  const std::size_t max_body = settings.max_body_bytes;
  svr.set_pre_routing_handler([s, max_body](const httplib::Request& req, httplib::Response& res) {
    return answer(*s, max_body, req, res);
  });
  int port = settings.port;
  if (settings.port == 0) {
    port = svr.bind_to_any_port(settings.host);
    if (port <= 0) port = -1;
  } else if (!svr.bind_to_port(settings.host, settings.port)) {
    port = -1;
  }
  if (port < 0) {
    return fail(ErrorCode::kIo, fmt::format("view: cannot listen on {}:{} (address in use or not "
                                            "an address of this machine)",
                                            settings.host, settings.port));
  }
  impl->port = static_cast<std::uint16_t>(port);
  Impl* p = impl.get();
  impl->thread = std::thread([p] { p->server.listen_after_bind(); });
  return std::unique_ptr<ViewServer>(new ViewServer(std::move(impl)));
}

}  // namespace voxdag
