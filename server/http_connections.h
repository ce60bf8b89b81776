// The connections of the HTTP layer: how many the server takes at once, and how long a request's
// headers may take. cpp-httplib 0.11.4 bounds neither: its thread pool queues every accepted
// connection without limit, and its read timeout is per read, so a client sending a byte every few
// seconds holds a thread for ever (issue 21: 200 half-sent headers made the server unreachable for
// 60-100 s). Private to the HTTP layer: only http.cpp includes this (and with it httplib.h).
//
// Contracts:
//   - At most `threads` connections are served at once and at most `waiting` more wait for a
//     thread; a connection beyond those is answered at once, from the accepting thread, with
//     `refusal` (a whole HTTP response: 503 with Retry-After) and closed gracefully (its request is
//     read and dropped for up to 2 s so that the client gets the answer rather than a reset).
//   - A request's line and headers must arrive within `header_timeout`: counted from the moment
//     the connection was accepted (its wait for a thread included) for its first request, and from
//     the request's first byte for the following ones on a kept-alive connection. Otherwise the
//     connection gets `timeout_response` (408) and is closed. Bodies and responses keep the
//     per-operation read and write timeouts of httplib::Server.
//   - A header field sent with an empty value ("Name:") reaches the routes as present and empty
//     (the library's parser drops it).
//   - A kept-alive connection waits at most the keep-alive timeout for its next request, and
//     stops waiting when the server stops.
#pragma once

#include <chrono>
#include <cstddef>
#include <string>

#include <httplib.h>

namespace btf::server {

struct ConnectionLimits {
    std::size_t threads = 64;  // at least 1
    std::size_t waiting = 64;
    std::chrono::milliseconds header_timeout{10000};
    std::string refusal;           // the whole response to a connection over the cap
    std::string timeout_response;  // the whole response to headers that missed the deadline
};

// An httplib::Server whose connections are admitted and read under ConnectionLimits. It overrides
// the library's per-connection loop (as the library's own SSLServer does) and installs its own task
// queue; set every other option on it as on httplib::Server.
class GuardedServer : public httplib::Server {
public:
    explicit GuardedServer(ConnectionLimits limits);
    ~GuardedServer() override;

    // Serves `sock` on the calling thread as a connection accepted now (HttpServer::serve_connection).
    void serve_accepted(socket_t sock);

    // On a serving thread, in the library's logger: whether the request being logged was cut at
    // its header deadline (the library logs the 400 it could not send; the client got 408).
    static bool request_timed_out();

private:
    bool process_and_close_socket(socket_t sock) override;

    ConnectionLimits limits_;
};

}  // namespace btf::server
