// The fitting workers: `slots` threads (btf-server --jobs, default 1: one fit at a time owns the
// device), each with its own Vulkan device context, that run the jobs off the HTTP threads, exactly
// as btf-fit runs a fit (the dataset read, its level store built or found in the cache, then the
// library's one fit run, btf::run_fit: checkpoint, fit, durable model and report). Nothing of the
// pipeline is re-implemented here. A job deleted while it runs (DELETE /v1/jobs/{id}) is cancelled,
// and its folder removed once its fit has stopped (release).
//
// The queue is State's table of jobs; notify() wakes the workers when one is added; a job is taken
// by one worker only (claimed under the pool's lock). Every change of a job a worker makes is
// announced on JobEvents. A job that was
// running when the server stopped or died is taken first and resumed from its checkpoint
// (FitOptions::resume). Cancelling is best effort: the fit's callback returns abort at its next
// round (the level store's build checks between images); the job ends 'cancelled', its checkpoint
// kept. stop() interrupts a running fit the same way but leaves the job 'running', to be resumed.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include <nlohmann/json.hpp>

#include "job_events.h"
#include "paths.h"
#include "state.h"
#include "vk/vulkan.h"

namespace btf::server {

class Worker {
public:
    enum class DeviceState { opening, ready, failed };
    struct DeviceStatus {
        DeviceState state = DeviceState::opening;
        std::string text;  // the device (ready) or the reason (failed)
    };

    // `on_device_failure` is called (from a worker's thread) when the device cannot be opened.
    Worker(State& state, JobEvents& events, ServerPaths paths, vk::ContextOptions device_options, std::size_t slots,
           std::function<void(const std::string&)> on_device_failure);
    ~Worker();
    Worker(const Worker&) = delete;
    Worker& operator=(const Worker&) = delete;

    void start();
    // A job was queued.
    void notify();
    // Ends the threads; a running fit is interrupted and its job stays 'running'.
    void stop();

    // Asks the job to stop (whether it is running now or about to start).
    void request_cancel(const std::string& id);
    bool cancel_requested(const std::string& id) const;
    // The live progress of the job when it is running now.
    std::optional<nlohmann::json> progress(const std::string& id) const;
    DeviceStatus device() const;

    // A job is given up after this many starts (each start after the first is a resume).
    static constexpr int64_t kMaxAttempts = 5;

private:
    void run();
    // The next job nobody runs, claimed for this thread; nullopt when there is none.
    std::optional<JobRecord> claim();
    void release(const std::string& id);
    void run_job(const JobRecord& job, const vk::Context& ctx);
    bool should_abort(const std::string& id) const;  // cancelled or stopping
    void set_progress(const std::string& id, nlohmann::json progress);
    void finish(const std::string& id, JobState state, const nlohmann::json& error, const nlohmann::json& result,
                const nlohmann::json& progress);
    // Logs `why` and waits `pause`, doubled first (1..64 s; the caller resets it once a job runs
    // cleanly); false when the worker is stopping.
    bool back_off(const std::string& why, std::chrono::seconds& pause);

    State& state_;
    JobEvents& events_;
    const ServerPaths paths_;
    const vk::ContextOptions device_options_;
    const std::size_t slots_;
    const std::function<void(const std::string&)> on_device_failure_;

    mutable std::mutex mutex_;
    std::condition_variable wake_;
    bool stopping_ = false;
    uint64_t notices_ = 0;  // notify() calls so far: a thread that saw the queue empty waits for the next
    std::set<std::string> cancels_;
    std::unordered_map<std::string, nlohmann::json> running_;  // the jobs running now and their progress
    std::size_t devices_ready_ = 0;
    DeviceStatus device_;
    std::vector<std::thread> threads_;
};

}  // namespace btf::server
