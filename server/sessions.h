// The dashboard's sign-in sessions (server/web.h): a browser exchanges the server's bearer token for a
// session once, and its HttpOnly cookie then authenticates the page's requests, event streams and
// images, which a browser cannot send a bearer token with.
//
// Contract:
//   - A session id is 32 random bytes (64 hex digits) and is held here only as its SHA-256, so that a
//     lookup compares digests, never the secret itself, and a memory dump reveals no live cookie.
//   - Each session has its own CSRF token (32 random bytes), which state-changing requests authenticated
//     by the cookie must send back in the X-CSRF-Token header (the synchroniser-token pattern, beside
//     the cookie's SameSite=Strict).
//   - A session ends at its expiry (`lifetime` after sign-in; not extended by use) or at sign-out;
//     ended and expired sessions are never found again. At most `max_sessions` are held: a sign-in
//     beyond that ends the session that expires first.
//   - Sessions live in memory: a restart of the server signs every browser out (its bearer token, the
//     only credential, is unchanged, so signing in again is all it takes).
//   - Thread-safe.
#pragma once

#include <chrono>
#include <cstddef>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace btf::server {

class Sessions {
public:
    using Clock = std::chrono::system_clock;
    struct Session {
        std::string csrf;  // the CSRF token
        Clock::time_point expires;
    };
    struct Created {
        std::string id;  // the cookie's value, given out once
        Session session;
    };

    explicit Sessions(std::chrono::seconds lifetime, std::size_t max_sessions = 10000);

    std::chrono::seconds lifetime() const { return lifetime_; }
    Created create(Clock::time_point now = Clock::now());
    // The live session of a cookie's value; nullopt when it is unknown, ended or expired.
    std::optional<Session> find(const std::string& id, Clock::time_point now = Clock::now());
    // Ends the session (sign-out); false when there was none.
    bool end(const std::string& id);
    std::size_t size();

private:
    std::chrono::seconds lifetime_;
    std::size_t max_sessions_;
    std::mutex mutex_;
    std::map<std::string, Session> by_digest_;  // SHA-256 of the id, hex -> session
};

}  // namespace btf::server
