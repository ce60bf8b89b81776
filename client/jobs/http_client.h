// The HTTP side of btf-client's job commands: requests to one btf-server, with its bearer token.
// The only file that includes httplib.h is http_client.cpp (cpp-httplib 0.11.4, Debian's build, whose
// pkg-config flags change its classes' layout).
//
// Every request is one connection (no keep-alive: a command makes a handful). A request that gets no
// HTTP answer at all (refused, unreachable, timed out, cut off) throws ConnectionError naming the
// server's URL; any answer, error statuses included, is returned as an HttpReply.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace btf::client {

using HttpHeaders = std::vector<std::pair<std::string, std::string>>;

// A value percent-encoded for a URL's query (RFC 3986: all but the unreserved characters).
// Hand-written: cpp-httplib 0.11 has an encoder only in its internal namespace.
std::string query_value(std::string_view value);

struct HttpReply {
    int status = 0;
    HttpHeaders headers;
    std::string body;  // empty where a streaming call handed the body to its receiver

    // The first header of that name (case-insensitive); nullopt when absent.
    std::optional<std::string> header(std::string_view name) const;
};

// No HTTP answer: what failed, naming the server's URL.
class ConnectionError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Decides, from the status and headers, whether the body goes to the receiver (true) or is collected
// into HttpReply::body (false: an error body to show).
using ResponseStart = std::function<bool(int status, const HttpHeaders& headers)>;
// Takes a piece of the body; false stops reading (the reply is then returned as it stands).
using BodyReceiver = std::function<bool(std::string_view data)>;
// Called as the body goes out: bytes sent so far, of total.
using UploadProgress = std::function<void(uint64_t sent, uint64_t total)>;

class ServerConnection {
public:
    // url: "http://HOST:PORT" or "https://HOST:PORT" (checked by parse_server_url). token: sent as
    // "Authorization: Bearer <token>" when given.
    ServerConnection(std::string url, std::optional<std::string> token);

    const std::string& url() const { return url_; }

    HttpReply get(const std::string& path, const HttpHeaders& headers = {});
    HttpReply post_json(const std::string& path, const std::string& body);
    HttpReply del(const std::string& path);
    // Streams `file` as the body (its size as Content-Length), reporting progress as it goes.
    HttpReply post_file(const std::string& path, const std::filesystem::path& file, const std::string& content_type,
                        const HttpHeaders& headers, const UploadProgress& progress);
    // A GET whose body is read as it arrives: see ResponseStart and BodyReceiver. `idle_timeout` is the
    // longest wait for the next bytes (an event stream's heartbeats must come more often).
    HttpReply get_streamed(const std::string& path, const HttpHeaders& headers, const ResponseStart& start,
                           const BodyReceiver& receive, std::chrono::seconds idle_timeout = std::chrono::seconds(60));

private:
    std::string url_;
    std::optional<std::string> token_;
};

// "http://HOST:PORT", "https://HOST:PORT", or "HOST:PORT" (http is meant), with an optional trailing
// slash; returns the URL in the first two forms, nullopt for anything else (a path, no host, a bad port).
std::optional<std::string> parse_server_url(std::string_view text);

}  // namespace btf::client
