// Connection admission and the header deadline (contracts in http_connections.h).
#include "http_connections.h"

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

namespace btf::server {
namespace {

using Clock = std::chrono::steady_clock;

class Refuser;

// How the accepting thread tells the connection's processing what became of it: refused (by this
// refuser), or accepted at this moment (the start of its first request's header deadline). The
// library hands the task queue a closure over the socket and nothing else, so this goes by the
// thread that runs it.
thread_local Refuser* t_refuser = nullptr;
thread_local Clock::time_point t_accepted_at;
// Whether this thread's current connection was answered 408 (for request_timed_out()).
thread_local bool t_timed_out = false;

// Waits until `fd` is ready for `events`, at most `timeout`; false on timeout or error.
bool wait_for(int fd, short events, std::chrono::milliseconds timeout) {
    pollfd p{fd, events, 0};
    const Clock::time_point end = Clock::now() + timeout;
    for (;;) {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now());
        const int n = ::poll(&p, 1, int(std::max<std::chrono::milliseconds::rep>(0, left.count())));
        if (n > 0) return true;
        if (n == 0 || errno != EINTR) return false;
    }
}

void send_all_now(int fd, const std::string& bytes) {
    std::size_t sent = 0;
    while (sent < bytes.size()) {
        const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n <= 0 && !(n < 0 && errno == EINTR)) return;  // a fresh socket's buffer takes a short answer whole
        if (n > 0) sent += std::size_t(n);
    }
}

// Reads and drops what has arrived on `fd`; false once the peer has closed (or the socket failed).
bool drain(int fd) {
    std::array<char, 4096> scratch;
    for (;;) {
        const ssize_t n = ::recv(fd, scratch.data(), scratch.size(), MSG_DONTWAIT);
        if (n > 0) continue;
        if (n < 0 && errno == EINTR) continue;
        return n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK);
    }
}

// Refused connections: answered at once and then closed gracefully, off the accepting thread. Closing
// a socket with unread input makes the kernel reset the connection, and a client that is reset may
// lose the answer before it reads it; so the client's bytes are read and dropped until it closes its
// side (a client that has its answer does), for at most kLinger, on one polling thread for all.
class Refuser {
public:
    static constexpr auto kLinger = std::chrono::seconds(2);
    static constexpr auto kReportEvery = std::chrono::seconds(10);
    static constexpr std::size_t kMaxLingering = 256;  // beyond: closed at once (and descriptors stay below select's 1024)

    explicit Refuser(std::string response) : response_(std::move(response)), thread_([this] { run(); }) {}
    ~Refuser() {
        {
            std::lock_guard lock(mutex_);
            stopping_ = true;
        }
        thread_.join();
        for (const auto& [fd, until] : lingering_) ::close(fd);
    }

    void refuse(int fd) {
        drain(fd);
        send_all_now(fd, response_);
        ::shutdown(fd, SHUT_WR);
        std::lock_guard lock(mutex_);
        ++refused_;
        if (lingering_.size() >= kMaxLingering) {
            ::close(fd);
            return;
        }
        lingering_.emplace_back(fd, Clock::now() + kLinger);
    }

private:
    void run() {
        std::vector<pollfd> polled;
        std::optional<Clock::time_point> reported;
        for (;;) {
            {
                std::lock_guard lock(mutex_);
                if (stopping_) return;
                const Clock::time_point now = Clock::now();
                // The first refusal at once, then one line per period: a flood is not a line per connection.
                if (refused_ > 0 && (!reported || now - *reported >= kReportEvery)) {
                    std::fprintf(stderr, "btf-server: refused %zu connection%s (503: every thread busy and every waiting place taken)\n",
                                 refused_, refused_ == 1 ? "" : "s");
                    refused_ = 0;
                    reported = now;
                }
                std::erase_if(lingering_, [&](const std::pair<int, Clock::time_point>& entry) {
                    const auto it = std::find_if(polled.begin(), polled.end(), [&](const pollfd& p) { return p.fd == entry.first; });
                    const bool done = now >= entry.second || (it != polled.end() && it->revents != 0 && !drain(entry.first));
                    if (done) ::close(entry.first);
                    return done;
                });
                polled.clear();
                for (const auto& [fd, until] : lingering_) polled.push_back({fd, POLLIN, 0});
            }
            // Sockets added meanwhile wait for the next round (50 ms at most).
            if (polled.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
            else if (::poll(polled.data(), polled.size(), 50) < 0 && errno != EINTR) std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
    }

    const std::string response_;
    std::mutex mutex_;
    bool stopping_ = false;
    std::size_t refused_ = 0;  // since the last report
    std::vector<std::pair<int, Clock::time_point>> lingering_;
    std::thread thread_;
};

// The task queue: `threads` workers and at most `waiting` connections queued for them; a connection
// beyond those runs at once on the accepting thread with t_refuser set (GuardedServer hands it to
// the refuser without reading it). Made when the server starts listening, so that its threads start
// there, as the library's ThreadPool's do (btf-server blocks its signals before that, and a thread
// started earlier would take SIGTERM and end the process). Shut down as the ThreadPool is: the
// queued connections are served, then the workers end.
class AdmissionQueue : public httplib::TaskQueue {
public:
    AdmissionQueue(std::size_t threads, std::size_t waiting, const std::string& refusal) : capacity_(threads + waiting), refuser_(refusal) {
        for (std::size_t i = 0; i < threads; ++i) workers_.emplace_back([this] { work(); });
    }
    ~AdmissionQueue() override { shutdown(); }

    void enqueue(std::function<void()> fn) override {
        {
            std::lock_guard lock(mutex_);
            if (!stopping_ && busy_ + queue_.size() < capacity_) {
                queue_.push_back({std::move(fn), Clock::now()});
                wake_.notify_one();
                return;
            }
        }
        t_refuser = &refuser_;
        fn();
        t_refuser = nullptr;
    }

    void shutdown() override {
        {
            std::lock_guard lock(mutex_);
            if (stopping_ && workers_.empty()) return;
            stopping_ = true;
        }
        wake_.notify_all();
        for (std::thread& t : workers_) t.join();
        workers_.clear();
    }

private:
    struct Task {
        std::function<void()> fn;
        Clock::time_point accepted_at;
    };

    void work() {
        std::unique_lock lock(mutex_);
        for (;;) {
            wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
            if (queue_.empty()) return;  // stopping, nothing left
            Task task = std::move(queue_.front());
            queue_.pop_front();
            ++busy_;
            lock.unlock();
            t_accepted_at = task.accepted_at;
            task.fn();
            lock.lock();
            --busy_;
        }
    }

    const std::size_t capacity_;
    Refuser refuser_;
    std::mutex mutex_;
    std::condition_variable wake_;
    std::deque<Task> queue_;
    std::size_t busy_ = 0;
    bool stopping_ = false;
    std::vector<std::thread> workers_;
};

std::pair<std::string, int> address_of(int fd, bool peer) {
    sockaddr_storage address{};
    socklen_t length = sizeof address;
    if ((peer ? ::getpeername(fd, reinterpret_cast<sockaddr*>(&address), &length)
              : ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length)) != 0)
        return {"", 0};
    std::array<char, NI_MAXHOST> host{};
    std::array<char, NI_MAXSERV> service{};
    if (::getnameinfo(reinterpret_cast<sockaddr*>(&address), length, host.data(), host.size(), service.data(), service.size(),
                      NI_NUMERICHOST | NI_NUMERICSERV) != 0)
        return {"", 0};
    return {host.data(), std::atoi(service.data())};
}

// One connection as the library's request parser reads it: buffered reads under the per-read
// timeout and, while a request's line and headers are being read, its header deadline. When the
// deadline passes the stream answers `timeout_response` once and then fails every read and write,
// so that the parser gives up without answering anything of its own.
class ConnectionStream : public httplib::Stream {
public:
    ConnectionStream(int fd, std::chrono::milliseconds read_timeout, std::chrono::milliseconds write_timeout,
                     const std::string& timeout_response)
        : fd_(fd), read_timeout_(read_timeout), write_timeout_(write_timeout), timeout_response_(timeout_response) {}

    void start_headers(Clock::time_point deadline) {
        header_deadline_ = deadline;
        head_.clear();
    }
    // The request's line and headers are parsed: the deadline ends, and the header fields with an
    // empty value, which the library's parser drops (0.11.4), are put back into `headers`, so that
    // the server sees "Name:" as a field that is there and empty (an empty Idempotency-Key is a 400,
    // not a request without one).
    void headers_read(httplib::Headers& headers) {
        header_deadline_.reset();
        std::size_t at = head_.find("\r\n");  // past the request line
        while (at != std::string::npos && at + 2 < head_.size()) {
            const std::size_t start = at + 2, end = head_.find("\r\n", start);
            if (end == std::string::npos || end == start) break;  // the blank line ends the head
            const std::string_view line = std::string_view(head_).substr(start, end - start);
            const std::size_t colon = line.find(':');
            if (colon != std::string_view::npos && colon > 0 && line.find_first_not_of(" \t", colon + 1) == std::string_view::npos) {
                const std::string name(line.substr(0, colon));
                if (name.find_first_of(" \t") == std::string::npos && headers.find(name) == headers.end()) headers.emplace(name, "");
            }
            at = end;
        }
        head_.clear();
    }
    bool timed_out() const { return timed_out_; }
    bool buffered() const { return begin_ < end_; }

    bool is_readable() const override { return buffered() || wait_readable(); }
    // Writable within the write timeout. A client that has closed only its sending side (a request
    // and then FIN, as HTTP/1.1 allows) still gets its answer; one that has gone fails a write.
    bool is_writable() const override { return !timed_out_ && wait_for(fd_, POLLOUT, write_timeout_); }

    ssize_t read(char* ptr, size_t size) override {
        if (timed_out_) return -1;
        if (!buffered()) {
            bool deadline_passed = false;
            if (!wait_readable(&deadline_passed)) {
                if (deadline_passed) time_out();
                return -1;
            }
            if (size >= buffer_.size() && !header_deadline_) return receive(ptr, size);
            const ssize_t n = receive(buffer_.data(), buffer_.size());
            if (n <= 0) return n;
            begin_ = 0;
            end_ = std::size_t(n);
        }
        const std::size_t n = std::min(size, end_ - begin_);
        std::memcpy(ptr, buffer_.data() + begin_, n);
        if (header_deadline_ && head_.size() + n <= kMaxHead) head_.append(ptr, n);
        begin_ += n;
        return ssize_t(n);
    }

    ssize_t write(const char* ptr, size_t size) override {
        if (!is_writable()) return -1;
        for (;;) {
            const ssize_t n = ::send(fd_, ptr, size, MSG_NOSIGNAL);
            if (n >= 0 || errno != EINTR) return n;
        }
    }

    void get_remote_ip_and_port(std::string& ip, int& port) const override { std::tie(ip, port) = address_of(fd_, true); }
    void get_local_ip_and_port(std::string& ip, int& port) const override { std::tie(ip, port) = address_of(fd_, false); }
    socket_t socket() const override { return fd_; }

private:
    // Readable within the read timeout, and within the header deadline while one runs (then
    // *deadline_passed tells a wait that ended at the deadline).
    bool wait_readable(bool* deadline_passed = nullptr) const {
        std::chrono::milliseconds wait = read_timeout_;
        bool deadline_bound = false;
        if (header_deadline_) {
            const auto left = std::max(std::chrono::milliseconds(0), std::chrono::ceil<std::chrono::milliseconds>(*header_deadline_ - Clock::now()));
            deadline_bound = left <= wait;
            wait = std::min(wait, left);
        }
        const bool readable = wait_for(fd_, POLLIN, wait);
        if (deadline_passed) *deadline_passed = !readable && deadline_bound;
        return readable;
    }

    ssize_t receive(char* ptr, std::size_t size) {
        for (;;) {
            const ssize_t n = ::recv(fd_, ptr, size, 0);
            if (n >= 0 || errno != EINTR) return n;
        }
    }

    void time_out() {
        send_all_now(fd_, timeout_response_);
        timed_out_ = true;
        t_timed_out = true;
    }

    const int fd_;
    const std::chrono::milliseconds read_timeout_, write_timeout_;
    const std::string& timeout_response_;
    std::optional<Clock::time_point> header_deadline_;
    static constexpr std::size_t kMaxHead = 64 << 10;  // beyond: the library refuses the head anyway
    std::string head_;  // the bytes read while the deadline runs: the request's line and headers
    bool timed_out_ = false;
    std::array<char, 4096> buffer_{};
    std::size_t begin_ = 0, end_ = 0;
};

std::chrono::milliseconds timeout_of(time_t sec, time_t usec) {
    return std::chrono::milliseconds(std::chrono::milliseconds::rep(sec) * 1000 + usec / 1000);
}

}  // namespace

GuardedServer::GuardedServer(ConnectionLimits limits) : limits_(std::move(limits)) {
    new_task_queue = [this] { return new AdmissionQueue(limits_.threads, limits_.waiting, limits_.refusal); };
}

GuardedServer::~GuardedServer() = default;

bool GuardedServer::request_timed_out() { return t_timed_out; }

void GuardedServer::serve_accepted(socket_t sock) {
    t_accepted_at = Clock::now();
    process_and_close_socket(sock);
}

// The library's per-connection loop (keep-alive, at most keep_alive_max_count_ requests) with this
// file's stream, admission and deadline.
bool GuardedServer::process_and_close_socket(socket_t sock) {
    if (t_refuser) {
        t_refuser->refuse(sock);
        return false;
    }
    t_timed_out = false;
    ConnectionStream stream(sock, timeout_of(read_timeout_sec_, read_timeout_usec_), timeout_of(write_timeout_sec_, write_timeout_usec_),
                            limits_.timeout_response);
    const auto keep_alive = std::chrono::seconds(keep_alive_timeout_sec_);
    bool ok = false;
    for (std::size_t count = keep_alive_max_count_; count > 0; --count) {
        const bool first = count == keep_alive_max_count_;
        // The wait for the request's first byte, in short steps so that a stopping server is seen.
        const Clock::time_point give_up = std::min(Clock::now() + keep_alive, first ? t_accepted_at + limits_.header_timeout : Clock::time_point::max());
        bool readable = stream.buffered() || wait_for(sock, POLLIN, std::chrono::milliseconds(0));
        while (!readable && svr_sock_ != INVALID_SOCKET && Clock::now() < give_up) {
            const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(give_up - Clock::now()) + std::chrono::milliseconds(1);
            readable = wait_for(sock, POLLIN, std::min(std::chrono::milliseconds(100), left));
        }
        if (!readable || svr_sock_ == INVALID_SOCKET) break;
        stream.start_headers((first ? t_accepted_at : Clock::now()) + limits_.header_timeout);
        bool closed = false;
        ok = process_request(stream, count == 1, closed, [&stream](httplib::Request& request) { stream.headers_read(request.headers); });
        if (!ok || closed || stream.timed_out()) break;
    }
    ::shutdown(sock, SHUT_RDWR);
    ::close(sock);
    return ok;
}

}  // namespace btf::server
