// Change notices for the jobs' event streams (GET /v1/jobs/{id}/events). Every change of a job (its
// state, progress or a cancel request) is given the next event id, and the streams waiting on that
// job wake up. Event ids are microseconds since the epoch, kept strictly increasing: they grow
// across restarts too, so that a client's Last-Event-ID from before a restart is older than every
// id the new process gives.
//
// Only the latest change of a job is remembered: a stream sends the job as it is now, so a slow
// reader skips intermediate progress instead of queueing it. Thread-safe.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <type_traits>
#include <unordered_map>
#include <utility>

namespace btf::server {

class JobEvents {
public:
    // Job `id` changed.
    void changed(const std::string& id);
    // Makes a change of job `id` (`write`: a database write, the worker's memory of it) and gives it
    // the next event id in one step, under the lock that read() takes too: no stream can read the
    // new state under the old id (and, told nothing new, miss its last change). `write` may return
    // false for "nothing changed" (no new id); an exception from it gives no id either.
    template <class Write>
    void record(const std::string& id, Write&& write) {
        {
            std::lock_guard lock(mutex_);
            if constexpr (std::is_same_v<decltype(write()), bool>) {
                if (!write()) return;
            } else {
                write();
            }
            latest_[id] = next_id();
        }
        wake_.notify_all();
    }
    // The job's latest change id and `read()` taken together (see record()).
    template <class Read>
    auto read(const std::string& id, Read&& read) {
        std::lock_guard lock(mutex_);
        const uint64_t latest = latest_locked(id);
        return std::pair{latest, read()};
    }
    // The id of the job's latest change; one is assigned now when the job has none yet (not changed
    // since this process started).
    uint64_t current(const std::string& id);
    // Waits until the job's latest change id differs from `seen`, `timeout` passes or shutdown();
    // returns the latest change id.
    uint64_t wait(const std::string& id, uint64_t seen, std::chrono::milliseconds timeout);
    // Wakes every waiter for good: the server is stopping.
    void shutdown();
    bool stopping() const;

private:
    uint64_t next_id();  // under mutex_
    // The job's latest change id, one assigned now when it has none yet; under mutex_.
    uint64_t& latest_locked(const std::string& id) {
        uint64_t& latest = latest_[id];
        if (latest == 0) latest = next_id();
        return latest;
    }

    mutable std::mutex mutex_;
    std::condition_variable wake_;
    std::unordered_map<std::string, uint64_t> latest_;
    uint64_t last_id_ = 0;
    bool stopping_ = false;
};

}  // namespace btf::server
