// With http_connections.cpp, the one file that includes httplib.h (see http.h for the contracts it keeps).
#include "http.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <cstdio>
#include <fstream>
#include <regex>
#include <set>
#include <thread>

#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "base/parse.h"
#include "http_connections.h"
#include "storage.h"

namespace btf::server {
namespace {

// The error body for a status the library produced by itself (no route, a body over the cap, ...).
std::pair<std::string, std::string> library_error(int status, const httplib::Request& req) {
    switch (status) {
    case 400: return {"bad_request", "the request could not be parsed or its body could not be read"};
    case 404: return {"not_found", "no route " + req.method + " " + req.path};
    case 413: return {"payload_too_large", "the request body is larger than the server accepts"};
    case 414: return {"uri_too_long", "the request line is too long"};
    case 416: return {"range_not_satisfiable", "the requested range is not satisfiable"};
    default: return {"http_" + std::to_string(status), "the request was refused with status " + std::to_string(status)};
    }
}

Request make_request(const httplib::Request& req, Request::BodyReader reader) {
    std::vector<std::pair<std::string, std::string>> headers, query;
    for (const auto& [name, value] : req.headers) headers.emplace_back(ascii_lower(name), value);
    for (const auto& [name, value] : req.params) query.emplace_back(name, value);
    std::vector<std::string> captures;
    for (std::size_t i = 1; i < req.matches.size(); ++i) captures.push_back(req.matches[i].str());
    return Request(req.method, req.path, std::move(headers), std::move(query), std::move(captures), std::move(reader));
}

// Whether every range asked for overlaps a file of `size` bytes; ranges reaching past the end are cut
// at it (RFC 9110 14.1.2). The library (0.11.4) does neither: it answers an unsatisfiable range as a
// 200 with a wrapped-around Content-Length, and a range past the end with a Content-Length past it.
bool fit_ranges_to_file(httplib::Ranges& ranges, uint64_t size) {
    const auto n = ssize_t(size);
    for (auto& [first, last] : ranges) {
        if (first < 0) {  // the last `last` bytes
            if (last <= 0) return false;
            last = std::min(last, n);
        } else {
            if (first >= n || (last >= 0 && last < first)) return false;
            if (last >= n) last = n - 1;
        }
    }
    return true;
}

// Ranges apply to file responses only, and one range at most (RFC 9110 lets a server ignore Range):
// the library would cut any other body, error bodies included, or answer several ranges as
// multipart/byteranges, which no client here asks for. The library's Request is the server's own
// non-const object, handed to handlers as const: clearing its ranges is how a handler declines them.
void decline_ranges(const httplib::Request& req) { const_cast<httplib::Request&>(req).ranges.clear(); }

using HeaderList = std::vector<std::pair<std::string, std::string>>;

void write_response(const httplib::Request& req, Response r, httplib::Response& res, const HeaderList& common) {
    if (r.file.empty() || r.status != 200 || req.ranges.size() > 1) decline_ranges(req);
    if (!req.ranges.empty()) {
        std::error_code ec;
        const uint64_t size = std::filesystem::file_size(r.file, ec);
        if (!ec && !fit_ranges_to_file(const_cast<httplib::Request&>(req).ranges, size)) {
            Response refusal = Response::error(HttpError(
                416, "range_not_satisfiable", cat("the range '", req.get_header_value("Range"), "' lies outside the ", size, " bytes of the file"),
                {{"bytes", size}}));
            refusal.headers.emplace_back("Content-Range", cat("bytes */", size));
            decline_ranges(req);
            r = std::move(refusal);
        }
    }
    res.status = r.status;
    for (const auto& [name, value] : common) res.set_header(name, value);
    for (const auto& [name, value] : r.headers) res.set_header(name, value);
    if (r.close_connection) res.set_header("Connection", "close");
    if (r.stream) {
        auto stream = r.stream;
        res.set_chunked_content_provider(r.content_type, [stream](std::size_t, httplib::DataSink& sink) {
            stream([&sink](std::string_view text) { return sink.is_writable() && sink.write(text.data(), text.size()); });
            sink.done();
            return true;
        });
        return;
    }
    if (r.file.empty()) {
        if (r.content_type.empty()) res.body = r.body;  // no body (304)
        else res.set_content(r.body, r.content_type);
        return;
    }
    // The file streamed in pieces, never held whole. The library serves Range requests of it (206
    // with Content-Range, 416) when the status is left to it.
    if (r.status == 200) res.status = -1;
    struct Source {
        std::ifstream in;
        std::vector<char> buffer = std::vector<char>(std::size_t{64} << 10);
    };
    auto source = std::make_shared<Source>();
    source->in.open(r.file, std::ios::binary);
    std::error_code ec;
    const auto size = std::filesystem::file_size(r.file, ec);
    if (!source->in || ec) {
        res.status = 500;
        res.set_content(json_text(error_json("internal", cat("cannot read ", r.file.string()))), "application/json");
        return;
    }
    res.set_content_provider(
        std::size_t(size), r.content_type, [source](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
            const std::size_t n = std::min(length, source->buffer.size());
            source->in.seekg(std::streamoff(offset));
            source->in.read(source->buffer.data(), std::streamsize(n));
            return source->in.gcount() == std::streamsize(n) && sink.write(source->buffer.data(), n);
        });
}

// Runs a handler so that nothing escapes: HttpError is its own response, anything else a 500.
Response invoke(const HttpServer::Handler& handler, Request& request) {
    Response response;
    try {
        response = handler(request);
    } catch (const HttpError& e) {
        response = Response::error(e);
    } catch (const std::exception& e) {  // the data folder's disk full (a database write, say): 507, else 500
        response = says_storage_is_full(e.what()) ? Response::json(507, error_json("insufficient_storage", e.what()))
                                                  : Response::json(500, error_json("internal", e.what()));
    } catch (...) {
        response = Response::json(500, error_json("internal", "unknown exception"));
    }
    // An unread body would be taken for the next request on this connection.
    if (!request.body_consumed()) response.close_connection = true;
    return response;
}

}  // namespace

std::string json_text(const nlohmann::json& value, int indent) {
    return value.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

nlohmann::json error_json(std::string_view code, std::string_view message, const nlohmann::json& details) {
    return {{"error", {{"code", code}, {"message", message}, {"details", details.is_null() ? nlohmann::json::object() : details}}}};
}

Response Response::json(int status, const nlohmann::json& value) {
    Response r;
    r.status = status;
    r.body = json_text(value, 1) + "\n";
    return r;
}

Response Response::no_content() {
    Response r;
    r.status = 204;
    r.content_type.clear();
    return r;
}

Response Response::error(const HttpError& e) { return json(e.status(), error_json(e.code(), e.what(), e.details())); }

Request::Request(std::string method, std::string path, std::vector<std::pair<std::string, std::string>> headers,
                 std::vector<std::pair<std::string, std::string>> query, std::vector<std::string> captures, BodyReader reader)
    : method_(std::move(method)),
      path_(std::move(path)),
      headers_(std::move(headers)),
      query_(std::move(query)),
      captures_(std::move(captures)),
      reader_(std::move(reader)) {}

const std::string& Request::capture(std::size_t index) const {
    require(index < captures_.size(), "route capture ", index, " does not exist for ", path_);
    return captures_[index];
}

std::optional<std::string> Request::header(std::string_view name) const {
    const std::string key = ascii_lower(name);
    for (const auto& [n, v] : headers_)
        if (n == key) return v;
    return std::nullopt;
}

std::optional<std::string> Request::query(std::string_view name) const {
    for (const auto& [n, v] : query_)
        if (n == name) return v;
    return std::nullopt;
}

std::optional<uint64_t> Request::content_length() const {
    const auto value = header("Content-Length");
    if (!value) return std::nullopt;
    const auto n = parse_number<uint64_t>(*value);
    if (!n) throw HttpError(400, "bad_request", cat("Content-Length '", *value, "' is not a number"));
    return n;
}

bool Request::has_body() const {
    if (const auto te = header("Transfer-Encoding"); te && ascii_lower(*te).find("chunked") != std::string::npos) return true;
    const auto value = header("Content-Length");
    if (!value) return false;
    const auto n = parse_number<uint64_t>(*value);
    return !n || *n > 0;  // one that is not a number: there may be a body (and content_length() refuses it)
}

bool Request::read_body(const BodySink& sink) {
    if (!has_body()) return body_complete_ = true;
    require(!body_started_, "the body of ", method_, " ", path_, " is read twice");
    body_started_ = true;
    body_complete_ = reader_ && reader_(sink);
    return body_complete_;
}

std::string Request::body(std::size_t max_bytes) {
    const nlohmann::json limit = {{"max_bytes", max_bytes}};
    if (const auto n = content_length(); n && *n > max_bytes)
        throw HttpError(413, "payload_too_large", cat("the body of ", *n, " bytes is over the ", max_bytes, " bytes accepted here"), limit);
    std::string out;
    bool over = false;
    const bool complete = read_body([&](const char* data, std::size_t size) {
        if (out.size() + size > max_bytes) {
            over = true;
            return false;
        }
        out.append(data, size);
        return true;
    });
    if (over) throw HttpError(413, "payload_too_large", cat("the body is over the ", max_bytes, " bytes accepted here"), limit);
    if (!complete) throw HttpError(400, "bad_request", "the request body could not be read in full");
    return out;
}

namespace {

// A whole HTTP response that closes its connection, for the answers the connection layer gives before
// any request is parsed (http_connections.h): the one JSON error shape.
std::string closing_response(int status, std::string_view reason, const nlohmann::json& error, std::string_view extra_headers = "") {
    const std::string body = json_text(error, 1) + "\n";
    return cat("HTTP/1.1 ", status, " ", reason, "\r\nContent-Type: application/json\r\nContent-Length: ", body.size(), "\r\n", extra_headers,
               "Connection: close\r\n\r\n", body);
}

ConnectionLimits connection_limits(const HttpLimits& limits) {
    ConnectionLimits c;
    c.threads = std::max<std::size_t>(1, limits.threads);
    c.waiting = limits.waiting_connections;
    c.header_timeout = limits.header_timeout;
    c.refusal = closing_response(503, "Service Unavailable",
                                 error_json("overloaded",
                                            cat("the server is serving ", c.threads, " connections and ", c.waiting,
                                                " more are waiting: try again in a moment"),
                                            {{"connections", c.threads}, {"waiting", c.waiting}}),
                                 "Retry-After: 1\r\n");
    c.timeout_response = closing_response(
        408, "Request Timeout",
        error_json("request_timeout", cat("the request line and headers did not arrive within ", limits.header_timeout.count(), " ms"),
                   {{"header_timeout_ms", limits.header_timeout.count()}}));
    return c;
}

}  // namespace

struct HttpServer::Impl {
    explicit Impl(const HttpLimits& limits) : server(connection_limits(limits)) {}
    GuardedServer server;
    std::size_t listen_backlog = 0;
    std::vector<std::pair<std::string, std::regex>> routes;  // method and path pattern of each route
    Gate gate;
    HeaderList common_headers;
    std::atomic<bool> serving{false}, stop_requested{false};
};

HttpServer::HttpServer(const HttpLimits& limits) : impl_(std::make_unique<Impl>(limits)) {
    httplib::Server& s = impl_->server;
    s.set_payload_max_length(limits.max_body_bytes);
    s.set_read_timeout(std::time_t(limits.read_timeout.count()), 0);
    s.set_write_timeout(std::time_t(limits.write_timeout.count()), 0);
    s.set_keep_alive_timeout(std::time_t(limits.keep_alive_timeout.count()));
    s.set_keep_alive_max_count(limits.keep_alive_max_requests);
    s.set_idle_interval(0, 0);
    s.set_tcp_nodelay(true);
    impl_->listen_backlog = limits.listen_backlog;

    // The gate: before routing, so that a refused request's body is never read. The same check
    // answers "Expect: 100-continue", so that a refused client does not send its body at all.
    auto refuse = [this](const httplib::Request& req, httplib::Response& res) {
        std::optional<Response> refusal;
        try {
            // A body whose length two headers tell differently (RFC 9112 §6.3: unrecoverable; a proxy
            // in front may have framed it the other way) is refused before it is read.
            const auto lengths = req.headers.equal_range("Content-Length");
            for (auto it = lengths.first; it != lengths.second; ++it)
                if (it->second != lengths.first->second)
                    throw HttpError(400, "ambiguous_length", cat("two Content-Length headers disagree (", lengths.first->second, " and ",
                                                                 it->second, "): send one"));
            if (lengths.first != lengths.second && req.has_header("Transfer-Encoding"))
                throw HttpError(400, "ambiguous_length", "both Content-Length and Transfer-Encoding: send one");
            if (impl_->gate) refusal = impl_->gate(make_request(req, {}));
        } catch (const HttpError& e) {
            refusal = Response::error(e);
        } catch (const std::exception& e) {
            refusal = Response::json(500, error_json("internal", e.what()));
        }
        if (!refusal) return false;
        refusal->close_connection = true;
        write_response(req, *refusal, res, impl_->common_headers);
        return true;
    };
    s.set_pre_routing_handler([this, refuse](const httplib::Request& req, httplib::Response& res) {
        if (refuse(req, res)) return httplib::Server::HandlerResponse::Handled;
        // A known path with a method it does not serve: 405 naming the ones it does (the library
        // would say 404, or 400 for methods it does not route at all, like TRACE).
        const std::string allowed = allowed_methods(req.path);
        if (allowed.empty() || served(req.method, req.path)) return httplib::Server::HandlerResponse::Unhandled;
        Response refusal = Response::error(HttpError(405, "method_not_allowed", cat(req.method, " is not served at ", req.path, " (", allowed, " are)"),
                                                     {{"allow", allowed}}));
        refusal.headers.emplace_back("Allow", allowed);
        refusal.close_connection = req.has_header("Content-Length") || req.has_header("Transfer-Encoding");  // its body is not read
        write_response(req, std::move(refusal), res, impl_->common_headers);
        return httplib::Server::HandlerResponse::Handled;
    });
    s.set_expect_100_continue_handler([refuse](const httplib::Request& req, httplib::Response& res) {
        return refuse(req, res) ? res.status : 100;
    });
    s.set_error_handler(httplib::Server::HandlerWithResponse([this](const httplib::Request& req, httplib::Response& res) {
        if (res.status != 206) decline_ranges(req);
        if (!res.body.empty() || res.content_provider_) return httplib::Server::HandlerResponse::Unhandled;
        for (const auto& [name, value] : impl_->common_headers) res.set_header(name, value);
        // A method the library does not know (QUERY, PROPFIND, ...) is refused as 400 while the request
        // line is read, before even its path is kept: a 405 naming every method this server serves.
        static const std::set<std::string> library_methods = {"GET", "HEAD", "POST", "PUT", "DELETE", "OPTIONS", "PATCH", "PRI", "TRACE", "CONNECT"};
        if (res.status == 400 && !req.method.empty() && !library_methods.count(req.method)) {
            std::string allowed;
            for (const auto& [method, pattern] : impl_->routes)
                if (allowed.find(method) == std::string::npos) allowed += (allowed.empty() ? "" : ", ") + method;
            res.status = 405;
            res.set_header("Allow", allowed);
            res.set_header("Connection", "close");
            res.set_content(json_text(error_json("method_not_allowed", cat(req.method, " is not a method this server serves (", allowed, " are)"),
                                                 {{"allow", allowed}}),
                                      1) +
                                "\n",
                            "application/json");
            return httplib::Server::HandlerResponse::Handled;
        }
        const auto [code, message] = library_error(res.status, req);
        res.set_content(json_text(error_json(code, message), 1) + "\n", "application/json");
        return httplib::Server::HandlerResponse::Handled;
    }));
    s.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
        std::string message = "unknown exception";
        try {
            if (ep) std::rethrow_exception(ep);
        } catch (const std::exception& e) {
            message = e.what();
        } catch (...) {
        }
        res.status = 500;
        res.set_content(json_text(error_json("internal", message), 1) + "\n", "application/json");
    });
    s.set_logger([](const httplib::Request& req, const httplib::Response& res) {
        std::fprintf(stderr, "btf-server: %s %s -> %d\n", req.method.c_str(), req.path.c_str(),
                     GuardedServer::request_timed_out() ? 408 : res.status);
    });
}

HttpServer::~HttpServer() = default;

std::string HttpServer::allowed_methods(const std::string& path) const {
    std::string allowed;
    for (const auto& [method, pattern] : impl_->routes)
        if (std::regex_match(path, pattern) && allowed.find(method) == std::string::npos) allowed += (allowed.empty() ? "" : ", ") + method;
    return allowed;
}

bool HttpServer::served(const std::string& method, const std::string& path) const {
    for (const auto& [m, pattern] : impl_->routes)
        if ((m == method || (m == "GET" && method == "HEAD")) && std::regex_match(path, pattern)) return true;
    return false;
}

void HttpServer::route(std::string_view method, const std::string& pattern, Handler handler) {
    httplib::Server& s = impl_->server;
    impl_->routes.emplace_back(std::string(method), std::regex(pattern));
    if (method == "GET") {
        s.Get(pattern, [this, handler](const httplib::Request& req, httplib::Response& res) {
            Request request = make_request(req, [](const Request::BodySink&) { return false; });  // GET bodies are not read
            write_response(req, invoke(handler, request), res, impl_->common_headers);
        });
    } else if (method == "POST" || method == "DELETE") {
        auto with_reader = [this, handler](const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader) {
            Request request = make_request(req, [&reader](const Request::BodySink& sink) {
                return reader([&sink](const char* data, std::size_t size) { return sink(data, size); });
            });
            write_response(req, invoke(handler, request), res, impl_->common_headers);
        };
        if (method == "POST") s.Post(pattern, with_reader);
        else s.Delete(pattern, with_reader);
    } else {
        fail("HttpServer::route: unsupported method ", method);
    }
}

void HttpServer::set_gate(Gate gate) { impl_->gate = std::move(gate); }

void HttpServer::set_common_headers(std::vector<std::pair<std::string, std::string>> headers) {
    impl_->common_headers = std::move(headers);
}

namespace {

// The library (0.11.4) listens with a backlog of 5, fixed at its build: more clients connecting at
// once than that have their SYNs dropped and retry a second later. Linux lets listen() be called
// again on a listening socket to change its backlog; the library does not expose its socket, so it is
// found among this process's descriptors: the one listening on `port`.
void widen_listen_backlog(int port, int backlog) {
    for (int fd = 0; fd < 4096; ++fd) {
        int listening = 0;
        socklen_t size = sizeof listening;
        if (getsockopt(fd, SOL_SOCKET, SO_ACCEPTCONN, &listening, &size) != 0 || !listening) continue;
        sockaddr_storage address{};
        socklen_t length = sizeof address;
        if (getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) continue;
        const int bound = address.ss_family == AF_INET    ? ntohs(reinterpret_cast<const sockaddr_in*>(&address)->sin_port)
                          : address.ss_family == AF_INET6 ? ntohs(reinterpret_cast<const sockaddr_in6*>(&address)->sin6_port)
                                                          : -1;
        if (bound == port) ::listen(fd, backlog);
    }
}

}  // namespace

int HttpServer::bind(const std::string& host, int port) {
    httplib::Server& s = impl_->server;
    const int bound = port == 0 ? s.bind_to_any_port(host) : (s.bind_to_port(host, port) ? port : -1);
    require(bound > 0, "cannot listen on ", host, ":", port, " (address in use, or not an address of this machine)");
    widen_listen_backlog(bound, int(impl_->listen_backlog));
    return bound;
}

void HttpServer::serve() {
    impl_->serving = true;
    if (!impl_->stop_requested) impl_->server.listen_after_bind();
    impl_->serving = false;
}

void HttpServer::serve_connection(int fd) { impl_->server.serve_accepted(fd); }

void HttpServer::stop() {
    impl_->stop_requested = true;
    // The library's stop() does nothing until its loop runs: wait for it when serve() has just begun.
    for (int i = 0; i < 5000 && impl_->serving && !impl_->server.is_running(); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    impl_->server.stop();
}

}  // namespace btf::server
