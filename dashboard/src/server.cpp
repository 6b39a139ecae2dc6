#include "safescad/dashboard/server.hpp"

#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include <spdlog/spdlog.h>

#include "safescad/result.hpp"

namespace safescad::dashboard {

namespace {
// Pages and scripts come only from this server; nothing may be fetched from elsewhere.
constexpr const char* kCsp =
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
    "base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

struct Stream {
  std::mutex mu;
  std::condition_variable cv;
  std::deque<std::shared_ptr<const std::string>> queue;
  bool closed = false;
};
}  // namespace

struct Server::Impl {
  Observer& obs;
  ServerOptions o;
  std::string front_text;
  httplib::Server svr;
  int port = -1;
  std::thread listener, broadcaster;
  std::atomic<bool> stopping{false};
  std::mutex mu;  // streams, pending, stats, broadcaster wake-up
  std::condition_variable wake;
  std::vector<std::shared_ptr<Stream>> streams, pending;
  ServerStats st;

  Impl(Observer& ob, ServerOptions opt, const nlohmann::json& front)
      : obs(ob), o(std::move(opt)), front_text(front.is_null() ? std::string() : front.dump()) {}

  static void serve_asset(const Asset* a, httplib::Response& res) {
    res.set_content(a->data, a->size, a->content_type);
    res.set_header("Cache-Control", "no-cache");
  }

  void routes() {
    svr.set_default_headers({{"Content-Security-Policy", kCsp},
                             {"X-Content-Type-Options", "nosniff"},
                             {"X-Frame-Options", "DENY"},
                             {"Referrer-Policy", "no-referrer"}});
    svr.set_error_handler([](const httplib::Request&, httplib::Response& res) {
      res.set_content("error " + std::to_string(res.status) + "\n", "text/plain");
    });
    svr.Get("/", [](const httplib::Request&, httplib::Response& res) { serve_asset(find_asset("/index.html"), res); });
    svr.Get("/front",
            [](const httplib::Request&, httplib::Response& res) { serve_asset(find_asset("/front.html"), res); });
    svr.Get(R"(/assets/[A-Za-z0-9_-]+\.(js|css))", [](const httplib::Request& req, httplib::Response& res) {
      if (const Asset* a = find_asset(req.path))
        serve_asset(a, res);
      else
        res.status = 404;
    });
    svr.Get("/healthz", [](const httplib::Request&, httplib::Response& res) { res.set_content("ok\n", "text/plain"); });
    svr.Get("/api/state", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(obs.snapshot().dump(), "application/json");
      res.set_header("Cache-Control", "no-store");
    });
    svr.Get("/api/front", [this](const httplib::Request&, httplib::Response& res) {
      res.set_header("Cache-Control", "no-store");
      if (front_text.empty()) {
        res.status = 404;
        res.set_content("{\"error\":\"no front directory: start safescad-dashboard with --front DIR\"}",
                        "application/json");
        return;
      }
      res.set_content(front_text, "application/json");
    });
    svr.Get("/api/events", [this](const httplib::Request&, httplib::Response& res) { open_stream(res); });
  }

  void open_stream(httplib::Response& res) {
    auto s = std::make_shared<Stream>();
    {
      std::lock_guard lk(mu);
      if (st.streams_open >= o.max_streams) {
        res.status = 503;
        res.set_content("too many open event streams\n", "text/plain");
        return;
      }
      ++st.streams_open;
      ++st.streams_opened;
      pending.push_back(s);
      s->queue.push_back(std::make_shared<const std::string>("retry: 1000\n\n"));
    }
    wake.notify_all();
    res.set_header("Cache-Control", "no-store");
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, s](size_t, httplib::DataSink& sink) {
          std::deque<std::shared_ptr<const std::string>> out;
          {
            std::unique_lock lk(s->mu);
            s->cv.wait_for(lk, std::chrono::seconds(1), [&] { return !s->queue.empty() || s->closed || stopping; });
            if (s->closed || stopping) return false;
            out.swap(s->queue);
          }
          for (const auto& m : out)
            if (!sink.write(m->data(), m->size())) {
              std::lock_guard lk(s->mu);
              s->closed = true;
              return false;
            }
          std::lock_guard lk(mu);
          st.events_sent += out.size();
          for (const auto& m : out) st.bytes_sent += m->size();
          return true;
        },
        [this, s](bool) {
          {
            std::lock_guard lk(s->mu);
            s->closed = true;
          }
          std::lock_guard lk(mu);
          --st.streams_open;
          std::erase(streams, s);
          std::erase(pending, s);
        });
  }

  void push(Stream& s, const std::shared_ptr<const std::string>& m) {
    std::lock_guard lk(s.mu);
    if (s.closed) return;
    if (s.queue.size() >= o.max_queued) {
      // A page that cannot keep up is dropped; its EventSource reconnects and starts
      // again from a snapshot.
      s.closed = true;
      s.queue.clear();
      ++st.streams_dropped;
    } else {
      s.queue.push_back(m);
    }
    s.cv.notify_all();
  }

  static std::shared_ptr<const std::string> event(const char* type, const nlohmann::json& j) {
    return std::make_shared<const std::string>(
        std::string("event: ") + type + "\ndata: " + j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) +
        "\n\n");
  }

  void broadcast_loop() {
    Cursor cursor;
    uint64_t last_rev = 0;
    bool cursor_valid = false;
    auto last_sent = std::chrono::steady_clock::now();
    while (!stopping) {
      std::vector<std::shared_ptr<Stream>> fresh, current;
      {
        std::unique_lock lk(mu);
        wake.wait_for(lk, std::chrono::milliseconds(o.update_ms), [&] { return stopping.load(); });
        if (stopping) break;
        fresh.swap(pending);
        current = streams;
      }
      const uint64_t rev = obs.revision();
      const auto now = std::chrono::steady_clock::now();
      if (current.empty()) cursor_valid = false;
      if (!current.empty() && cursor_valid && (rev != last_rev || !fresh.empty())) {
        nlohmann::json snap;
        const nlohmann::json d = fresh.empty() ? obs.delta(cursor) : obs.delta_and_snapshot(cursor, snap);
        std::lock_guard lk(mu);
        if (rev != last_rev || !d["vehicles"].empty()) {
          const auto m = event("delta", d);
          for (auto& s : current) push(*s, m);
        }
        if (!fresh.empty()) {
          const auto sm = event("snapshot", snap);
          for (auto& s : fresh) push(*s, sm);
        }
        last_sent = now;
      } else if (!fresh.empty()) {
        cursor.clear();
        const auto sm = event("snapshot", obs.snapshot(&cursor));
        cursor_valid = true;
        std::lock_guard lk(mu);
        for (auto& s : fresh) push(*s, sm);
        last_sent = now;
      } else if (!current.empty() && now - last_sent > std::chrono::seconds(10)) {
        // A comment line keeps proxies and the browser from timing the stream out.
        static const auto ping = std::make_shared<const std::string>(": ping\n\n");
        std::lock_guard lk(mu);
        for (auto& s : current) push(*s, ping);
        last_sent = now;
      }
      last_rev = rev;
      std::lock_guard lk(mu);
      for (auto& s : fresh) streams.push_back(s);
    }
  }
};

Server::Server(Observer& observer, ServerOptions o, nlohmann::json front)
    : impl_(std::make_unique<Impl>(observer, std::move(o), front)) {}

Server::~Server() { stop(); }

void Server::start() {
  Impl& m = *impl_;
  if (m.o.update_ms < 10 || m.o.update_ms > 10000) throw StartupError("update period must be 10..10000 ms");
  if (m.o.max_streams < 1) throw StartupError("max streams must be >= 1");
  m.routes();
  const int threads = m.o.max_streams + 8;  // every open stream holds a thread
  m.svr.new_task_queue = [threads] { return new httplib::ThreadPool(static_cast<size_t>(threads)); };
  m.svr.set_read_timeout(m.o.io_timeout_s, 0);
  m.svr.set_write_timeout(m.o.io_timeout_s, 0);
  m.svr.set_keep_alive_timeout(m.o.io_timeout_s);
  m.svr.set_payload_max_length(64 * 1024);
  // SO_REUSEADDR only: httplib's default adds SO_REUSEPORT, with which a second process
  // could bind the same port and take a share of the connections.
  m.svr.set_socket_options([](socket_t sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  if (m.o.port == 0) {
    m.port = m.svr.bind_to_any_port(m.o.bind);
    if (m.port < 0) throw StartupError("cannot bind " + m.o.bind + " (any port)");
  } else {
    if (!m.svr.bind_to_port(m.o.bind, m.o.port))
      throw StartupError("cannot bind " + m.o.bind + ":" + std::to_string(m.o.port) +
                         " (in use, or not an address of this host)");
    m.port = m.o.port;
  }
  m.listener = std::thread([&m] { m.svr.listen_after_bind(); });
  // httplib's stop() does nothing before the listener runs: wait for it, so a stop right
  // after start cannot leave the listener running forever.
  for (int i = 0; i < 5000 && !m.svr.is_running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  m.broadcaster = std::thread([&m] { m.broadcast_loop(); });
}

void Server::stop() noexcept {
  if (!impl_) return;
  Impl& m = *impl_;
  if (m.stopping.exchange(true)) return;
  m.wake.notify_all();
  {
    std::lock_guard lk(m.mu);
    for (auto& s : m.streams) s->cv.notify_all();
    for (auto& s : m.pending) s->cv.notify_all();
  }
  m.svr.stop();
  if (m.broadcaster.joinable()) m.broadcaster.join();
  if (m.listener.joinable()) m.listener.join();
}

int Server::port() const noexcept { return impl_->port; }

ServerStats Server::stats() const {
  std::lock_guard lk(impl_->mu);
  return impl_->st;
}

}  // namespace safescad::dashboard
