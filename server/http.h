// The server's HTTP layer: a small request / response / router interface over cpp-httplib 0.11.4.
// http.cpp and the connection layer under it (http_connections.h) are the only files that include
// httplib.h; nothing else knows which library serves HTTP.
//
// Contracts:
//   - Handlers return a Response or throw. Nothing escapes into the library: an HttpError becomes its
//     status and the one JSON error shape {"error": {"code", "message", "details"}}, any other
//     exception a 500 in the same shape; so do the library's own refusals (no route: 404, a body over
//     HttpLimits::max_body_bytes: 413, an unparsable request: 400). A known path asked with a method
//     it does not serve is a 405 with Allow.
//   - Range is served for file responses (one range; 416 when it lies outside the file) and
//     ignored for every other response.
//   - The gate runs on every request after its headers are read and before its body is: a request it
//     refuses (a bad token, a body too large) is answered without reading the body. Every answer to a
//     request whose body was not read in full says "Connection: close" (the library would take the
//     unread bytes for the next request).
//   - A body is read only when a handler asks for it (Request::read_body streams it, Request::body
//     reads it whole under a cap). A request without Content-Length and without chunked
//     Transfer-Encoding has no body (RFC 9112 section 6.3); its connection is not read further.
//   - Connections are admitted and timed by http_connections.h: at most HttpLimits::threads served and
//     waiting_connections waiting, a connection beyond them answered 503 (Retry-After: 1) at once
//     without being read; a request whose line and headers take longer than header_timeout gets 408.
//   - Every limit of the library is set explicitly (HttpLimits); the ones fixed when Debian compiled
//     the library are listed in server/README.md.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/error.h"

namespace btf::server {

// A refusal with an HTTP status: `code` is a stable machine-readable word ("invalid_option"),
// `what()` the message for people, `details` anything that helps (the field, the limit).
class HttpError : public Error {
public:
    HttpError(int status, std::string code, const std::string& message, nlohmann::json details = nlohmann::json::object())
        : Error(message), status_(status), code_(std::move(code)), details_(std::move(details)) {}
    int status() const { return status_; }
    const std::string& code() const { return code_; }
    const nlohmann::json& details() const { return details_; }

private:
    int status_;
    std::string code_;
    nlohmann::json details_;
};

struct HttpLimits {
    std::size_t max_body_bytes = std::size_t{1} << 20;  // the largest body of any route (the library's payload cap)
    std::size_t threads = 64;                           // connections served at once
    std::size_t waiting_connections = 64;               // accepted and waiting for a thread; beyond: 503 at once
    std::chrono::milliseconds header_timeout{10000};    // a request's line and headers within this (else 408)
    std::chrono::seconds read_timeout{30};              // longest wait for the next bytes of a request
    std::chrono::seconds write_timeout{30};             // longest wait for the client to take response bytes
    std::chrono::seconds keep_alive_timeout{5};         // an idle kept-alive connection is closed after this
    std::size_t keep_alive_max_requests = 100;          // requests served on one connection at most
    std::size_t listen_backlog = 128;                   // connections waiting to be accepted (the library's: 5)
};

class Request {
public:
    using BodySink = std::function<bool(const char* data, std::size_t size)>;
    using BodyReader = std::function<bool(const BodySink&)>;

    Request(std::string method, std::string path, std::vector<std::pair<std::string, std::string>> headers,
            std::vector<std::pair<std::string, std::string>> query, std::vector<std::string> captures, BodyReader reader);

    const std::string& method() const { return method_; }
    const std::string& path() const { return path_; }
    // The route pattern's groups, in order (an id in the path).
    const std::string& capture(std::size_t index) const;
    // A header's value (names compare case-insensitively); nullopt when absent.
    std::optional<std::string> header(std::string_view name) const;
    std::optional<std::string> query(std::string_view name) const;
    // The announced Content-Length: nullopt when absent; HttpError 400 when it is not a number.
    std::optional<uint64_t> content_length() const;
    // Whether a body follows (Content-Length > 0, or chunked Transfer-Encoding). Does not throw.
    bool has_body() const;

    // Streams the body to `sink` in chunks as it arrives; `sink` returns false to stop reading.
    // Returns true when the whole body was read (an absent body is read at once). Once only: a second
    // call throws. A body not read in full makes the response close the connection.
    bool read_body(const BodySink& sink);
    // The whole body, refused with HttpError 413 when over max_bytes (by its Content-Length before
    // anything is read) and 400 when it cannot be read.
    std::string body(std::size_t max_bytes);
    // Whether the body (if any) has been read in full.
    bool body_consumed() const { return !has_body() || body_complete_; }

private:
    std::string method_, path_;
    std::vector<std::pair<std::string, std::string>> headers_, query_;
    std::vector<std::string> captures_;
    BodyReader reader_;
    bool body_started_ = false, body_complete_ = false;
};

struct Response {
    int status = 200;
    std::string content_type = "application/json";
    std::string body;
    std::vector<std::pair<std::string, std::string>> headers;
    // Non-empty: the body is this file, streamed (Content-Length its size, byte ranges served), and
    // `body` is ignored.
    std::filesystem::path file;
    // Set: the body is what this function writes, sent as it is written (chunked, no Content-Length),
    // on the serving thread, which it holds until it returns: an event stream. `write` returns false
    // once the client has gone; the function should then return.
    using StreamWrite = std::function<bool(std::string_view)>;
    std::function<void(const StreamWrite& write)> stream;
    bool close_connection = false;

    static Response json(int status, const nlohmann::json& value);
    static Response no_content();  // 204, no body, no Content-Type
    static Response error(const HttpError& e);
};

// JSON as text for a response. Strings that are not UTF-8 (a message quoting a client's bytes) get
// U+FFFD in their place: dumping never throws.
std::string json_text(const nlohmann::json& value, int indent = -1);

// The JSON body of an error.
nlohmann::json error_json(std::string_view code, std::string_view message, const nlohmann::json& details = nlohmann::json::object());

class HttpServer {
public:
    using Handler = std::function<Response(Request&)>;
    // Returns a response to refuse the request with (its body unread), or nullopt to let it through.
    using Gate = std::function<std::optional<Response>(const Request&)>;

    explicit HttpServer(const HttpLimits& limits);
    ~HttpServer();
    HttpServer(const HttpServer&) = delete;
    HttpServer& operator=(const HttpServer&) = delete;

    // `pattern`: an ECMAScript regular expression that must match the whole path; its groups are the
    // request's captures. `method`: GET, POST or DELETE. Register every route before serve().
    void route(std::string_view method, const std::string& pattern, Handler handler);
    void set_gate(Gate gate);
    // Headers every response carries (the security headers), before the response's own. Before serve().
    void set_common_headers(std::vector<std::pair<std::string, std::string>> headers);
    // Binds the listening socket; port 0 takes a free one. Returns the port. Throws btf::Error.
    int bind(const std::string& host, int port);
    // Serves until stop(), then returns once every connection has ended.
    void serve();
    // From any thread (a signal's thread included).
    void stop();
    // Serves one connected socket on the calling thread as an accepted connection is served (all but
    // the admission: its header deadline, the parser, the gate, the routes) and closes it. For the
    // HTTP fuzzer (tests/fuzz/fuzz_http.cpp), which feeds its bytes through a socket pair. After bind().
    void serve_connection(int fd);

private:
    // The methods registered for routes matching `path` ("GET, DELETE"; "" when none), and whether
    // `method` is one of them (HEAD is served by GET routes).
    std::string allowed_methods(const std::string& path) const;
    bool served(const std::string& method, const std::string& path) const;

    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace btf::server
