// The server's own bounds on connections (server/http_connections.h; issue 21: 200 half-sent headers
// or 70 dripping connections made the server unreachable for 60-100 s, since the library queued every
// connection and timed each read, not the request): a connection beyond the threads and the places
// waiting is refused at once (503), and a request whose headers take longer than --header-timeout is
// cut with 408, however steadily its bytes drip in. Against the real btf-server.
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server_process.h"
#include "test_support.h"

namespace btf {
namespace {
using Clock = std::chrono::steady_clock;
using nlohmann::json;
using ::testing::HasSubstr;
using ::testing::StartsWith;

const std::string kHalfHeader = "GET /health HTTP/1.1\r\nHost: x\r\nX-Slow: ";
const std::string kHealth = "GET /health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n";

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The JSON body of a raw response.
json body_of(const std::string& response) {
    const auto at = response.find("\r\n\r\n");
    return at == std::string::npos ? json() : json::parse(response.substr(at + 4), nullptr, false);
}

TEST(ServerConnections, OverflowIsRefusedAtOnceAndSlowHeadersAreCutAtTheirDeadline) {
    test::TempDir dir;
    test::ServerProcess server(dir / "data", {"--http-threads", "2", "--header-timeout", "2"});
    ASSERT_TRUE(server.wait_healthy()) << server.log();

    // 2 threads and 2 places waiting, all taken by half-sent headers: connections are held until the
    // server refuses one at once. The server's own count decides, not the test's: a thread may still
    // hold the health check's kept-alive connection for a moment (on a loaded machine the fourth held
    // connection was refused and the probe below, arriving as that thread came free, was served).
    test::HeldConnections slow;
    const Clock::time_point held_at = Clock::now();
    std::string refused_early;
    for (int i = 0; i < 8 && refused_early.empty(); ++i) {
        const int fd = test::hold_connection(server.port(), kHalfHeader);
        ASSERT_GE(fd, 0);
        refused_early = test::read_until_closed(fd, std::chrono::milliseconds(300));
        if (refused_early.empty()) slow.fds.push_back(fd);
        else ::close(fd);
    }
    EXPECT_THAT(refused_early, StartsWith("HTTP/1.1 503 ")) << "eight held connections and none refused";
    EXPECT_GE(slow.fds.size(), 3u) << "2 served and 2 waiting, less at most the one a stale connection holds";
    EXPECT_LE(slow.fds.size(), 4u);

    // The fifth is answered at once, before its request is read: 503, a retry hint, the error shape.
    const Clock::time_point asked = Clock::now();
    const auto [status, refusal] = test::raw_exchange(server.port(), kHealth);
    EXPECT_LT(seconds_since(asked), 1.0);
    EXPECT_EQ(status, 503) << refusal;
    EXPECT_THAT(refusal, HasSubstr("Retry-After: 1\r\n"));
    EXPECT_THAT(refusal, HasSubstr("Connection: close\r\n"));
    EXPECT_EQ(body_of(refusal)["error"]["code"], "overloaded") << refusal;

    // Each slow one (the waiting ones too: the deadline counts from the connection's acceptance) gets
    // 408 at 2 s, far inside the 30 s read timeout that alone bounded it before.
    for (int fd : slow.fds) {
        const std::string answer = test::read_until_closed(fd, std::chrono::seconds(10));
        EXPECT_THAT(answer, StartsWith("HTTP/1.1 408 ")) << answer;
        EXPECT_EQ(body_of(answer)["error"]["code"], "request_timeout") << answer;
    }
    const double cut_after = seconds_since(held_at);
    EXPECT_GT(cut_after, 1.5);
    EXPECT_LT(cut_after, 5.0);
    EXPECT_EQ(test::raw_exchange(server.port(), kHealth).first, 200) << "free again once they are cut";

    // A client that drips a header byte every 200 ms never waits long enough for a read timeout; the
    // deadline cuts it all the same.
    const int drip = test::hold_connection(server.port(), "GET /health HTTP/1.1\r\nX-Drip: ");
    ASSERT_GE(drip, 0);
    slow.fds.push_back(drip);
    const Clock::time_point dripping = Clock::now();
    std::string answer;
    while (answer.empty() && seconds_since(dripping) < 10) {
        if (::send(drip, "x", 1, MSG_NOSIGNAL) != 1) break;
        answer = test::read_until_closed(drip, std::chrono::milliseconds(200));
    }
    EXPECT_THAT(answer, StartsWith("HTTP/1.1 408 ")) << answer;
    EXPECT_GT(seconds_since(dripping), 1.5);
    EXPECT_LT(seconds_since(dripping), 5.0);

    // A client that sends its request and then closes its sending side (HTTP/1.1 allows it) gets its
    // answer: the fuzzer found the layer refusing to write to such a half-closed connection.
    const int half_closed = test::hold_connection(server.port(), kHealth);
    ASSERT_GE(half_closed, 0);
    slow.fds.push_back(half_closed);
    ::shutdown(half_closed, SHUT_WR);
    EXPECT_THAT(test::read_until_closed(half_closed, std::chrono::seconds(5)), StartsWith("HTTP/1.1 200 "));

    // Whole requests are served as before, several on one kept-alive connection.
    httplib::Client client = server.client();
    client.set_keep_alive(true);
    for (int i = 0; i < 3; ++i) {
        const auto r = client.Get("/health");
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 200);
    }
    EXPECT_THAT(server.log(), HasSubstr("GET /health -> 408"));
    EXPECT_THAT(server.log(), ::testing::ContainsRegex("refused [12] connections? \\(503"));  // the fill's last and the probe, in one line or two
}

}  // namespace
}  // namespace btf
