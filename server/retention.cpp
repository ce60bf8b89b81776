#include "retention.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "base/parse.h"

namespace btf::server {

std::optional<std::chrono::seconds> parse_duration(std::string_view text) {
    if (text.size() < 2) return std::nullopt;
    const auto count = parse_number<int64_t>(text.substr(0, text.size() - 1));
    constexpr int64_t kMaxSeconds = int64_t{100} * 365 * 86400;  // a century: anything longer is "forever"
    int64_t unit = 0;
    switch (text.back()) {
    case 's': unit = 1; break;
    case 'm': unit = 60; break;
    case 'h': unit = 3600; break;
    case 'd': unit = 86400; break;
    default: return std::nullopt;
    }
    if (!count || *count <= 0 || *count > kMaxSeconds / unit) return std::nullopt;
    return std::chrono::seconds(*count * unit);
}

std::size_t sweep_deleted_jobs(State& state, const ServerPaths& paths) {
    state.settle_deleted_jobs();
    std::size_t removed = 0;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator(paths.root / "jobs", ec)) {
        const std::string id = entry.path().filename().string();
        if (!state.job_deleted(id)) continue;
        paths.remove_job_files(id);
        ++removed;
    }
    return removed;
}

JobRetention::JobRetention(State& state, ServerPaths paths, std::chrono::seconds keep)
    : state_(state),
      paths_(std::move(paths)),
      keep_(keep),
      period_(std::clamp<std::chrono::seconds>(keep / 4, std::chrono::seconds(1), std::chrono::hours(1))) {}

JobRetention::~JobRetention() { stop(); }

std::size_t JobRetention::expire_now() {
    const std::vector<std::string> ids = state_.expire_finished_jobs(utc_time(std::chrono::system_clock::now() - keep_));
    for (const std::string& id : ids) paths_.remove_job_files(id);
    return ids.size();
}

void JobRetention::start() {
    thread_ = std::thread([this] {
        std::unique_lock lock(mutex_);
        while (!stopping_) {
            lock.unlock();
            try {
                if (const std::size_t n = expire_now())
                    std::fprintf(stderr, "btf-server: deleted %zu finished job%s older than the retention\n", n, n == 1 ? "" : "s");
            } catch (const std::exception& e) {  // the database fails: tried again next period
                std::fprintf(stderr, "btf-server: error: the job retention: %s\n", e.what());
            }
            lock.lock();
            wake_.wait_for(lock, period_, [this] { return stopping_; });
        }
    });
}

void JobRetention::stop() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
    if (thread_.joinable()) thread_.join();
}

}  // namespace btf::server
