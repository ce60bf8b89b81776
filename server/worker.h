// The fitting worker: one thread that owns the Vulkan device and runs the jobs one at a time, off the
// HTTP threads, exactly as btf-fit runs a fit (the dataset read, its level store built or found in
// the cache, btf::fit_store with a checkpoint, the model written atomically). Nothing of the
// pipeline is re-implemented here.
//
// The queue is State's table of jobs; notify() wakes the worker when one is added. A job that was
// running when the server stopped or died is taken first and resumed from its checkpoint
// (FitOptions::resume). Cancelling is best effort: the fit's callback returns abort at its next
// round (the level store's build checks between images); the job ends 'cancelled', its checkpoint
// kept. stop() interrupts a running fit the same way but leaves the job 'running', to be resumed.
#pragma once

#include <condition_variable>
#include <functional>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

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

    // `on_device_failure` is called (from the worker's thread) when the device cannot be opened.
    Worker(State& state, ServerPaths paths, vk::ContextOptions device_options,
           std::function<void(const std::string&)> on_device_failure);
    ~Worker();
    Worker(const Worker&) = delete;
    Worker& operator=(const Worker&) = delete;

    void start();
    // A job was queued.
    void notify();
    // Ends the thread; a running fit is interrupted and its job stays 'running'.
    void stop();

    // Asks the job to stop (whether it is running now or about to start).
    void request_cancel(const std::string& id);
    bool cancel_requested(const std::string& id) const;
    // The live progress of the job when it is the one running now.
    std::optional<nlohmann::json> progress(const std::string& id) const;
    DeviceStatus device() const;

    // A job is given up after this many starts (each start after the first is a resume).
    static constexpr int64_t kMaxAttempts = 5;

private:
    void run();
    void run_job(const JobRecord& job, const vk::Context& ctx);
    bool should_abort(const std::string& id) const;  // cancelled or stopping
    void set_progress(nlohmann::json progress);

    State& state_;
    const ServerPaths paths_;
    const vk::ContextOptions device_options_;
    const std::function<void(const std::string&)> on_device_failure_;

    mutable std::mutex mutex_;
    std::condition_variable wake_;
    bool stopping_ = false, notified_ = false;
    std::set<std::string> cancels_;
    std::string current_;            // the job running now ("" when none)
    nlohmann::json progress_;        // its progress
    DeviceStatus device_;
    std::thread thread_;
};

}  // namespace btf::server
