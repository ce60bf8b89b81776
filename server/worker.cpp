#include "worker.h"

#include <cstdio>
#include <filesystem>

#include "dataset.h"
#include "error.h"
#include "fit_report.h"
#include "fitter.h"
#include "job_options.h"
#include "level_store.h"
#include "model_file.h"
#include "scene_weights.h"

#include "digest.h"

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

}  // namespace

Worker::Worker(State& state, ServerPaths paths, vk::ContextOptions device_options,
               std::function<void(const std::string&)> on_device_failure)
    : state_(state),
      paths_(std::move(paths)),
      device_options_(std::move(device_options)),
      on_device_failure_(std::move(on_device_failure)) {}

Worker::~Worker() { stop(); }

void Worker::start() { thread_ = std::thread([this] { run(); }); }

void Worker::notify() {
    {
        std::lock_guard lock(mutex_);
        notified_ = true;
    }
    wake_.notify_all();
}

void Worker::stop() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
    if (thread_.joinable()) thread_.join();
}

void Worker::request_cancel(const std::string& id) {
    std::lock_guard lock(mutex_);
    cancels_.insert(id);
}

bool Worker::cancel_requested(const std::string& id) const {
    std::lock_guard lock(mutex_);
    return cancels_.count(id) != 0;
}

std::optional<json> Worker::progress(const std::string& id) const {
    std::lock_guard lock(mutex_);
    if (id != current_ || progress_.is_null()) return std::nullopt;
    return progress_;
}

Worker::DeviceStatus Worker::device() const {
    std::lock_guard lock(mutex_);
    return device_;
}

bool Worker::should_abort(const std::string& id) const {
    std::lock_guard lock(mutex_);
    return stopping_ || cancels_.count(id) != 0;
}

void Worker::set_progress(json progress) {
    std::lock_guard lock(mutex_);
    progress_ = std::move(progress);
}

void Worker::run() {
    std::optional<vk::Context> ctx;
    try {
        ctx.emplace(device_options_);
        std::lock_guard lock(mutex_);
        device_ = {DeviceState::ready, ctx->describe()};
    } catch (const std::exception& e) {
        {
            std::lock_guard lock(mutex_);
            device_ = {DeviceState::failed, cat("cannot open the Vulkan device: ", e.what())};
        }
        if (on_device_failure_) on_device_failure_(device().text);
        return;
    }
    std::fprintf(stderr, "btf-server: device %s\n", ctx->describe().c_str());
    for (;;) {
        {
            std::lock_guard lock(mutex_);
            if (stopping_) return;
            notified_ = false;
        }
        std::optional<JobRecord> job;
        try {
            job = state_.next_runnable();
        } catch (const std::exception& e) {
            std::fprintf(stderr, "btf-server: error: reading the job queue: %s\n", e.what());
        }
        if (!job) {
            std::unique_lock lock(mutex_);
            wake_.wait(lock, [this] { return stopping_ || notified_; });
            continue;
        }
        try {
            if (cancel_requested(job->id)) {
                state_.finish_job(job->id, "cancelled", nullptr, nullptr, job->progress);
            } else if (job->attempts >= kMaxAttempts) {
                state_.finish_job(job->id, "failed",
                                  failure("interrupted", cat("the job was interrupted ", job->attempts, " times; given up")),
                                  nullptr, job->progress);
            } else if (state_.start_job(job->id)) {
                run_job(*job, *ctx);
            }
        } catch (const std::exception& e) {
            std::fprintf(stderr, "btf-server: error: job %s: %s\n", job->id.c_str(), e.what());
            try {
                state_.finish_job(job->id, "failed", failure("internal", e.what()), nullptr, nullptr);
            } catch (const std::exception&) {  // the database itself fails: the job stays to be retried
            }
        }
        std::lock_guard lock(mutex_);
        cancels_.erase(job->id);
        current_.clear();
        progress_ = nullptr;
    }
}

void Worker::run_job(const JobRecord& job, const vk::Context& ctx) {
    const std::string& id = job.id;
    const bool resume = job.attempts > 0;  // started before: continue its checkpoint
    {
        std::lock_guard lock(mutex_);
        current_ = id;
        progress_ = {{"stage", "reading the dataset"}};
    }
    std::fprintf(stderr, "btf-server: job %s %s\n", id.c_str(), resume ? "resumed" : "started");
    json progress = nullptr;
    try {
        const JobSpec spec = parse_job_options(job.options);
        DatasetOptions dataset_options;
        dataset_options.decode = spec.decode;
        const Dataset dataset = Dataset::open(paths_.dataset_file(job.dataset), dataset_options);

        StoreCallbacks callbacks;
        callbacks.progress = [this](std::size_t done, std::size_t total) {
            set_progress({{"stage", "building the level store"}, {"images_done", done}, {"images_total", total}});
        };
        callbacks.cancelled = [this, &id] { return should_abort(id); };
        bool reused = false;
        const LevelStore store = LevelStore::open_or_build(dataset, paths_.stores(), spec.store, callbacks, &reused);

        FitOptions options = spec.fit;
        options.weights = scene_weights(store.sample_lights(), store.sample_views(), spec.max_light_angle, spec.max_view_angle);
        options.checkpoint = paths_.checkpoint(id);
        options.resume = resume;
        fs::create_directories(paths_.job_dir(id));
        const FitResult result = fit_store(ctx, store, options, [&](const FitProgress& p) {
            progress = fit_progress_json(p);
            set_progress(progress);
            return should_abort(id) ? CallbackReturn::abort : CallbackReturn::proceed;
        });

        ModelFile model = result.model;
        model.precision = spec.model_precision;
        model.color = dataset.decode() == Decode::srgb ? "srgb-decoded" : "stored";
        const fs::path model_file = paths_.model(id);
        write_model(model_file, model);
        write_fit_report(model_file, model, result, dataset, store, ctx.describe());

        json levels = json::array();
        for (const LevelReport& r : result.levels) levels.push_back(level_report_json(r, options.holdout > 0));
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
        // The model holds it all now. Removed before the job is marked succeeded, so that a client
        // that sees "succeeded" sees the finished data folder (a crash in between refits the job).
        fs::remove_all(options.checkpoint);
        state_.finish_job(id, "succeeded", nullptr, outcome, progress);
        std::fprintf(stderr, "btf-server: job %s succeeded (%.1f s)\n", id.c_str(), result.seconds);
    } catch (const Cancelled&) {
        if (cancel_requested(id)) {
            state_.finish_job(id, "cancelled", nullptr, nullptr, progress);
            std::fprintf(stderr, "btf-server: job %s cancelled\n", id.c_str());
        } else {
            std::fprintf(stderr, "btf-server: job %s interrupted by the shutdown; it resumes at the next start\n", id.c_str());
        }
    } catch (const Error& e) {
        state_.finish_job(id, "failed", failure("fit_failed", e.what()), nullptr, progress);
        std::fprintf(stderr, "btf-server: job %s failed: %s\n", id.c_str(), e.what());
    }
}

}  // namespace btf::server
