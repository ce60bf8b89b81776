#include "worker.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "base/error.h"
#include "data/dataset.h"
#include "data/level_store.h"
#include "fit/fit_settings.h"
#include "model/model_file.h"
#include "report/fit_report.h"
#include "run/fit_run.h"

#include "digest.h"
#include "storage.h"

namespace btf::server {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json fit_progress_json(const FitProgress& p) {
    return {{"stage", "fitting"},   {"level", p.level},       {"levels_total", p.levels_total}, {"level_index", p.level_index},
            {"tile", p.tile},       {"tiles", p.tiles},       {"round", p.round},               {"active", p.active},
            {"texels", p.texels},   {"rms", p.rms},           {"done", p.done},
            {"eta", p.eta < 0 ? json(nullptr) : json(p.eta)}, {"seconds", p.seconds}};
}

json failure(const std::string& code, const std::string& message) {
    return {{"code", code}, {"message", message}, {"details", json::object()}};
}

// A job stopped because the data folder's storage is full.
class StoragePause : public Error {
public:
    using Error::Error;
};

}  // namespace

Worker::Worker(State& state, JobEvents& events, ServerPaths paths, vk::ContextOptions device_options, std::size_t slots,
               std::function<void(const std::string&)> on_device_failure)
    : state_(state),
      events_(events),
      paths_(std::move(paths)),
      device_options_(std::move(device_options)),
      slots_(std::max<std::size_t>(1, slots)),
      on_device_failure_(std::move(on_device_failure)) {}

Worker::~Worker() { stop(); }

void Worker::start() {
    for (std::size_t i = 0; i < slots_; ++i) threads_.emplace_back([this] { run(); });
}

void Worker::notify() {
    {
        std::lock_guard lock(mutex_);
        ++notices_;
    }
    wake_.notify_all();
}

void Worker::stop() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : threads_)
        if (t.joinable()) t.join();
    threads_.clear();
}

void Worker::request_cancel(const std::string& id) {
    events_.record(id, [&] {
        std::lock_guard lock(mutex_);
        cancels_.insert(id);
    });
}

bool Worker::cancel_requested(const std::string& id) const {
    std::lock_guard lock(mutex_);
    return cancels_.count(id) != 0;
}

std::optional<json> Worker::progress(const std::string& id) const {
    std::lock_guard lock(mutex_);
    const auto it = running_.find(id);
    if (it == running_.end() || it->second.is_null()) return std::nullopt;
    return it->second;
}

Worker::DeviceStatus Worker::device() const {
    std::lock_guard lock(mutex_);
    return device_;
}

bool Worker::should_abort(const std::string& id) const {
    std::lock_guard lock(mutex_);
    return stopping_ || cancels_.count(id) != 0;
}

void Worker::set_progress(const std::string& id, json progress) {
    events_.record(id, [&] {
        std::lock_guard lock(mutex_);
        running_[id] = std::move(progress);
    });
}

void Worker::finish(const std::string& id, JobState state, const json& error, const json& result, const json& progress) {
    events_.record(id, [&] { state_.finish_job(id, state, error, result, progress); });
}

std::optional<JobRecord> Worker::claim() {
    std::lock_guard lock(mutex_);
    std::optional<JobRecord> job = state_.next_runnable([this](const std::string& id) { return running_.count(id) != 0; });
    if (job) running_[job->id] = nullptr;
    return job;
}

void Worker::release(const std::string& id) {
    // Deleted while it ran (DELETE /v1/jobs/{id}): now that nothing writes its folder, it goes.
    try {
        if (state_.job_deleted(id)) {
            state_.settle_deleted_jobs(id);
            paths_.remove_job_files(id);
        }
    } catch (const std::exception& e) {  // the database fails: the next start sweeps it
        std::fprintf(stderr, "btf-server: error: removing deleted job %s: %s\n", id.c_str(), e.what());
    }
    events_.record(id, [&] {
        std::lock_guard lock(mutex_);
        cancels_.erase(id);
        running_.erase(id);
    });
}

void Worker::run() {
    std::optional<vk::Context> ctx;
    try {
        {
            // One context at a time (--jobs N opens N): lavapipe's LLVM initialises shared state when
            // a device is created, racily under ThreadSanitizer when two workers start together.
            static std::mutex opening;
            std::lock_guard lock(opening);
            ctx.emplace(device_options_);
        }
        std::lock_guard lock(mutex_);
        if (++devices_ready_ == slots_ && device_.state == DeviceState::opening) device_ = {DeviceState::ready, ctx->describe()};
    } catch (const std::exception& e) {
        {
            std::lock_guard lock(mutex_);
            device_ = {DeviceState::failed, cat("cannot open the Vulkan device: ", e.what())};
        }
        if (on_device_failure_) on_device_failure_(device().text);
        return;
    }
    std::fprintf(stderr, "btf-server: device %s\n", ctx->describe().c_str());
    std::chrono::seconds pause{0};  // the back-off while storage fails
    for (;;) {
        uint64_t notices = 0;
        {
            std::lock_guard lock(mutex_);
            if (stopping_) return;
            notices = notices_;
        }
        std::optional<JobRecord> job;
        try {
            job = claim();
        } catch (const std::exception& e) {
            std::fprintf(stderr, "btf-server: error: reading the job queue: %s\n", e.what());
            if (!back_off(e.what(), pause)) return;
            continue;
        }
        if (!job) {
            std::unique_lock lock(mutex_);
            wake_.wait(lock, [&] { return stopping_ || notices_ != notices; });
            continue;
        }
        std::optional<std::string> pause_reason;  // set when the job's end could not be recorded: wait, then retry
        try {
            if (cancel_requested(job->id)) {
                finish(job->id, JobState::cancelled, nullptr, nullptr, job->progress);
            } else if (job->attempts >= kMaxAttempts) {
                finish(job->id, JobState::failed, failure("interrupted", cat("the job was interrupted ", job->attempts, " times; given up")),
                       nullptr, job->progress);
            } else {
                bool started = false;
                events_.record(job->id, [&] { return started = state_.start_job(job->id); });
                if (started) run_job(*job, *ctx);
            }
            pause = std::chrono::seconds(0);
        } catch (const StoragePause& e) {  // the job stays 'running' and resumes its checkpoint after the pause
            try {
                state_.forgive_attempt(job->id);
            } catch (const std::exception&) {  // the database is full too: the attempt stays counted
            }
            pause_reason = cat("job ", job->id, " paused: ", e.what());
        } catch (const std::exception& e) {
            std::fprintf(stderr, "btf-server: error: job %s: %s\n", job->id.c_str(), e.what());
            try {
                finish(job->id, JobState::failed, failure("internal", without_folder(e.what(), paths_.root)), nullptr, nullptr);
            } catch (const std::exception&) {  // the database itself fails: the job stays to be retried
                pause_reason = e.what();
            }
        }
        release(job->id);
        if (pause_reason && !back_off(*pause_reason, pause)) return;
    }
}

bool Worker::back_off(const std::string& why, std::chrono::seconds& pause) {
    // 1, 2, 4 ... 64 s between tries while storage (or the database) fails: a full disk never makes
    // the worker spin or flood its log, and a job resumes by itself once space returns.
    pause = std::clamp(pause * 2, std::chrono::seconds(1), std::chrono::seconds(64));
    std::fprintf(stderr, "btf-server: %s; trying again in %lld s\n", why.c_str(), static_cast<long long>(pause.count()));
    std::unique_lock lock(mutex_);
    wake_.wait_for(lock, pause, [&] { return stopping_; });
    return !stopping_;
}

void Worker::run_job(const JobRecord& job, const vk::Context& ctx) {
    const std::string& id = job.id;
    // Started before (a restart), or paused for storage after its checkpoint was written (the pause
    // forgives the attempt): continue the checkpoint.
    std::error_code ec;
    const bool resume = job.attempts > 0 || fs::exists(paths_.checkpoint(id), ec);
    set_progress(id, {{"stage", "reading the dataset"}});
    std::fprintf(stderr, "btf-server: job %s %s\n", id.c_str(), resume ? "resumed" : "started");
    json progress = nullptr;
    try {
        const FitSettings spec = fit_settings_from_json(job.options);
        const Dataset dataset = Dataset::open(paths_.dataset_file(job.dataset), dataset_options(spec));

        StoreCallbacks callbacks;
        callbacks.progress = [this, &id](std::size_t done, std::size_t total) {
            set_progress(id, {{"stage", "building the level store"}, {"images_done", done}, {"images_total", total}});
        };
        callbacks.cancelled = [this, &id] { return should_abort(id); };
        callbacks.keyed = [this, &id](const std::string& key) { state_.set_store_key(id, key); };
        bool reused = false;
        const LevelStore store = LevelStore::open_or_build(dataset, paths_.stores(), spec.store, callbacks, &reused);

        FitRun run;
        run.settings = spec;
        run.checkpoint = paths_.checkpoint(id);
        run.resume = resume;
        run.model_file = paths_.model(id);
        run.dataset = &dataset;
        // The model is named as the dataset was uploaded (its record's name), not by the archive's hash.
        if (const auto record = state_.dataset(job.dataset)) run.source_name = record->summary.value("name", std::string());
        fs::create_directories(paths_.job_dir(id));
        // The model is durable before the checkpoint is removed (run_fit), and the checkpoint removed
        // before the job is marked succeeded, so that a client that sees "succeeded" sees the finished
        // data folder (a crash in between refits the job).
        const FinishedFit finished = run_fit(ctx, store, run, [&](const FitProgress& p) {
            progress = fit_progress_json(p);
            set_progress(id, progress);
            return should_abort(id) ? CallbackReturn::abort : CallbackReturn::proceed;
        });
        const FitResult& result = finished.result;
        const ModelFile& model = finished.written->model;
        const fs::path& model_file = run.model_file;

        json levels = json::array();
        for (const LevelReport& r : result.levels) levels.push_back(level_report_json(r, spec.fit.holdout > 0));
        const json outcome = {{"model", {{"bytes", fs::file_size(model_file)}, {"sha256", sha256_file_hex(model_file)},
                                         {"shape", model.shape.describe()}}},
                              {"levels", levels},
                              {"seconds", result.seconds},
                              {"resumed_tiles", result.resumed_tiles},
                              {"pruned_lobes", result.pruned_lobes},
                              {"device", ctx.describe()},
                              {"store", {{"key", store.key()}, {"reused", reused}, {"bytes", store.total_bytes()}}}};
        if (!progress.is_null()) {
            progress["done"] = 1.0;
            progress["eta"] = 0.0;
        }
        finish(id, JobState::succeeded, nullptr, outcome, progress);
        std::fprintf(stderr, "btf-server: job %s succeeded (%.1f s)\n", id.c_str(), result.seconds);
    } catch (const Cancelled&) {
        if (cancel_requested(id)) {
            finish(id, JobState::cancelled, nullptr, nullptr, progress);
            std::fprintf(stderr, "btf-server: job %s cancelled\n", id.c_str());
        } else {
            std::fprintf(stderr, "btf-server: job %s interrupted by the shutdown; it resumes at the next start\n", id.c_str());
        }
    } catch (const Error& e) {
        // The data folder's disk is full: not the job's fault, and its error could not be recorded
        // anyway; it pauses (Worker::back_off) and resumes from its checkpoint.
        if (says_storage_is_full(e.what()) || storage_low(paths_.root)) throw StoragePause(without_folder(e.what(), paths_.root));
        finish(id, JobState::failed, failure("fit_failed", without_folder(e.what(), paths_.root)), nullptr, progress);
        std::fprintf(stderr, "btf-server: job %s failed: %s\n", id.c_str(), e.what());
    }
}

}  // namespace btf::server
