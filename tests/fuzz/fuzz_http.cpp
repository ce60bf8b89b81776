// libFuzzer target for the server's HTTP request handling (issue 21): the bytes given are what a
// client sends on one connection (one request or several, pipelined; any bytes at all). They go
// through a socket pair into the server's own HTTP layer (server/http.h): its connection stream and
// header deadline, cpp-httplib's parser (Debian's build, so not instrumented: crashes in it are
// caught, its coverage is not seen), the gate and a set of routes shaped like the API's (captures,
// a JSON body under a cap, a streamed body, a file with ranges, an event stream, DELETE).
// The contract: whatever arrives, everything written back is a sequence of HTTP/1.1 responses,
// none of them a 500 (an exception that escaped a handler or the layer), and nothing crashes or
// breaks memory bounds (ASan). Built and run by tests/fuzz/run.sh.
#include <sys/socket.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include "http.h"

namespace fs = std::filesystem;
using btf::server::HttpError;
using btf::server::HttpLimits;
using btf::server::HttpServer;
using btf::server::Request;
using btf::server::Response;

namespace {

HttpServer& server() {
    static HttpServer* s = [] {
        HttpLimits limits;
        limits.max_body_bytes = 64 << 10;
        limits.header_timeout = std::chrono::milliseconds(2000);
        limits.read_timeout = std::chrono::seconds(2);
        limits.write_timeout = std::chrono::seconds(2);
        auto* http = new HttpServer(limits);
        const fs::path file = fs::temp_directory_path() / ("btf-fuzz-http-" + std::to_string(::getpid()) + ".bin");
        std::ofstream(file, std::ios::binary) << std::string(3000, 'm');
        http->set_gate([](const Request& r) -> std::optional<Response> {
            if (r.path() == "/health") return std::nullopt;
            if (r.header("authorization") != "Bearer token") throw HttpError(401, "unauthorized", "no token");
            return std::nullopt;
        });
        http->route("GET", "/health", [](Request&) { return Response::json(200, {{"status", "ok"}}); });
        http->route("GET", "/v1/items/([0-9a-f]{1,32})", [](Request& r) {
            return Response::json(200, {{"id", r.capture(0)}, {"q", r.query("q").value_or("")}});
        });
        http->route("POST", "/v1/items", [](Request& r) { return Response::json(201, {{"bytes", r.body(4096).size()}}); });
        http->route("POST", "/v1/uploads", [](Request& r) {
            std::size_t n = 0;
            const bool whole = r.read_body([&](const char*, std::size_t size) { return (n += size) < 32768; });
            return Response::json(whole ? 201 : 413, {{"bytes", n}});
        });
        http->route("DELETE", "/v1/items/([0-9a-f]{1,32})", [](Request&) { return Response::no_content(); });
        http->route("GET", "/v1/file", [file](Request&) {
            Response r;
            r.file = file;
            r.content_type = "application/octet-stream";
            return r;
        });
        http->route("GET", "/v1/events", [](Request&) {
            Response r;
            r.content_type = "text/event-stream";
            r.stream = [](const Response::StreamWrite& write) {
                for (int i = 0; i < 3 && write("data: " + std::to_string(i) + "\n\n"); ++i) {
                }
            };
            return r;
        });
        http->bind("127.0.0.1", 0);  // bound, never listening: the connection loop serves while bound
        return http;
    }();
    return *s;
}

// Every response written back starts a status line; none is a 500.
void check(const std::string& out, const uint8_t* data, std::size_t size) {
    if (out.empty()) return;
    bool bad = out.compare(0, 9, "HTTP/1.1 ") != 0;
    static const std::regex status_line("(^|\r\n)HTTP/1\\.1 500 ");
    bad = bad || std::regex_search(out, status_line);
    if (bad) {
        std::fprintf(stderr, "fuzz_http: bad answer to %zu bytes:\n%.2000s\n", size, out.c_str());
        (void)data;
        std::abort();
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
    int pair[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM, 0, pair) != 0) return 0;
    // The client side: sends the input (in a thread: it may be larger than the socket's buffer while
    // the server answers), then closes its sending side, and reads everything the server writes.
    std::thread client([&] {
        for (std::size_t at = 0; at < size;) {
            const ssize_t n = ::send(pair[0], data + at, size - at, MSG_NOSIGNAL);
            if (n <= 0) break;
            at += std::size_t(n);
        }
        ::shutdown(pair[0], SHUT_WR);
    });
    std::string out;
    std::thread reader([&] {
        char buffer[4096];
        for (ssize_t n; (n = ::recv(pair[0], buffer, sizeof buffer, 0)) > 0;) out.append(buffer, std::size_t(n));
    });
    server().serve_connection(pair[1]);  // closes pair[1]
    client.join();
    reader.join();
    ::close(pair[0]);
    check(out, data, size);
    return 0;
}
