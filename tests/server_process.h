// Test support for the end-to-end tests of btf-server and btf-client: the real server binary on a
// free loopback port, cpp-httplib's client for it, and the small helpers those tests share.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

namespace btf::test {

// A free loopback port: bound, read back and released (the server binds it right after).
int free_port();
std::string read_file(const std::filesystem::path& file);
std::string sha256_hex(const std::string& bytes);
std::string sha256_base64(const std::string& bytes);

// The real btf-server (BTF_SERVER_BINARY) on a free port with a data folder; SIGTERM (then SIGKILL)
// when destroyed. Its stdout and stderr go to a log file beside the data folder.
class ServerProcess {
public:
    explicit ServerProcess(const std::filesystem::path& data_dir, const std::vector<std::string>& extra = {});
    ~ServerProcess();
    ServerProcess(const ServerProcess&) = delete;
    ServerProcess& operator=(const ServerProcess&) = delete;

    int port() const { return port_; }
    std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
    std::string log() const;
    std::string token() const;
    httplib::Client client() const;
    httplib::Headers auth() const { return {{"Authorization", "Bearer " + token()}}; }

    // Polls /health until it answers 200 (the device is open); false when the process ended or time ran out.
    bool wait_healthy(std::chrono::seconds timeout = std::chrono::seconds(120));
    void kill9();
    // SIGTERM and the exit status (-1 when it had to be killed).
    int stop();

private:
    std::filesystem::path data_dir_;
    int port_;
    std::string log_;
    pid_t pid_ = -1;
};

// Sends raw bytes and reads one response (headers and a Content-Length body): {status, text}.
std::pair<int, std::string> raw_exchange(int port, const std::string& request);

// A TCP connection to 127.0.0.1:port that sent `bytes` and then holds still; -1 when it cannot connect.
int hold_connection(int port, const std::string& bytes);
// What arrives on `fd` until the peer closes it or `timeout` passes.
std::string read_until_closed(int fd, std::chrono::milliseconds timeout);
// Connections held open for a test, closed when it ends.
struct HeldConnections {
    std::vector<int> fds;
    ~HeldConnections() { release(); }
    void release();
};

// The error body's code and message ("" or a note when there is none).
std::string error_code(const httplib::Result& r);
std::string error_message(const httplib::Result& r);

// Polls a job until `until` holds for it (or the time runs out); returns the last state seen.
nlohmann::json poll_job(ServerProcess& server, const std::string& id, const std::function<bool(const nlohmann::json&)>& until,
                        std::chrono::seconds timeout = std::chrono::seconds(600));

// What a client read from an event stream (GET /v1/jobs/{id}/events).
struct EventStream {
    struct Event {
        std::string id, event, data;
    };
    int status = 0;         // the response's status (0: no response)
    std::string body;       // everything read (the error body when status is not 200)
    std::vector<Event> events;
    int heartbeats = 0;     // comment lines (": heartbeat")
    bool ended = false;     // the server ended the stream (false: `keep_reading` stopped it, or the time ran out)
};
// Reads the job's event stream until the server ends it, `keep_reading` (called after every chunk)
// returns false, or `timeout` passes.
EventStream read_events(const ServerProcess& server, const std::string& job, const std::string& last_event_id = {},
                        const std::function<bool(const EventStream&)>& keep_reading = {},
                        std::chrono::seconds timeout = std::chrono::seconds(300));

}  // namespace btf::test
