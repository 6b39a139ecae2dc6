// The dashboard's HTTP side (cpp-httplib): the embedded pages and scripts, the JSON state,
// and server-sent events that carry the observer's changes to every open page at most
// once per update period. Nothing here touches DDS: tests run it on an Observer they feed
// themselves. Only GET on a fixed set of routes is served; assets come from the binary,
// never from the file system, so no path in a request reaches a file.
#pragma once
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "safescad/dashboard/assets.hpp"
#include "safescad/dashboard/observer.hpp"

namespace safescad::dashboard {

struct ServerOptions {
  std::string bind = "127.0.0.1";  // loopback unless configured
  int port = 8080;                 // 0: any free port (see Server::port())
  int update_ms = 100;             // how often open pages receive the changes
  int max_streams = 32;            // open event streams at once; more get 503
  size_t max_queued = 64;          // updates queued for one slow page before it is dropped
  int io_timeout_s = 5;            // a client silent (reading) or stalled (writing) this long is closed
};

struct ServerStats {
  uint64_t streams_opened = 0, streams_dropped = 0, events_sent = 0, bytes_sent = 0;
  int streams_open = 0;
};

class Server {
 public:
  /// `front`: load_front()'s result, or null when no front directory was given.
  Server(Observer& observer, ServerOptions o, nlohmann::json front = nullptr);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;
  /// Binds and starts serving; throws StartupError naming the address when it cannot bind.
  void start();
  void stop() noexcept;
  int port() const noexcept;
  ServerStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace safescad::dashboard
