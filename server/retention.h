// Finished jobs kept for a while, then deleted (btf-server --keep-finished): at the start and then
// every `period` (a quarter of the retention, 1 s .. 1 h), on a thread of its own, the jobs that
// finished longer ago than the retention are deleted (State::expire_finished_jobs) and their folders
// removed. Jobs deleted by DELETE /v1/jobs/{id} go at once (api.cpp) and need none of this.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <string_view>
#include <thread>

#include "paths.h"
#include "state.h"

namespace btf::server {

// "30d", "12h", "90m", "45s" (a positive whole number and a unit); nullopt for anything else.
std::optional<std::chrono::seconds> parse_duration(std::string_view text);

// The start's sweep, before the workers: deleted jobs left 'running' are ended, and the folders of
// deleted jobs that a crash left behind removed. Returns how many folders went.
std::size_t sweep_deleted_jobs(State& state, const ServerPaths& paths);

class JobRetention {
public:
    JobRetention(State& state, ServerPaths paths, std::chrono::seconds keep);
    ~JobRetention();
    JobRetention(const JobRetention&) = delete;
    JobRetention& operator=(const JobRetention&) = delete;

    // Deletes the jobs finished before now - keep and removes their folders; returns how many.
    std::size_t expire_now();
    void start();
    void stop();

private:
    State& state_;
    ServerPaths paths_;
    std::chrono::seconds keep_, period_;
    std::mutex mutex_;
    std::condition_variable wake_;
    bool stopping_ = false;
    std::thread thread_;
};

}  // namespace btf::server
