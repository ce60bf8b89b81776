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

#include <OpenImageIO/argparse.h>

#include "api.h"
#include "cli_common.h"
#include "base/error.h"
#include "base/version.h"
#include "http.h"
#include "base/parse.h"
#include "data/level_store.h"
#include "paths.h"
#include "retention.h"
#include "state.h"
#include "token.h"
#include "worker.h"

namespace fs = std::filesystem;

int main(int argc, const char** argv) {
    if (btf::print_version_if_asked("btf-server", argc, argv)) return 0;
    return btf::cli::run_main("btf-server", [&]() -> int {
        OIIO::ArgParse ap;
        ap.intro("btf-server: the BTF fitting service. Accepts datasets (.zip of a Bonn folder or of a manifest), fits\n"
                 "them one at a time on this machine's Vulkan device with the same library as btf-fit, and serves\n"
                 "their progress and models over HTTP (the API: proto/openapi.yaml, also at GET /v1/openapi.yaml).\n"
                 "Every route but /health needs 'Authorization: Bearer <token>'; the token is read from the token file,\n"
                 "which is created (mode 0600) with a random token on the first start. State lives in DIR/server.db\n"
                 "(SQLite); a job that was running when the server stopped or died resumes from its checkpoint.")
            .usage("btf-server --data-dir DIR [--listen 127.0.0.1:8080] [--token-file F] [--max-upload-bytes N] [--jobs N]")
            .exit_on_error(false);
        ap.arg("--version").help("Print the version and the commit it was built from, and exit");
        ap.arg("--data-dir DIR").help("Folder of the server's state, datasets, level stores, checkpoints and models (required)");
        ap.arg("--listen ADDRESS").help("HOST:PORT to listen on (default 127.0.0.1:8080, loopback only; port 0: any free port)")
            .defaultval(std::string("127.0.0.1:8080"));
        ap.arg("--token-file F").help("File holding the bearer token (default DIR/token; created when absent)");
        ap.arg("--max-upload-bytes N").help("Largest dataset upload accepted, in bytes (default 4294967296 = 4 GiB)")
            .defaultval(std::string("4294967296"));
        ap.arg("--max-database-mib N").help("Largest size of the job database (server.db), MiB: beyond it new records are refused "
                                            "with 507 and running jobs pause, as on a full disk (default: no limit but the disk)");
        ap.arg("--jobs N").help("Fits run at once, each with its own context on the device (default 1: one fit owns the device)")
            .defaultval(1);
        ap.arg("--http-threads N").help("Connections served at once (default 64; at most half of them event streams); as many more "
                                        "wait for a thread, and one beyond those is answered 503 at once")
            .defaultval(64);
        ap.arg("--header-timeout SECONDS").help("A request's line and headers must arrive within this, else 408 and the "
                                                "connection closed (default 10; slow clients hold no thread longer)")
            .defaultval(10);
        ap.arg("--heartbeat-seconds N").help("A comment line on an event stream that has been quiet this long, so that "
                                             "proxies keep it open (default 10)").defaultval(10);
        ap.arg("--keep-finished DURATION").help("Delete finished jobs (their models and reports) this long after they ended: "
                                                "30d, 12h, 90m or 45s (default: keep them until DELETE /v1/jobs/ID)");
        ap.arg("--device D").help("Vulkan device by name or index (default: $BTF_DEVICE, else the best)");
        if (ap.parse_args(argc, argv) < 0) {
            std::fprintf(stderr, "btf-server: %s\n", ap.geterror().c_str());
            ap.briefusage();
            return 2;
        }
        if (ap.aborted()) return 0;
        auto usage_error = [](const std::string& m) {
            std::fprintf(stderr, "btf-server: %s (see --help)\n", m.c_str());
            return 2;
        };
        const std::string data_dir = ap["data-dir"].get<std::string>();
        if (data_dir.empty()) return usage_error("no data folder given (--data-dir DIR)");
        const std::string listen = ap["listen"].get<std::string>();
        const std::size_t colon = listen.rfind(':');
        const auto port = colon == std::string::npos ? std::nullopt : btf::parse_number<int>(listen.substr(colon + 1));
        if (!port || *port < 0 || *port > 65535 || colon == 0) return usage_error("--listen must be HOST:PORT, e.g. 127.0.0.1:8080");
        const std::string host = listen.substr(0, colon);
        const auto max_upload = btf::parse_number<uint64_t>(ap["max-upload-bytes"].get<std::string>());
        if (!max_upload || *max_upload == 0) return usage_error("--max-upload-bytes must be a positive number of bytes");
        std::optional<uint64_t> max_database_bytes;
        if (const std::string mib = ap["max-database-mib"].get<std::string>(); !mib.empty()) {
            const auto n = btf::parse_number<uint64_t>(mib);
            if (!n || *n == 0 || *n > (uint64_t{1} << 30)) return usage_error("--max-database-mib must be a positive number of MiB, got \"" + mib + "\"");
            max_database_bytes = *n << 20;
        }
        if (ap["http-threads"].get<int>() < 2) return usage_error("--http-threads must be at least 2");
        if (ap["header-timeout"].get<int>() < 1 || ap["header-timeout"].get<int>() > 3600)
            return usage_error("--header-timeout must be in 1..3600 seconds");
        if (ap["heartbeat-seconds"].get<int>() < 1 || ap["heartbeat-seconds"].get<int>() > 3600)
            return usage_error("--heartbeat-seconds must be in 1..3600");
        if (ap["jobs"].get<int>() < 1 || ap["jobs"].get<int>() > 64) return usage_error("--jobs must be in 1..64");
        std::optional<std::chrono::seconds> keep_finished;
        if (const std::string keep = ap["keep-finished"].get<std::string>(); !keep.empty()) {
            keep_finished = btf::server::parse_duration(keep);
            if (!keep_finished) return usage_error("--keep-finished must be a positive number and a unit, s, m, h or d (30d), got \"" + keep + "\"");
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

        const fs::path token_file =
            ap["token-file"].get<std::string>().empty() ? paths.default_token() : fs::path(ap["token-file"].get<std::string>());
        bool created = false;
        btf::server::ApiOptions api_options;
        api_options.token = btf::server::load_or_create_token(token_file, &created);
        api_options.max_upload_bytes = *max_upload;
        api_options.max_event_streams = std::size_t(ap["http-threads"].get<int>() / 2);
        api_options.event_heartbeat = std::chrono::seconds(ap["heartbeat-seconds"].get<int>());
        if (created) std::fprintf(stderr, "btf-server: a new token was written to %s\n", token_file.c_str());

        btf::server::State state(paths.database(), max_database_bytes);
        if (const std::size_t n = btf::server::sweep_deleted_jobs(state, paths))
            std::fprintf(stderr, "btf-server: removed the folders of %zu deleted job%s\n", n, n == 1 ? "" : "s");
        std::optional<btf::server::JobRetention> retention;
        if (keep_finished) retention.emplace(state, paths, *keep_finished);
        btf::server::HttpLimits limits;
        limits.max_body_bytes = std::size_t(std::max<uint64_t>(*max_upload, api_options.max_json_bytes));
        limits.threads = std::size_t(ap["http-threads"].get<int>());
        limits.waiting_connections = limits.threads;
        limits.header_timeout = std::chrono::seconds(ap["header-timeout"].get<int>());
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
        device_options.device = ap["device"].get<std::string>();
        btf::server::JobEvents events;
        // Event streams end first: the HTTP server's stop waits for every connection.
        auto stop_serving = [&] {
            events.shutdown();
            http.stop();
        };
        btf::server::Worker worker(state, events, paths, device_options, std::size_t(ap["jobs"].get<int>()),
                                   [&](const std::string& message) {
                                       std::fprintf(stderr, "btf-server: error: %s\n", message.c_str());
                                       exit_code = 1;
                                       stop_serving();
                                   });
        btf::server::add_api_routes(http, state, worker, events, paths, api_options);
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
