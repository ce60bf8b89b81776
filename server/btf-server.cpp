// btf-server: the long-running fitting service. Lab workstations upload datasets, submit fits, watch
// their progress and download the models over HTTP (api.h); the fits run on this machine's Vulkan
// device through the same library as btf-fit.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <pthread.h>
#include <string>
#include <thread>

#include "api.h"
#include "command_line/command_line.h"
#include "base/error.h"
#include "http.h"
#include "base/parse.h"
#include "data/level_store.h"
#include "paths.h"
#include "retention.h"
#include "sessions.h"
#include "state.h"
#include "token.h"
#include "web.h"
#include "worker.h"

namespace fs = std::filesystem;

int main(int argc, const char** argv) {
    return btf::run_main("btf-server", [&]() -> int {
        btf::CommandLine line("btf-server", "--data-dir DIR [--listen 127.0.0.1:8080] [--token-file F] [--max-upload-bytes N] [--jobs N]",
                              "The BTF fitting service. Accepts datasets (.zip of a Bonn folder or of a manifest), fits them one at\n"
                              "a time on this machine's Vulkan device with the same library as btf-fit, and serves their progress\n"
                              "and models over HTTP (the API: proto/openapi.yaml, also at GET /v1/openapi.yaml), and a dashboard\n"
                              "for browsers at / (sign in with the token). Every API route but /health needs\n"
                              "'Authorization: Bearer <token>' or a dashboard session; the token is read from the token file, which is\n"
                              "created (mode 0600) with a random token on the first start. State lives in DIR/server.db (SQLite);\n"
                              "a job that was running when the server stopped or died resumes from its checkpoint.");
        std::string data_dir, listen = "127.0.0.1:8080", token_file_text, keep, device;
        uint64_t max_upload = uint64_t{4} << 30, max_database_mib = 0;
        uint32_t jobs = 1, http_threads = 64, header_timeout = 10, heartbeat_seconds = 10, session_hours = 12;
        line.text("--data-dir", data_dir, "DIR", "Folder of the server's state, datasets, level stores, checkpoints and models (required)");
        line.text("--listen", listen, "ADDRESS", "HOST:PORT to listen on (default 127.0.0.1:8080, loopback only; port 0: any free port)");
        line.text("--token-file", token_file_text, "F", "File holding the bearer token (default DIR/token; created when absent)");
        line.number("--max-upload-bytes", max_upload, "N", uint64_t{1}, ~uint64_t{0},
                    "Largest dataset upload accepted, in bytes (default 4294967296 = 4 GiB)");
        line.number("--max-database-mib", max_database_mib, "N", uint64_t{1}, uint64_t{1} << 30,
                    "Largest size of the job database (server.db), MiB: beyond it new records are refused with 507 and running "
                    "jobs pause, as on a full disk (default: no limit but the disk)");
        line.number("--jobs", jobs, "N", 1u, 64u, "Fits run at once, each with its own context on the device (default 1: one fit owns the device)");
        line.number("--http-threads", http_threads, "N", 2u, 4096u,
                    "Connections served at once (default 64; at most half of them event streams); as many more wait for a "
                    "thread, and one beyond those is answered 503 at once");
        line.number("--header-timeout", header_timeout, "SECONDS", 1u, 3600u,
                    "A request's line and headers must arrive within this, else 408 and the connection closed (default 10; "
                    "slow clients hold no thread longer)");
        line.number("--heartbeat-seconds", heartbeat_seconds, "N", 1u, 3600u,
                    "A comment line on an event stream that has been quiet this long, so that proxies keep it open (default 10)");
        line.text("--keep-finished", keep, "DURATION",
                  "Delete finished jobs (their models and reports) this long after they ended: 30d, 12h, 90m or 45s (default: "
                  "keep them until DELETE /v1/jobs/ID)");
        line.number("--session-hours", session_hours, "H", 1u, 24u * 90u,
                    "How long a dashboard sign-in lasts, hours (default 12); sign-out or a restart of the server ends it sooner");
        line.text("--device", device, "D", "Vulkan device by name or index (default: $BTF_DEVICE, else the best)");
        if (!line.parse(argc, argv)) return 0;
        if (data_dir.empty()) throw btf::UsageError("no data folder given (--data-dir DIR)");
        const std::size_t colon = listen.rfind(':');
        const auto port = colon == std::string::npos ? std::nullopt : btf::parse_number<int>(listen.substr(colon + 1));
        if (!port || *port < 0 || *port > 65535 || colon == 0) throw btf::UsageError("--listen must be HOST:PORT, e.g. 127.0.0.1:8080");
        const std::string host = listen.substr(0, colon);
        std::optional<uint64_t> max_database_bytes;
        if (line.given("--max-database-mib")) max_database_bytes = max_database_mib << 20;
        std::optional<std::chrono::seconds> keep_finished;
        if (!keep.empty()) {
            keep_finished = btf::server::parse_duration(keep);
            if (!keep_finished)
                throw btf::UsageError("--keep-finished must be a positive number and a unit, s, m, h or d (30d), got \"" + keep + "\"");
        }

        const btf::server::ServerPaths paths{fs::absolute(data_dir)};
        fs::create_directories(paths.datasets());
        fs::create_directories(paths.stores());
        fs::create_directories(paths.root / "jobs");
        fs::remove_all(paths.uploads());  // uploads that were in progress when the server stopped
        fs::create_directories(paths.uploads());
        // Level stores whose build a kill interrupted (the workers start below, so none is ours).
        if (const std::size_t n = btf::LevelStore::remove_abandoned_builds(paths.stores()))
            std::fprintf(stderr, "btf-server: removed %zu unfinished level store build%s\n", n, n == 1 ? "" : "s");

        const fs::path token_file = token_file_text.empty() ? paths.default_token() : fs::path(token_file_text);
        bool created = false;
        btf::server::ApiOptions api_options;
        api_options.token = btf::server::load_or_create_token(token_file, &created);
        api_options.max_upload_bytes = max_upload;
        api_options.max_event_streams = http_threads / 2;
        api_options.event_heartbeat = std::chrono::seconds(heartbeat_seconds);
        if (created) std::fprintf(stderr, "btf-server: a new token was written to %s\n", token_file.c_str());

        btf::server::State state(paths.database(), max_database_bytes);
        if (const std::size_t n = btf::server::sweep_deleted_jobs(state, paths))
            std::fprintf(stderr, "btf-server: removed the folders of %zu deleted job%s\n", n, n == 1 ? "" : "s");
        std::optional<btf::server::JobRetention> retention;
        if (keep_finished) retention.emplace(state, paths, *keep_finished);
        btf::server::HttpLimits limits;
        limits.max_body_bytes = std::size_t(std::max<uint64_t>(max_upload, api_options.max_json_bytes));
        limits.threads = http_threads;
        limits.waiting_connections = limits.threads;
        limits.header_timeout = std::chrono::seconds(header_timeout);
        btf::server::HttpServer http(limits);

        // SIGINT and SIGTERM are taken by one thread (blocked everywhere else, before any thread starts):
        // they stop the HTTP server, and the worker then interrupts a running fit, which resumes at the
        // next start.
        // SIGPIPE is blocked too: a client that goes away is an error of that write, not the end of the server.
        sigset_t signals;
        sigemptyset(&signals);
        sigaddset(&signals, SIGINT);
        sigaddset(&signals, SIGTERM);
        sigset_t blocked = signals;
        sigaddset(&blocked, SIGPIPE);
        pthread_sigmask(SIG_BLOCK, &blocked, nullptr);

        int exit_code = 0;
        btf::vk::ContextOptions device_options;
        device_options.device = device;
        btf::server::JobEvents events;
        // Event streams end first: the HTTP server's stop waits for every connection.
        auto stop_serving = [&] {
            events.shutdown();
            http.stop();
        };
        btf::server::Worker worker(state, events, paths, device_options, jobs,
                                   [&](const std::string& message) {
                                       std::fprintf(stderr, "btf-server: error: %s\n", message.c_str());
                                       exit_code = 1;
                                       stop_serving();
                                   });
        btf::server::Sessions sessions{std::chrono::hours(session_hours)};
        http.set_common_headers(btf::server::security_headers());
        btf::server::add_api_routes(http, state, worker, events, paths, api_options, sessions);
        const int bound = http.bind(host, *port);

        std::atomic<bool> ending{false};  // set when main wakes the signal thread itself
        std::thread signal_thread([&] {
            int number = 0;
            sigwait(&signals, &number);
            if (!ending) std::fprintf(stderr, "btf-server: stopping (signal %d)\n", number);
            stop_serving();
        });
        worker.start();
        if (retention) retention->start();
        std::printf("btf-server: listening on http://%s:%d (data %s)\n", host.c_str(), bound, paths.root.c_str());
        std::fflush(stdout);
        http.serve();
        if (retention) retention->stop();
        worker.stop();
        ending = true;
        pthread_kill(signal_thread.native_handle(), SIGTERM);  // wakes it when the server stopped by itself
        signal_thread.join();
        return exit_code;
    });
}
