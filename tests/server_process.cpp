#include "server_process.h"

#include <arpa/inet.h>
#include <csignal>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <openssl/evp.h>

namespace btf::test {
namespace fs = std::filesystem;
using nlohmann::json;

int free_port() {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = 0;
    EXPECT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    socklen_t len = sizeof addr;
    getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
    close(fd);
    return ntohs(addr.sin_port);
}

std::string read_file(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

namespace {
std::string sha256_raw(const std::string& bytes) {
    unsigned char digest[32];
    unsigned int n = 0;
    EVP_Digest(bytes.data(), bytes.size(), digest, &n, EVP_sha256(), nullptr);
    return std::string(reinterpret_cast<char*>(digest), n);
}
}  // namespace

std::string sha256_hex(const std::string& bytes) {
    static const char* hex = "0123456789abcdef";
    std::string out;
    for (const unsigned char c : sha256_raw(bytes)) out += hex[c >> 4], out += hex[c & 15];
    return out;
}

std::string sha256_base64(const std::string& bytes) {
    const std::string digest = sha256_raw(bytes);
    unsigned char out[64];
    const int len = EVP_EncodeBlock(out, reinterpret_cast<const unsigned char*>(digest.data()), int(digest.size()));
    return std::string(reinterpret_cast<char*>(out), std::size_t(len));
}

ServerProcess::ServerProcess(const fs::path& data_dir, const std::vector<std::string>& extra)
    : data_dir_(data_dir), port_(free_port()) {
    log_ = data_dir.string() + ".log." + std::to_string(port_);
    std::vector<std::string> args = {BTF_SERVER_BINARY, "--data-dir", data_dir.string(), "--listen",
                                     "127.0.0.1:" + std::to_string(port_)};
    args.insert(args.end(), extra.begin(), extra.end());
    pid_ = fork();
    if (pid_ == 0) {
        const int fd = open(log_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
        dup2(fd, 1), dup2(fd, 2);
        std::vector<char*> argv;
        for (std::string& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        execv(argv[0], argv.data());
        _exit(127);
    }
}

ServerProcess::~ServerProcess() { stop(); }

std::string ServerProcess::log() const { return read_file(log_); }

std::string ServerProcess::token() const {
    std::string t = read_file(data_dir_ / "token");
    while (!t.empty() && (t.back() == '\n' || t.back() == ' ')) t.pop_back();
    return t;
}

httplib::Client ServerProcess::client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_connection_timeout(5);
    c.set_read_timeout(120);
    c.set_write_timeout(60);
    return c;
}

bool ServerProcess::wait_healthy(std::chrono::seconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
        int status = 0;
        if (waitpid(pid_, &status, WNOHANG) == pid_) {
            pid_ = -1;
            return false;
        }
        if (auto r = client().Get("/health"); r && r->status == 200) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
}

void ServerProcess::kill9() {
    if (pid_ > 0) {
        kill(pid_, SIGKILL);
        waitpid(pid_, nullptr, 0);
        pid_ = -1;
    }
}

int ServerProcess::stop() {
    if (pid_ <= 0) return -1;
    kill(pid_, SIGTERM);
    for (int i = 0; i < 300; ++i) {
        int status = 0;
        if (waitpid(pid_, &status, WNOHANG) == pid_) {
            pid_ = -1;
            return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    kill9();
    return -1;
}

std::pair<int, std::string> raw_exchange(int port, const std::string& request) {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = htons(uint16_t(port));
    if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) return {-1, "connect failed"};
    timeval tv{10, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    send(fd, request.data(), request.size(), MSG_NOSIGNAL);
    std::string in;
    char buf[4096];
    std::size_t header_end = std::string::npos, length = 0;
    for (;;) {
        const ssize_t n = recv(fd, buf, sizeof buf, 0);
        if (n <= 0) break;
        in.append(buf, std::size_t(n));
        if (header_end == std::string::npos && (header_end = in.find("\r\n\r\n")) != std::string::npos) {
            const auto at = in.find("Content-Length: ");
            if (at != std::string::npos && at < header_end) length = std::stoul(in.substr(at + 16));
        }
        if (header_end != std::string::npos && in.size() >= header_end + 4 + length) break;
    }
    close(fd);
    if (in.size() < 12) return {-1, in};
    return {std::stoi(in.substr(9, 3)), in};
}

int hold_connection(int port, const std::string& bytes) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = htons(uint16_t(port));
    if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
        (!bytes.empty() && ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL) < 0)) {
        ::close(fd);
        return -1;
    }
    return fd;
}

std::string read_until_closed(int fd, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    std::string in;
    char buf[4096];
    for (;;) {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
        pollfd p{fd, POLLIN, 0};
        if (left.count() <= 0 || ::poll(&p, 1, int(left.count())) <= 0) break;
        const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
        if (n <= 0) break;
        in.append(buf, std::size_t(n));
    }
    return in;
}

void HeldConnections::release() {
    for (int fd : fds)
        if (fd >= 0) ::close(fd);
    fds.clear();
}

std::string error_code(const httplib::Result& r) {
    if (!r) return "(no response: " + httplib::to_string(r.error()) + ")";
    try {
        return json::parse(r->body).at("error").at("code").get<std::string>();
    } catch (const std::exception&) {
        return "(not an error body: " + r->body + ")";
    }
}
std::string error_message(const httplib::Result& r) {
    if (!r) return "";
    try {
        return json::parse(r->body).at("error").at("message").get<std::string>();
    } catch (const std::exception&) {
        return "";
    }
}

json poll_job(ServerProcess& server, const std::string& id, const std::function<bool(const json&)>& until,
              std::chrono::seconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    json job;
    auto client = server.client();
    while (std::chrono::steady_clock::now() < deadline) {
        if (auto r = client.Get("/v1/jobs/" + id, server.auth()); r && r->status == 200) {
            job = json::parse(r->body);
            if (until(job)) return job;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return job;
}


EventStream read_events(const ServerProcess& server, const std::string& job, const std::string& last_event_id,
                        const std::function<bool(const EventStream&)>& keep_reading, std::chrono::seconds timeout) {
    EventStream out;
    auto client = server.client();
    client.set_read_timeout(std::chrono::duration_cast<std::chrono::seconds>(timeout).count());
    httplib::Headers headers = server.auth();
    headers.emplace("Accept", "text/event-stream");
    if (!last_event_id.empty()) headers.emplace("Last-Event-ID", last_event_id);
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    std::string pending;  // text after the last complete event
    bool stopped = false;
    const auto result = client.Get(
        "/v1/jobs/" + job + "/events", headers,
        [&](const httplib::Response& response) {
            out.status = response.status;
            return true;
        },
        [&](const char* data, std::size_t size) {
            out.body.append(data, size);
            if (out.status != 200) return true;
            pending.append(data, size);
            for (std::size_t end; (end = pending.find("\n\n")) != std::string::npos;) {
                const std::string block = pending.substr(0, end);
                pending.erase(0, end + 2);
                EventStream::Event event;
                bool any = false;
                std::size_t at = 0;
                while (at <= block.size()) {
                    std::size_t eol = block.find('\n', at);
                    if (eol == std::string::npos) eol = block.size();
                    const std::string line = block.substr(at, eol - at);
                    at = eol + 1;
                    if (line.rfind(":", 0) == 0) ++out.heartbeats;
                    else if (line.rfind("id: ", 0) == 0) event.id = line.substr(4), any = true;
                    else if (line.rfind("event: ", 0) == 0) event.event = line.substr(7), any = true;
                    else if (line.rfind("data: ", 0) == 0) event.data += line.substr(6), any = true;
                }
                if (any && !event.data.empty()) out.events.push_back(std::move(event));
            }
            if ((keep_reading && !keep_reading(out)) || std::chrono::steady_clock::now() > deadline) {
                stopped = true;
                return false;
            }
            return true;
        });
    out.ended = result && !stopped;
    return out;
}

}  // namespace btf::test
