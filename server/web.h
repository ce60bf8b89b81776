// The dashboard: the web application btf-server serves at / (server/web/), its sign-in, and how a
// request is authenticated, by the bearer token (programs) or by a session cookie (browsers).
//
//   GET  /                 the application (session needed: without one, 303 to /sign-in)
//   GET  /sign-in          the sign-in page (no session needed)
//   POST /sign-in          {"token": "..."}: 204 with the session cookie; 401 for a wrong token
//   POST /sign-out         ends the session (cookie and X-CSRF-Token needed): 204, the cookie cleared
//   GET  /session          {"csrf": ..., "expires_at": ...} for the page's state-changing requests
//   GET  /app/NAME         the application's files, built into the server (no session needed: they
//                          hold no data)
//
// Contract:
//   - The session cookie is `btf_session`: HttpOnly, SameSite=Strict, Path=/, Max-Age = the session's
//     lifetime, and Secure where the request came over HTTPS (a proxy in front says so with
//     X-Forwarded-Proto: https). The token is only ever sent in a POST body: never in a URL, never logged.
//   - A request authenticated by the cookie that changes state (POST, DELETE: the API's and sign-out)
//     must carry the session's CSRF token in X-CSRF-Token and must not come from another site
//     (Origin, where sent, names this server's Host; Sec-Fetch-Site, where sent, is same-origin or
//     none): else 403. Sign-in checks the same origin rules (login CSRF).
//   - Every response of this layer carries a strict Content-Security-Policy (scripts, styles, images
//     and connections from this origin only; no inline script, no framing), nosniff, no referrer;
//     pages are not cached.
#pragma once

#include <optional>
#include <string>

#include "http.h"
#include "sessions.h"

namespace btf::server {

// Who sent a request: a program with the bearer token, a browser with a live session, or neither.
struct Caller {
    enum class Kind { anonymous, bearer, session } kind = Kind::anonymous;
    std::optional<Sessions::Session> session;
    std::string refusal;  // anonymous: why ("the bearer token is wrong", "the session has ended: sign in again", ...)
};
Caller identify_caller(const Request& request, const std::string& token, Sessions& sessions);

// Throws HttpError 403 unless a state-changing request authenticated by `session` carries its CSRF
// token and comes from this server's own pages.
void check_session_request(const Request& request, const Sessions::Session& session);

// Whether the path is one of the dashboard's (pages, sign-in, its files), not the API's.
bool is_web_path(const std::string& path);
// The gate's answer for a web path: nullopt lets it through; pages without a session are redirected
// to /sign-in, /session and sign-out without one answer 401.
std::optional<Response> web_gate(const Request& request, const Caller& caller);

// The headers of every response this server gives (the CSP and its companions).
const std::vector<std::pair<std::string, std::string>>& security_headers();

void add_web_routes(HttpServer& http, Sessions& sessions, const std::string& token);

}  // namespace btf::server
