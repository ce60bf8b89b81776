#include "web.h"

#include <algorithm>
#include <cctype>
#include <string_view>

#include "base/error.h"
#include "base/parse.h"
#include "digest.h"
#include "state.h"
#include "token.h"
#include "web_assets.h"  // generated from server/web/ (server/CMakeLists.txt)

namespace btf::server {
namespace {

constexpr std::string_view kCookie = "btf_session";
constexpr std::size_t kMaxSignInBytes = 4096;

// The value of cookie `name` in a Cookie header ("a=1; btf_session=...; b=2"); nullopt when absent.
std::optional<std::string> cookie_value(const Request& request, std::string_view name) {
    const auto header = request.header("Cookie");
    if (!header) return std::nullopt;
    std::string_view rest = *header;
    while (!rest.empty()) {
        const std::size_t end = std::min(rest.find(';'), rest.size());
        std::string_view pair = rest.substr(0, end);
        rest.remove_prefix(std::min(end + 1, rest.size()));
        while (!pair.empty() && pair.front() == ' ') pair.remove_prefix(1);
        const std::size_t equals = pair.find('=');
        if (equals != std::string_view::npos && pair.substr(0, equals) == name) return std::string(pair.substr(equals + 1));
    }
    return std::nullopt;
}

bool over_https(const Request& request) {
    const auto proto = request.header("X-Forwarded-Proto");
    return proto && ascii_lower(*proto) == "https";
}

std::string session_cookie(const Request& request, const std::string& value, long max_age_seconds) {
    return cat(kCookie, "=", value, "; Path=/; HttpOnly; SameSite=Strict; Max-Age=", max_age_seconds, over_https(request) ? "; Secure" : "");
}

// Refuses a request that another site's page made (a forged form or fetch): its Origin, where the
// browser sends one, must be this server's (the Host it was asked as), and Sec-Fetch-Site, where sent,
// same-origin or none (typed by the user).
void check_same_origin(const Request& request) {
    auto refuse = [](const std::string& why) { throw HttpError(403, "cross_site_request", cat("refused: ", why), {{"header", "Origin"}}); };
    if (const auto site = request.header("Sec-Fetch-Site"); site && *site != "same-origin" && *site != "none")
        refuse(cat("the request came from another site (Sec-Fetch-Site: ", *site, ")"));
    if (const auto origin = request.header("Origin")) {
        const auto host = request.header("Host");
        if (!host || (*origin != "http://" + *host && *origin != "https://" + *host))
            refuse(cat("the request came from ", *origin, ", not from this server's pages (", host ? *host : std::string("no Host"), ")"));
    }
}

// A built-in file as the response. Pages are not stored (they are the signed-in view); the
// application's files are revalidated (they change with the server, never between its starts).
Response page(const WebAsset& asset, const char* cache_control = "no-store") {
    Response response;
    response.content_type = std::string(asset.type);
    response.body.assign(reinterpret_cast<const char*>(asset.data), asset.size);
    response.headers.emplace_back("Cache-Control", cache_control);
    return response;
}

const WebAsset* find_asset(std::string_view name) {
    for (const WebAsset& asset : kWebAssets)
        if (asset.name == name) return &asset;
    return nullptr;
}

const WebAsset& required_asset(std::string_view name) {
    const WebAsset* asset = find_asset(name);
    if (!asset) fail("the dashboard's ", name, " is not built into the server");
    return *asset;
}

Response sign_in(Request& request, Sessions& sessions, const std::string& token) {
    check_same_origin(request);
    if (const auto type = request.header("Content-Type"); !type || ascii_lower(*type).rfind("application/json", 0) != 0)
        throw HttpError(415, "unsupported_media_type", "sign in with a JSON body {\"token\": \"...\"} (Content-Type: application/json)");
    const nlohmann::json body = nlohmann::json::parse(request.body(kMaxSignInBytes), nullptr, false);
    if (!body.is_object() || !body.contains("token") || !body["token"].is_string())
        throw HttpError(400, "invalid_request", "the body must be {\"token\": \"<the server's token>\"}", {{"field", "token"}});
    if (!constant_time_equal(body["token"].get<std::string>(), token))
        throw HttpError(401, "wrong_token", "the token is wrong (it is in the server's token file, DATA_DIR/token)", {{"field", "token"}});
    const Sessions::Created created = sessions.create();
    Response response = Response::no_content();
    response.headers.emplace_back("Set-Cookie", session_cookie(request, created.id, long(sessions.lifetime().count())));
    response.headers.emplace_back("Cache-Control", "no-store");
    return response;
}

Response sign_out(Request& request, Sessions& sessions) {
    if (const auto id = cookie_value(request, kCookie)) sessions.end(*id);
    Response response = Response::no_content();
    response.headers.emplace_back("Set-Cookie", session_cookie(request, "", 0));
    response.headers.emplace_back("Cache-Control", "no-store");
    return response;
}

}  // namespace

Caller identify_caller(const Request& request, const std::string& token, Sessions& sessions) {
    Caller caller;
    if (const auto authorization = request.header("Authorization")) {
        const auto credentials = bearer_credentials(*authorization);
        if (credentials && constant_time_equal(*credentials, token)) caller.kind = Caller::Kind::bearer;
        else caller.refusal = "the bearer token is wrong";
        return caller;  // a wrong token is not rescued by a cookie beside it
    }
    if (const auto id = cookie_value(request, kCookie)) {
        caller.session = sessions.find(*id);
        if (caller.session) caller.kind = Caller::Kind::session;
        else caller.refusal = "the session has ended (signed out or expired): sign in again";
        return caller;
    }
    caller.refusal = "this route needs an Authorization: Bearer <token> header, or a session (sign in at /sign-in)";
    return caller;
}

void check_session_request(const Request& request, const Sessions::Session& session) {
    check_same_origin(request);
    const auto csrf = request.header("X-CSRF-Token");
    if (!csrf || !constant_time_equal(*csrf, session.csrf))
        throw HttpError(403, "csrf_token_missing",
                        csrf ? "the X-CSRF-Token header is not this session's" : "a request that changes state needs the session's X-CSRF-Token header (GET /session)",
                        {{"header", "X-CSRF-Token"}});
}

bool is_web_path(const std::string& path) {
    return path == "/" || path == "/sign-in" || path == "/sign-out" || path == "/session" || path.rfind("/app/", 0) == 0;
}

std::optional<Response> web_gate(const Request& request, const Caller& caller) {
    const std::string& path = request.path();
    if (path == "/sign-in" || path.rfind("/app/", 0) == 0) return std::nullopt;
    const bool signed_in = caller.kind == Caller::Kind::session || caller.kind == Caller::Kind::bearer;
    if (path == "/") {
        if (caller.kind == Caller::Kind::session) return std::nullopt;
        Response redirect;
        redirect.status = 303;
        redirect.content_type = "text/plain";
        redirect.body = "sign in at /sign-in\n";
        redirect.headers.emplace_back("Location", "/sign-in");
        redirect.headers.emplace_back("Cache-Control", "no-store");
        return redirect;
    }
    if (caller.kind != Caller::Kind::session) {
        // Sign-out without a live session still clears the cookie: nothing to refuse.
        if (path == "/sign-out" && !signed_in) return std::nullopt;
        return Response::error(HttpError(401, "unauthorized", caller.kind == Caller::Kind::bearer ? "this route is for signed-in browsers" : caller.refusal));
    }
    if (request.method() == "POST") check_session_request(request, *caller.session);
    return std::nullopt;
}

const std::vector<std::pair<std::string, std::string>>& security_headers() {
    static const std::vector<std::pair<std::string, std::string>> headers = {
        {"Content-Security-Policy",
         "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob:; connect-src 'self'; "
         "form-action 'self'; frame-ancestors 'none'; base-uri 'none'"},
        {"X-Content-Type-Options", "nosniff"},
        {"X-Frame-Options", "DENY"},
        {"Referrer-Policy", "no-referrer"},
        {"Cross-Origin-Opener-Policy", "same-origin"},
    };
    return headers;
}

void add_web_routes(HttpServer& http, Sessions& sessions, const std::string& token) {
    http.route("GET", "/", [](Request&) { return page(required_asset("index.html")); });
    http.route("GET", "/sign-in", [](Request&) { return page(required_asset("sign-in.html")); });
    http.route("POST", "/sign-in", [&sessions, token](Request& request) { return sign_in(request, sessions, token); });
    http.route("POST", "/sign-out", [&sessions](Request& request) { return sign_out(request, sessions); });
    http.route("GET", "/session", [&sessions](Request& request) {
        const auto id = cookie_value(request, kCookie);
        const auto session = id ? sessions.find(*id) : std::nullopt;
        if (!session) throw HttpError(401, "unauthorized", "no session: sign in at /sign-in");
        Response response = Response::json(200, {{"csrf", session->csrf}, {"expires_at", utc_time(session->expires)}});
        response.headers.emplace_back("Cache-Control", "no-store");
        return response;
    });
    http.route("GET", "/app/([A-Za-z0-9_.-]+)", [](Request& request) {
        const WebAsset* asset = find_asset(request.capture(0));
        if (!asset) throw HttpError(404, "not_found", cat("the dashboard has no file '", request.capture(0), "'"));
        return page(*asset, "no-cache");
    });
}

}  // namespace btf::server
