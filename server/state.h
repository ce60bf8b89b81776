// The server's durable state: datasets and jobs in SQLite (DATA_DIR/server.db; write-ahead log,
// synchronous=FULL, so that a state change that was answered survives kill -9 and power loss).
// Every method is one statement or one transaction under the object's mutex: safe from the HTTP
// threads and the worker at once.
//
// A job's life: queued -> running -> succeeded | failed | cancelled, or queued -> cancelled. The
// queue is the table itself: the worker takes the oldest runnable job, and a job that was running
// when the server died (state still 'running') is taken first and resumed from its checkpoint.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/job_state.h"
#include "sqlite.h"

namespace btf::server {

struct DatasetRecord {
    std::string id;              // SHA-256 of the uploaded bytes, 64 hex digits
    uint64_t bytes = 0;
    nlohmann::json summary;      // what the reader found (name, format, size, directions)
    std::string created_at;      // RFC 3339, UTC
};

struct JobRecord {
    std::string id;              // 32 hex digits, random
    std::string dataset;
    JobState state = JobState::queued;  // job_state.h: named only in the database and the JSON
    nlohmann::json options;      // normalised: every field (fit_settings.h)
    int64_t attempts = 0;        // times the worker has started it (> 1: resumed after a restart)
    std::string created_at;
    std::optional<std::string> started_at, finished_at;
    nlohmann::json error;        // null, or {"code", "message", "details"} of a failed job
    nlohmann::json result;       // null, or what a succeeded job produced
    nlohmann::json progress;     // null, or the last progress recorded when the job stopped

    bool done() const { return job_state_is_final(state); }
};

// A time as RFC 3339 UTC ("2026-12-13T18:04:05Z", to the second: the database's format, which sorts
// as text), and the current time so.
std::string utc_time(std::chrono::system_clock::time_point time);
std::string utc_now();

class State {
public:
    // `max_bytes`: the database file may grow to this size at most (SQLite's max_page_count; never
    // below what it already holds); a write beyond fails with SQLite's "database or disk is full",
    // which the routes answer 507 and the worker treats as a full disk (storage.h).
    explicit State(const std::filesystem::path& db_file, std::optional<uint64_t> max_bytes = std::nullopt);

    // False when a dataset with this id is already recorded (nothing changes then).
    bool insert_dataset(const DatasetRecord& record);
    std::optional<DatasetRecord> dataset(const std::string& id);
    // The datasets in upload order (created_at, then id), `limit` of them after `after`; `next` is the
    // position of the page's last one when more follow.
    struct DatasetPosition {
        std::string created_at, id;
    };
    struct DatasetPage {
        std::vector<DatasetRecord> datasets;
        std::optional<DatasetPosition> next;
    };
    DatasetPage datasets(const std::optional<DatasetPosition>& after, std::size_t limit);

    // Marks a dataset deleted (its row stays for the jobs that used it; dataset() no longer finds it)
    // unless a queued or running job uses it. `store_keys` receives the level stores that only its
    // jobs used, for the caller to remove with the file.
    enum class DatasetDeletion { deleted, not_found, in_use };
    DatasetDeletion delete_dataset(const std::string& id, std::vector<std::string>* store_keys);

    // A job is inserted only while its dataset exists. With an Idempotency-Key, a key seen before
    // (within kIdempotencyKeySeconds) inserts nothing: it answers the job it made then (replayed), or
    // key_reused when it came with another request.
    struct IdempotencyKey {
        std::string key, request_hash;
    };
    struct JobInsertion {
        enum Outcome { inserted, replayed, key_reused, no_dataset } outcome;
        std::string job;  // the job inserted, or the one the key made before
    };
    static constexpr int64_t kIdempotencyKeySeconds = 24 * 3600;
    JobInsertion insert_job(const JobRecord& record, const std::optional<IdempotencyKey>& key = std::nullopt);
    // A job that is not deleted.
    std::optional<JobRecord> job(const std::string& id);
    // The jobs in submission order, `limit` of them after position `after` (0: from the first); `next`
    // is the `after` of the next page when more follow.
    struct JobPage {
        std::vector<JobRecord> jobs;
        std::optional<int64_t> next;
    };
    JobPage jobs(int64_t after, std::size_t limit);
    // Deletes a job: job() and jobs() no longer find it, a queued one is cancelled, its idempotency key
    // forgotten. `stopping`: it was running, and its fit must be stopped (Worker::request_cancel) before
    // its files are removed; `deleted`: nothing runs it, its files can go now.
    enum class JobDeletion { deleted, stopping, not_found };
    JobDeletion delete_job(const std::string& id);
    // The retention: deletes the jobs that finished before `finished_before` (RFC 3339 UTC, utc_now's
    // format) and returns their ids, whose files the caller removes.
    std::vector<std::string> expire_finished_jobs(const std::string& finished_before);
    bool job_deleted(const std::string& id);
    // A deleted job left 'running' (the server stopped, or its storage paused it, before its fit
    // ended) is ended 'cancelled', never resumed: at the start for all (before the workers), by a
    // worker for the one it let go. Returns how many.
    std::size_t settle_deleted_jobs(const std::optional<std::string>& id = std::nullopt);
    // The job to run next: one left 'running' (interrupted) first, else the oldest queued one; jobs
    // for which `taken` is true (another worker runs them) are passed over.
    std::optional<JobRecord> next_runnable(const std::function<bool(const std::string&)>& taken = {});
    // Marks a queued or interrupted job running and counts the attempt; false when it is neither any more.
    bool start_job(const std::string& id);
    // Takes back the attempt start_job counted: the job stopped for the server's reasons (its storage
    // full), not its own, and must not be given up for them (Worker::kMaxAttempts).
    void forgive_attempt(const std::string& id);
    // Ends a job (state succeeded, failed or cancelled) with what it leaves.
    void finish_job(const std::string& id, JobState state, const nlohmann::json& error, const nlohmann::json& result,
                    const nlohmann::json& progress);
    // Records the level store a job opened or is building (State::delete_dataset removes it with the dataset).
    void set_store_key(const std::string& id, const std::string& key);
    // queued -> cancelled; false when the job was not queued.
    bool cancel_queued(const std::string& id);

    // SQLite's PRAGMA integrity_check: "ok" when the database is sound.
    std::string integrity_check();

private:
    std::mutex mutex_;
    sql::Database db_;
};

}  // namespace btf::server
