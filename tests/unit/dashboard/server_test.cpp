// The HTTP server on loopback with real sockets: routes, assets, the event stream, and
// hostile requests (path traversal, unknown routes, long headers, a slow client), each
// answered with 4xx or a timeout close while the server keeps serving.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "safescad/dashboard/server.hpp"

using namespace safescad;
using namespace safescad::dashboard;

namespace {
msg::Attentiveness att(uint64_t seq, double t, Level l) {
  msg::Attentiveness a{};
  copy_bounded(a.vehicle_id, "car");
  a.stamp.seq = seq;
  a.stamp.sim_ns = static_cast<int64_t>(t * 1e9);
  a.level = static_cast<safescad_msg_Level>(l);
  return a;
}

// Sends raw bytes, returns what the server answered before closing (or until timeout_ms).
std::string raw(int port, const std::string& bytes, int timeout_ms = 3000) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return "connect failed";
  }
  timeval tv{timeout_ms / 1000, (timeout_ms % 1000) * 1000};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  (void)!::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
  std::string out;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<size_t>(n));
  }
  ::close(fd);
  return out;
}
int status_of(const std::string& response) {
  if (response.rfind("HTTP/1.1 ", 0) != 0) return 0;
  return std::stoi(response.substr(9, 3));
}

struct Running {
  Observer obs;
  ServerOptions o;
  std::unique_ptr<Server> srv;
  explicit Running(nlohmann::json front = nullptr) {
    o.port = 0;
    o.update_ms = 20;
    o.io_timeout_s = 1;
    o.max_streams = 3;
    srv = std::make_unique<Server>(obs, o, std::move(front));
    srv->start();
  }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", srv->port());
    c.set_read_timeout(3, 0);
    return c;
  }
  bool alive() const {
    auto c = client();
    auto r = c.Get("/healthz");
    return r && r->status == 200;
  }
};
}  // namespace

TEST(Server, ServesTheEmbeddedPagesWithAStrictContentSecurityPolicy) {
  Running s;
  auto c = s.client();
  for (const char* path :
       {"/", "/front", "/assets/plot.js", "/assets/live.js", "/assets/front.js", "/assets/app.css"}) {
    auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 200) << path;
    EXPECT_NE(r->get_header_value("Content-Security-Policy").find("default-src 'none'"), std::string::npos);
    EXPECT_EQ(r->get_header_value("X-Content-Type-Options"), "nosniff");
  }
  auto page = c.Get("/");
  EXPECT_NE(page->body.find("/assets/live.js"), std::string::npos);
  // No page or script names another host.
  for (const char* path :
       {"/", "/front", "/assets/plot.js", "/assets/live.js", "/assets/front.js", "/assets/app.css"}) {
    std::string body = c.Get(path)->body;
    // The SVG namespace is a name, not an address anything is fetched from.
    for (size_t at; (at = body.find("http://www.w3.org/2000/svg")) != std::string::npos;) body.erase(at, 26);
    EXPECT_EQ(body.find("http://"), std::string::npos) << path;
    EXPECT_EQ(body.find("https://"), std::string::npos) << path;
    EXPECT_EQ(body.find("//cdn"), std::string::npos) << path;
  }
  auto state = c.Get("/api/state");
  ASSERT_TRUE(state);
  EXPECT_EQ(state->get_header_value("Content-Type"), "application/json");
  EXPECT_TRUE(nlohmann::json::parse(state->body)["vehicles"].is_object());
  EXPECT_EQ(c.Get("/api/front")->status, 404);  // no --front
}

TEST(Server, UnknownRoutesTraversalAndOtherMethodsGet4xx) {
  Running s;
  for (const char* path :
       {"/nope", "/assets/../../../etc/passwd", "/assets/%2e%2e/%2e%2e/etc/passwd", "/../etc/passwd", "/assets/",
        "/assets/plot.js/..", "/assets/missing.js", "/index.html/../../x", "/api/state/x"}) {
    const int st =
        status_of(raw(s.srv->port(), std::string("GET ") + path + " HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"));
    EXPECT_GE(st, 400) << path;
    EXPECT_LT(st, 500) << path;
  }
  for (const char* method : {"POST", "PUT", "DELETE", "PATCH"}) {
    const int st =
        status_of(raw(s.srv->port(), std::string(method) +
                                         " / HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"));
    EXPECT_GE(st, 400) << method;
    EXPECT_LT(st, 500) << method;
  }
  EXPECT_TRUE(s.alive());
}

TEST(Server, LongHeadersAndGarbageAreRefused) {
  Running s;
  const std::string big(100000, 'a');
  int st = status_of(raw(s.srv->port(), "GET / HTTP/1.1\r\nHost: x\r\nX-Long: " + big + "\r\n\r\n"));
  EXPECT_TRUE(st == 0 || (st >= 400 && st < 500)) << st;
  st = status_of(raw(s.srv->port(), "GET /" + big + " HTTP/1.1\r\nHost: x\r\n\r\n"));
  EXPECT_TRUE(st == 0 || (st >= 400 && st < 500)) << st;
  st = status_of(raw(s.srv->port(), "\x16\x03\x01garbage\r\n\r\n"));
  EXPECT_TRUE(st == 0 || (st >= 400 && st < 500)) << st;
  st = status_of(raw(s.srv->port(), "GET / HTTP/9.9\r\n\r\n"));
  EXPECT_TRUE(st == 0 || (st >= 400 && st < 500)) << st;
  EXPECT_TRUE(s.alive());
}

TEST(Server, ASlowClientIsClosedAfterTheTimeoutAndOthersAreServedMeanwhile) {
  Running s;
  std::string answer;
  const auto t0 = std::chrono::steady_clock::now();
  std::thread slow([&] { answer = raw(s.srv->port(), "GET / HTTP/1.1\r\nHost: x\r\nX-Slow: ", 10000); });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_TRUE(s.alive());  // served while the slow one hangs
  slow.join();
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(waited, 5.0);  // closed by the 1 s read timeout, not by our 10 s patience
  const int st = status_of(answer);
  EXPECT_TRUE(st == 0 || (st >= 400 && st < 500)) << answer;
  EXPECT_TRUE(s.alive());
}

TEST(Server, EventStreamStartsWithASnapshotAndCarriesChanges) {
  Running s;
  s.obs.on_attentiveness(att(1, 1, Level::Attentive), 1);
  std::string got;
  std::atomic<bool> saw_delta{false};
  std::thread reader([&] {
    auto c = s.client();
    c.Get("/api/events", [&](const char* data, size_t n) {
      got.append(data, n);
      if (got.find("event: delta") != std::string::npos && got.find("[2.0,2]") != std::string::npos) {
        saw_delta = true;
        return false;
      }
      return got.size() < 1'000'000;
    });
  });
  for (int i = 0; i < 100 && got.find("event: snapshot") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_NE(got.find("event: snapshot"), std::string::npos);
  s.obs.on_attentiveness(att(2, 2, Level::Inattentive), 1);
  reader.join();
  EXPECT_TRUE(saw_delta) << got.substr(0, 2000);
}

TEST(Server, TooManyStreamsGet503) {
  Running s;  // max_streams = 3
  std::vector<std::thread> ts;
  std::atomic<bool> stop{false};
  for (int i = 0; i < 3; ++i)
    ts.emplace_back([&] {
      auto c = s.client();
      c.Get("/api/events", [&](const char*, size_t) { return !stop.load(); });
    });
  for (int i = 0; i < 100 && s.srv->stats().streams_open < 3; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_EQ(s.srv->stats().streams_open, 3);
  auto c = s.client();
  auto r = c.Get("/api/events");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 503);
  stop = true;
  s.obs.on_attentiveness(att(1, 1, Level::Semi), 1);  // wakes the streams so they notice
  for (auto& t : ts) t.join();
  EXPECT_TRUE(s.alive());
}

TEST(Server, BindsLoopbackByDefaultAndRefusesABusyPort) {
  ServerOptions o;
  EXPECT_EQ(o.bind, "127.0.0.1");
  Running s;
  Observer obs;
  ServerOptions busy;
  busy.port = s.srv->port();
  Server second(obs, busy);
  EXPECT_THROW(second.start(), StartupError);
}
