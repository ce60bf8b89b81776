// Slow and idle clients (issue 21: 200 half-sent headers or 70 dripping connections made the server
// unreachable for 60-100 s): the server gives each connection a thread, so a server with N threads is
// full with 2N slow clients (N served, N waiting), refusing the rest (503) until their header deadline
// (tests/server_connections_test.cpp). The answer shipped for a network of slow clients is nginx in
// front (docker/nginx.conf, Debian's nginx-light): it reads whole headers before it connects to the
// server. The test shows both: a server of 8 threads with 20 half-sent headers refuses /health; behind
// the shipped configuration, 200 half-sent headers and 200 idle connections at nginx leave /health
// answering at once, and an upload and a listing pass through it. Skipped where nginx is absent.
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>

#include <chrono>
#include <fstream>
#include <regex>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server_process.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

// GET /health with a client that gives up after `timeout`: the status, 0 when none came in time.
int health_status(int port, std::chrono::seconds timeout) {
    httplib::Client client("127.0.0.1", port);
    client.set_connection_timeout(timeout);
    client.set_read_timeout(timeout);
    const auto r = client.Get("/health");
    return r ? r->status : 0;
}

TEST(Proxy, ShippedNginxConfigurationKeepsTheServerReachableUnderSlowClients) {
    if (test::run_command("command -v nginx || test -x /usr/sbin/nginx").exit_code != 0)
        GTEST_SKIP() << "nginx is not installed (Debian: nginx-light, scripts/install-deps.sh)";
    const std::string nginx = fs::exists("/usr/sbin/nginx") ? "/usr/sbin/nginx" : "nginx";
    test::TempDir dir;
    test::ServerProcess server(dir / "data", {"--http-threads", "8"});
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    const std::string half_header = "GET /health HTTP/1.1\r\nHost: x\r\nX-Slow: ";

    // Directly: 20 half-sent headers take the 8 threads and the 8 places waiting for one: the server
    // answers at once, but only to refuse (503), until their header deadline (10 s) cuts them.
    {
        test::HeldConnections slow;
        for (int i = 0; i < 20; ++i) slow.fds.push_back(test::hold_connection(server.port(), half_header));
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        // A place that wait_healthy's kept-alive connection held while the first ones came (some of them
        // were refused then) is free once it closes: four more take it (it failed so about once in ten).
        for (int i = 0; i < 4; ++i) slow.fds.push_back(test::hold_connection(server.port(), half_header));
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        EXPECT_EQ(health_status(server.port(), std::chrono::seconds(3)), 503) << "the premise: a bare server is full";
    }
    // The server recovers once they go (each thread sees its connection close).
    const auto recovered = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (health_status(server.port(), std::chrono::seconds(2)) != 200 && std::chrono::steady_clock::now() < recovered) {
    }
    ASSERT_EQ(health_status(server.port(), std::chrono::seconds(5)), 200);

    // Behind nginx with the shipped configuration.
    std::string conf;
    {
        std::ifstream in(BTF_NGINX_CONF);
        conf.assign(std::istreambuf_iterator<char>(in), {});
    }
    ASSERT_FALSE(conf.empty()) << BTF_NGINX_CONF;
    const int proxy_port = test::free_port();
    const fs::path prefix = dir / "nginx";
    fs::create_directories(prefix);
    conf = std::regex_replace(conf, std::regex("@LISTEN@"), "127.0.0.1:" + std::to_string(proxy_port));
    conf = std::regex_replace(conf, std::regex("@UPSTREAM@"), "127.0.0.1:" + std::to_string(server.port()));
    conf = std::regex_replace(conf, std::regex("@PREFIX@"), prefix.string());
    conf = std::regex_replace(conf, std::regex("@MAX_BODY@"), "64m");
    test::write_file(prefix / "nginx.conf", conf);
    const pid_t proxy = ::fork();
    if (proxy == 0) {
        const std::string log = (prefix / "nginx.log").string();
        std::freopen(log.c_str(), "w", stderr);
        ::execl(nginx.c_str(), "nginx", "-p", prefix.c_str(), "-c", (prefix / "nginx.conf").c_str(), "-g", "daemon off;", nullptr);
        ::_exit(127);
    }
    struct Stop {
        pid_t pid;
        ~Stop() {
            ::kill(pid, SIGTERM);
            ::waitpid(pid, nullptr, 0);
        }
    } stop{proxy};
    auto nginx_log = [&] { return server.log() + "\nnginx: " + test::read_file(prefix / "nginx.log"); };
    const auto started = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (health_status(proxy_port, std::chrono::seconds(1)) != 200 && std::chrono::steady_clock::now() < started)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ASSERT_EQ(health_status(proxy_port, std::chrono::seconds(5)), 200) << nginx_log();

    test::HeldConnections slow;
    for (int i = 0; i < 200; ++i) slow.fds.push_back(test::hold_connection(proxy_port, half_header));
    for (int i = 0; i < 200; ++i) slow.fds.push_back(test::hold_connection(proxy_port, ""));
    EXPECT_EQ(std::count(slow.fds.begin(), slow.fds.end(), -1), 0) << "nginx accepts them all";
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const auto before = std::chrono::steady_clock::now();
    EXPECT_EQ(health_status(proxy_port, std::chrono::seconds(2)), 200) << nginx_log();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - before).count();
    std::cout << "/health through nginx with 400 slow or idle connections held: " << seconds * 1000 << " ms\n";
    EXPECT_EQ(health_status(server.port(), std::chrono::seconds(2)), 200) << "the server's own threads are free";

    // Real work passes through: an upload streamed on, and the listing.
    const std::vector<Angles> lights = {{0, 0}, {30, 0}, {45, 240}}, views = {{0, 0}, {30, 180}};
    test::write_bonn_dataset(dir / "ds", lights, views, 8, 8, PixelFormat::uint16, test::test_pattern);
    test::zip_folder(dir / "ds", dir / "ds.zip");
    httplib::Client through("127.0.0.1", proxy_port);
    const auto uploaded = through.Post("/v1/datasets", server.auth(), test::read_file(dir / "ds.zip"), "application/zip");
    ASSERT_TRUE(uploaded);
    EXPECT_EQ(uploaded->status, 201) << uploaded->body;
    const auto listed = through.Get("/v1/datasets", server.auth());
    ASSERT_TRUE(listed);
    EXPECT_EQ(json::parse(listed->body).at("datasets").size(), 1u);
}

}  // namespace
}  // namespace btf
