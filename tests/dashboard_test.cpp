// The dashboard's security and its routes (server/web.h) against the real btf-server: pages need a
// session (a redirect to sign-in otherwise), the API a token or a session; sign-in gives an HttpOnly,
// SameSite=Strict cookie and sign-out ends the session on the server; cross-site requests and
// requests without the session's CSRF token are refused; every response carries the CSP. The browser
// end to end (sign in, upload, fit, preview against btf-client render) is tests/dashboard_check.py.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "options/fit_option_table.h"
#include "server_process.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;
using ::testing::Not;
using test::error_code;
using test::ServerProcess;

// The session cookie's value from a sign-in's Set-Cookie ("btf_session=VALUE; ...").
std::string cookie_of(const httplib::Result& r) {
    const std::string set = r->get_header_value("Set-Cookie");
    const std::size_t equals = set.find('='), end = set.find(';');
    return set.substr(equals + 1, end - equals - 1);
}

struct SignedIn {
    std::string cookie, csrf;
    httplib::Headers headers(const std::string& extra_csrf = "\x01") const {
        httplib::Headers h{{"Cookie", "btf_session=" + cookie}};
        h.emplace("X-CSRF-Token", extra_csrf == "\x01" ? csrf : extra_csrf);
        return h;
    }
};

SignedIn sign_in(ServerProcess& server) {
    auto client = server.client();
    const auto r = client.Post("/sign-in", json{{"token", server.token()}}.dump(), "application/json");
    EXPECT_TRUE(r && r->status == 204) << (r ? r->body : "no answer");
    SignedIn s{cookie_of(r), ""};
    const auto session = client.Get("/session", {{"Cookie", "btf_session=" + s.cookie}});
    EXPECT_TRUE(session && session->status == 200);
    s.csrf = json::parse(session->body).at("csrf").get<std::string>();
    return s;
}

class Dashboard : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = new test::TempDir;
        server_ = new ServerProcess(*dir_ / "data");
        ASSERT_TRUE(server_->wait_healthy()) << server_->log();
    }
    static void TearDownTestSuite() {
        delete server_;
        delete dir_;
    }
    static inline test::TempDir* dir_ = nullptr;
    static inline ServerProcess* server_ = nullptr;
};

TEST_F(Dashboard, PagesRedirectToSignInAndTheApiNeedsATokenOrASession) {
    auto client = server_->client();
    const auto page = client.Get("/");
    ASSERT_TRUE(page);
    EXPECT_EQ(page->status, 303);
    EXPECT_EQ(page->get_header_value("Location"), "/sign-in");
    const auto sign_in_page = client.Get("/sign-in");
    ASSERT_TRUE(sign_in_page);
    EXPECT_EQ(sign_in_page->status, 200);
    EXPECT_THAT(sign_in_page->get_header_value("Content-Type"), HasSubstr("text/html"));
    EXPECT_THAT(sign_in_page->body, HasSubstr("id=\"sign-in-form\""));
    const auto script = client.Get("/app/app.js");  // the application's files hold no data
    ASSERT_TRUE(script);
    EXPECT_EQ(script->status, 200);
    EXPECT_THAT(script->get_header_value("Content-Type"), HasSubstr("text/javascript"));
    const auto missing = client.Get("/app/nothing.js");
    ASSERT_TRUE(missing);
    EXPECT_EQ(missing->status, 404);

    const auto api = client.Get("/v1/jobs");
    ASSERT_TRUE(api);
    EXPECT_EQ(api->status, 401);
    const auto stale = client.Get("/v1/jobs", {{"Cookie", "btf_session=" + std::string(64, 'a')}});
    ASSERT_TRUE(stale);
    EXPECT_EQ(stale->status, 401);
    EXPECT_THAT(test::error_message(stale), HasSubstr("session has ended"));
    const auto session = client.Get("/session");
    ASSERT_TRUE(session);
    EXPECT_EQ(session->status, 401);
    // A wrong bearer token is not rescued by a live cookie beside it.
    const SignedIn s = sign_in(*server_);
    const auto both = client.Get("/v1/jobs", {{"Cookie", "btf_session=" + s.cookie}, {"Authorization", "Bearer wrong-wrong-wrong-wrong"}});
    ASSERT_TRUE(both);
    EXPECT_EQ(both->status, 401);
}

TEST_F(Dashboard, SignInGivesAStrictHttpOnlyCookieAndSignOutEndsTheSession) {
    auto client = server_->client();
    const auto wrong = client.Post("/sign-in", json{{"token", "not-the-token"}}.dump(), "application/json");
    ASSERT_TRUE(wrong);
    EXPECT_EQ(wrong->status, 401);
    EXPECT_EQ(error_code(wrong), "wrong_token");
    EXPECT_FALSE(wrong->has_header("Set-Cookie"));
    const auto form = client.Post("/sign-in", "token=" + server_->token(), "application/x-www-form-urlencoded");
    ASSERT_TRUE(form);
    EXPECT_EQ(form->status, 415);  // only JSON: a cross-site form cannot send it without a preflight

    const auto right = client.Post("/sign-in", json{{"token", server_->token()}}.dump(), "application/json");
    ASSERT_TRUE(right);
    ASSERT_EQ(right->status, 204);
    const std::string set_cookie = right->get_header_value("Set-Cookie");
    EXPECT_THAT(set_cookie, HasSubstr("btf_session="));
    EXPECT_THAT(set_cookie, HasSubstr("; HttpOnly"));
    EXPECT_THAT(set_cookie, HasSubstr("; SameSite=Strict"));
    EXPECT_THAT(set_cookie, HasSubstr("; Path=/"));
    EXPECT_THAT(set_cookie, HasSubstr("; Max-Age=43200"));  // 12 hours, --session-hours' default
    EXPECT_THAT(set_cookie, Not(HasSubstr("Secure")));      // plain HTTP on loopback: a Secure cookie would be dropped
    EXPECT_EQ(cookie_of(right).size(), 64u);
    const auto behind_tls = client.Post("/sign-in", {{"X-Forwarded-Proto", "https"}}, json{{"token", server_->token()}}.dump(), "application/json");
    ASSERT_TRUE(behind_tls);
    EXPECT_THAT(behind_tls->get_header_value("Set-Cookie"), HasSubstr("; Secure"));

    const SignedIn s{cookie_of(right), ""};
    const httplib::Headers cookie{{"Cookie", "btf_session=" + s.cookie}};
    const auto app = client.Get("/", cookie);
    ASSERT_TRUE(app);
    EXPECT_EQ(app->status, 200);
    EXPECT_THAT(app->body, HasSubstr("/app/app.js"));
    EXPECT_EQ(app->get_header_value("Cache-Control"), "no-store");
    const auto jobs = client.Get("/v1/jobs", cookie);
    ASSERT_TRUE(jobs);
    EXPECT_EQ(jobs->status, 200);
    const auto session = client.Get("/session", cookie);
    ASSERT_TRUE(session);
    const std::string csrf = json::parse(session->body).at("csrf").get<std::string>();
    EXPECT_EQ(csrf.size(), 64u);

    // Sign-out needs the CSRF token too (a forged sign-out is a nuisance, not harmless), then ends the
    // session on the server: the same cookie, replayed, is refused.
    const auto forged = client.Post("/sign-out", cookie, "", "text/plain");
    ASSERT_TRUE(forged);
    EXPECT_EQ(forged->status, 403);
    httplib::Headers with_csrf = cookie;
    with_csrf.emplace("X-CSRF-Token", csrf);
    const auto out = client.Post("/sign-out", with_csrf, "", "text/plain");
    ASSERT_TRUE(out);
    EXPECT_EQ(out->status, 204);
    EXPECT_THAT(out->get_header_value("Set-Cookie"), HasSubstr("Max-Age=0"));
    const auto after = client.Get("/v1/jobs", cookie);
    ASSERT_TRUE(after);
    EXPECT_EQ(after->status, 401);
    const auto page_after = client.Get("/", cookie);
    ASSERT_TRUE(page_after);
    EXPECT_EQ(page_after->status, 303);

    // The token went in bodies only: it is in no log line.
    EXPECT_THAT(server_->log(), Not(HasSubstr(server_->token())));
    EXPECT_THAT(server_->log(), HasSubstr("POST /sign-in -> 204"));
}

TEST_F(Dashboard, CrossSiteAndTokenlessStateChangesAreRefused) {
    auto client = server_->client();
    const SignedIn s = sign_in(*server_);
    const std::string job = json{{"dataset", std::string(64, '0')}}.dump();
    const std::string host = "127.0.0.1:" + std::to_string(server_->port());

    // No CSRF token, a wrong one: 403 before the request is looked at.
    httplib::Headers cookie_only{{"Cookie", "btf_session=" + s.cookie}};
    const auto none = client.Post("/v1/jobs", cookie_only, job, "application/json");
    ASSERT_TRUE(none);
    EXPECT_EQ(none->status, 403);
    EXPECT_EQ(error_code(none), "csrf_token_missing");
    const auto wrong = client.Post("/v1/jobs", s.headers(std::string(64, 'f')), job, "application/json");
    ASSERT_TRUE(wrong);
    EXPECT_EQ(wrong->status, 403);
    const auto deletion = client.Delete("/v1/jobs/" + std::string(32, '0'), cookie_only);
    ASSERT_TRUE(deletion);
    EXPECT_EQ(deletion->status, 403);
    // The right token from another site's page (a browser names the page's origin): refused.
    httplib::Headers forged = s.headers();
    forged.emplace("Origin", "http://attacker.example");
    const auto cross = client.Post("/v1/jobs", forged, job, "application/json");
    ASSERT_TRUE(cross);
    EXPECT_EQ(cross->status, 403);
    EXPECT_EQ(error_code(cross), "cross_site_request");
    httplib::Headers fetched = s.headers();
    fetched.emplace("Sec-Fetch-Site", "cross-site");
    const auto cross_fetch = client.Post("/v1/jobs", fetched, job, "application/json");
    ASSERT_TRUE(cross_fetch);
    EXPECT_EQ(cross_fetch->status, 403);
    // The page's own request goes through to the route (which refuses the unknown dataset).
    httplib::Headers own = s.headers();
    own.emplace("Origin", "http://" + host);
    own.emplace("Sec-Fetch-Site", "same-origin");
    const auto same = client.Post("/v1/jobs", own, job, "application/json");
    ASSERT_TRUE(same);
    EXPECT_EQ(same->status, 404);
    EXPECT_EQ(error_code(same), "not_found");
    // Login CSRF: another site cannot sign a browser in to this server.
    const auto login = client.Post("/sign-in", {{"Origin", "http://attacker.example"}}, json{{"token", server_->token()}}.dump(), "application/json");
    ASSERT_TRUE(login);
    EXPECT_EQ(login->status, 403);
    EXPECT_FALSE(login->has_header("Set-Cookie"));
    // Programs with the bearer token need no CSRF token (no browser sends it for them).
    httplib::Headers bearer = server_->auth();
    const auto program = client.Post("/v1/jobs", bearer, job, "application/json");
    ASSERT_TRUE(program);
    EXPECT_EQ(program->status, 404);
}

TEST_F(Dashboard, EveryResponseCarriesAStrictContentSecurityPolicy) {
    auto client = server_->client();
    const SignedIn s = sign_in(*server_);
    const std::vector<std::pair<std::string, httplib::Headers>> requests = {
        {"/", {}}, {"/", s.headers()}, {"/sign-in", {}}, {"/app/app.js", {}}, {"/v1/jobs", {}}, {"/v1/jobs", s.headers()},
        {"/v1/no-such-route", server_->auth()}, {"/health", {}}};
    for (const auto& [path, headers] : requests) {
        const auto r = client.Get(path, headers);
        ASSERT_TRUE(r) << path;
        const std::string csp = r->get_header_value("Content-Security-Policy");
        EXPECT_THAT(csp, HasSubstr("default-src 'none'")) << path << " -> " << r->status;
        EXPECT_THAT(csp, HasSubstr("script-src 'self'")) << path;
        EXPECT_THAT(csp, HasSubstr("frame-ancestors 'none'")) << path;
        EXPECT_THAT(csp, Not(HasSubstr("unsafe"))) << path;
        EXPECT_EQ(r->get_header_value("X-Content-Type-Options"), "nosniff") << path;
        EXPECT_EQ(r->get_header_value("X-Frame-Options"), "DENY") << path;
    }
    // The pages have no inline script for the policy to allow.
    const auto page = client.Get("/", s.headers());
    ASSERT_TRUE(page);
    EXPECT_THAT(page->body, Not(HasSubstr("<script>")));
    EXPECT_THAT(page->body, HasSubstr("<script type=\"module\" src=\"/app/app.js\"></script>"));
}

TEST_F(Dashboard, TheFitOptionsRouteIsTheOptionTable) {
    auto client = server_->client();
    const auto r = client.Get("/v1/fit-options", server_->auth());
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200);
    const json options = json::parse(r->body).at("options");
    ASSERT_EQ(options.size(), fit_options().size());
    for (std::size_t i = 0; i < options.size(); ++i) {
        const FitOption& o = fit_options()[i];
        EXPECT_EQ(options[i].at("key"), std::string(o.key));
        EXPECT_EQ(options[i].at("help_text"), o.help_text());
        EXPECT_EQ(options[i].at("default"), std::string(o.default_text));
        if (o.kind == FitOptionKind::integer) {
            EXPECT_EQ(options[i].at("min").get<double>(), o.min) << o.key;
            EXPECT_EQ(options[i].at("max").get<double>(), o.max) << o.key;
        }
        if (o.kind == FitOptionKind::word) {
            EXPECT_EQ(options[i].at("choices").size(), o.choices.size()) << o.key;
        }
    }
}

}  // namespace
}  // namespace btf
