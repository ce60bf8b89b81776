#include "state.h"

#include <algorithm>
#include <chrono>
#include <ctime>

#include "base/error.h"

namespace btf::server {
namespace {

// 1: datasets, jobs. 2: datasets.deleted_at, idempotency keys. 3: jobs.store_key. 4: jobs.deleted_at.
constexpr int kSchemaVersion = 4;

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS datasets (
  id         TEXT PRIMARY KEY,          -- SHA-256 hex of the uploaded bytes
  bytes      INTEGER NOT NULL,
  summary    TEXT NOT NULL,             -- JSON
  created_at TEXT NOT NULL,
  deleted_at TEXT                       -- set by DELETE: the file is gone, the row stays for the jobs that used it
);
CREATE TABLE IF NOT EXISTS jobs (
  seq         INTEGER PRIMARY KEY AUTOINCREMENT,  -- submission order
  id          TEXT NOT NULL UNIQUE,
  dataset     TEXT NOT NULL REFERENCES datasets(id),
  state       TEXT NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
  options     TEXT NOT NULL,          -- JSON, normalised
  attempts    INTEGER NOT NULL DEFAULT 0,
  created_at  TEXT NOT NULL,
  started_at  TEXT,
  finished_at TEXT,
  error       TEXT,                   -- JSON
  result      TEXT,                   -- JSON
  progress    TEXT,                   -- JSON
  store_key   TEXT,                   -- the level store the job opened or built (set once known)
  deleted_at  TEXT                    -- set by DELETE or the retention: its files are removed, the row stays
                                      -- (for the stores its dataset's deletion removes)
);
CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs(state, seq);
CREATE INDEX IF NOT EXISTS jobs_by_dataset ON jobs(dataset, state);
CREATE TABLE IF NOT EXISTS idempotency (
  key          TEXT PRIMARY KEY,        -- the client's Idempotency-Key
  request_hash TEXT NOT NULL,           -- SHA-256 of the request it came with
  job          TEXT NOT NULL REFERENCES jobs(id),
  created_at   INTEGER NOT NULL         -- seconds since the epoch; keys expire after kIdempotencyKeySeconds
);
)sql";

constexpr const char* kMigrateFrom1 = "ALTER TABLE datasets ADD COLUMN deleted_at TEXT;";
constexpr const char* kMigrateFrom2 = "ALTER TABLE jobs ADD COLUMN store_key TEXT;";
constexpr const char* kMigrateFrom3 = "ALTER TABLE jobs ADD COLUMN deleted_at TEXT;";

int64_t unix_now() {
    return std::chrono::duration_cast<std::chrono::seconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

constexpr const char* kJobColumns =
    "id, dataset, state, options, attempts, created_at, started_at, finished_at, error, result, progress";

nlohmann::json parse_column(const std::optional<std::string>& text) {
    return text ? nlohmann::json::parse(*text) : nlohmann::json();
}

std::optional<std::string> json_column(const nlohmann::json& value) {
    if (value.is_null()) return std::nullopt;
    return value.dump();
}

JobRecord read_job(const sql::Statement& s) {
    JobRecord r;
    r.id = s.text(0);
    r.dataset = s.text(1);
    const std::optional<JobState> state = parse_job_state(s.text(2));
    require(state.has_value(), "job ", r.id, ": unknown state '", s.text(2), "' in the database");
    r.state = *state;
    r.options = nlohmann::json::parse(s.text(3));
    r.attempts = s.integer(4);
    r.created_at = s.text(5);
    r.started_at = s.optional_text(6);
    r.finished_at = s.optional_text(7);
    r.error = parse_column(s.optional_text(8));
    r.result = parse_column(s.optional_text(9));
    r.progress = parse_column(s.optional_text(10));
    return r;
}

DatasetRecord read_dataset(const sql::Statement& s) {
    return {s.text(0), uint64_t(s.integer(1)), nlohmann::json::parse(s.text(2)), s.text(3)};
}

}  // namespace

std::string utc_now() { return utc_time(std::chrono::system_clock::now()); }

std::string utc_time(std::chrono::system_clock::time_point time) {
    const std::time_t t = std::chrono::system_clock::to_time_t(time);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char text[32];
    std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return text;
}

State::State(const std::filesystem::path& db_file, std::optional<uint64_t> max_bytes) : db_(db_file) {
    const std::string version = db_.query_text("PRAGMA user_version");
    require(version == "0" || version == "1" || version == "2" || version == "3" || version == std::to_string(kSchemaVersion), db_file.string(),
            ": schema version ", version, " is not this server's (", kSchemaVersion, ")");
    sql::Transaction t(db_);
    if (version == "1") db_.exec(kMigrateFrom1);
    if (version == "1" || version == "2") db_.exec(kMigrateFrom2);
    if (version == "1" || version == "2" || version == "3") db_.exec(kMigrateFrom3);
    db_.exec(kSchema);
    db_.exec(cat("PRAGMA user_version = ", kSchemaVersion));
    t.commit();
    if (max_bytes) {
        const uint64_t page = std::stoull(db_.query_text("PRAGMA page_size"));
        db_.exec(cat("PRAGMA max_page_count = ", std::max<uint64_t>(1, *max_bytes / page)));
    }
}

bool State::insert_dataset(const DatasetRecord& record) {
    std::lock_guard lock(mutex_);
    db_.prepare("INSERT OR IGNORE INTO datasets (id, bytes, summary, created_at) VALUES (?1, ?2, ?3, ?4)")
        .bind(1, record.id)
        .bind(2, int64_t(record.bytes))
        .bind(3, record.summary.dump())
        .bind(4, record.created_at)
        .run();
    if (db_.changes() == 1) return true;
    // Deleted before: the same bytes are back.
    db_.prepare("UPDATE datasets SET deleted_at = NULL, created_at = ?2 WHERE id = ?1 AND deleted_at IS NOT NULL")
        .bind(1, record.id)
        .bind(2, record.created_at)
        .run();
    return db_.changes() == 1;
}

std::optional<DatasetRecord> State::dataset(const std::string& id) {
    std::lock_guard lock(mutex_);
    sql::Statement s = db_.prepare("SELECT id, bytes, summary, created_at FROM datasets WHERE id = ?1 AND deleted_at IS NULL");
    s.bind(1, id);
    if (!s.step()) return std::nullopt;
    return read_dataset(s);
}

State::DatasetPage State::datasets(const std::optional<DatasetPosition>& after, std::size_t limit) {
    std::lock_guard lock(mutex_);
    sql::Statement s = db_.prepare(
        "SELECT id, bytes, summary, created_at FROM datasets WHERE deleted_at IS NULL AND (?1 IS NULL OR (created_at, id) > (?1, ?2)) "
        "ORDER BY created_at, id LIMIT ?3");
    s.bind(1, after ? std::optional(after->created_at) : std::nullopt)
        .bind(2, after ? std::optional(after->id) : std::nullopt)
        .bind(3, int64_t(limit) + 1);  // one more than asked: whether another page follows
    DatasetPage page;
    while (s.step()) {
        if (page.datasets.size() == limit) {
            page.next = DatasetPosition{page.datasets.back().created_at, page.datasets.back().id};
            break;
        }
        page.datasets.push_back(read_dataset(s));
    }
    return page;
}

State::DatasetDeletion State::delete_dataset(const std::string& id, std::vector<std::string>* store_keys) {
    std::lock_guard lock(mutex_);
    sql::Transaction t(db_);
    sql::Statement exists = db_.prepare("SELECT 1 FROM datasets WHERE id = ?1 AND deleted_at IS NULL");
    exists.bind(1, id);
    if (!exists.step()) return DatasetDeletion::not_found;
    sql::Statement active = db_.prepare("SELECT 1 FROM jobs WHERE dataset = ?1 AND state IN ('queued', 'running') LIMIT 1");
    active.bind(1, id);
    if (active.step()) return DatasetDeletion::in_use;
    db_.prepare("UPDATE datasets SET deleted_at = ?2 WHERE id = ?1").bind(1, id).bind(2, utc_now()).run();
    if (store_keys) {
        // The level stores its jobs opened, whatever became of them (a succeeded job of schema 2 has
        // the key in its result only), unless a job of another dataset used the same one.
        sql::Statement keys = db_.prepare(
            "WITH used AS (SELECT dataset, COALESCE(store_key, json_extract(result, '$.store.key')) AS key FROM jobs) "
            "SELECT DISTINCT key FROM used WHERE dataset = ?1 AND key IS NOT NULL "
            "AND key NOT IN (SELECT key FROM used WHERE dataset != ?1 AND key IS NOT NULL)");
        keys.bind(1, id);
        while (keys.step()) store_keys->push_back(keys.text(0));
    }
    t.commit();
    return DatasetDeletion::deleted;
}

void State::set_store_key(const std::string& id, const std::string& key) {
    std::lock_guard lock(mutex_);
    db_.prepare("UPDATE jobs SET store_key = ?2 WHERE id = ?1").bind(1, id).bind(2, key).run();
}

State::JobInsertion State::insert_job(const JobRecord& record, const std::optional<IdempotencyKey>& key) {
    std::lock_guard lock(mutex_);
    sql::Transaction t(db_);
    if (key) {
        db_.prepare("DELETE FROM idempotency WHERE created_at < ?1").bind(1, unix_now() - kIdempotencyKeySeconds).run();
        sql::Statement known = db_.prepare("SELECT request_hash, job FROM idempotency WHERE key = ?1");
        known.bind(1, key->key);
        if (known.step()) return {known.text(0) == key->request_hash ? JobInsertion::replayed : JobInsertion::key_reused, known.text(1)};
    }
    db_.prepare("INSERT INTO jobs (id, dataset, state, options, attempts, created_at) SELECT ?1, ?2, ?3, ?4, 0, ?5 "
                "WHERE EXISTS (SELECT 1 FROM datasets WHERE id = ?2 AND deleted_at IS NULL)")
        .bind(1, record.id)
        .bind(2, record.dataset)
        .bind(3, std::string(job_state_name(record.state)))
        .bind(4, record.options.dump())
        .bind(5, record.created_at)
        .run();
    if (db_.changes() != 1) return {JobInsertion::no_dataset, ""};
    if (key)
        db_.prepare("INSERT INTO idempotency (key, request_hash, job, created_at) VALUES (?1, ?2, ?3, ?4)")
            .bind(1, key->key)
            .bind(2, key->request_hash)
            .bind(3, record.id)
            .bind(4, unix_now())
            .run();
    t.commit();
    return {JobInsertion::inserted, record.id};
}

std::optional<JobRecord> State::job(const std::string& id) {
    std::lock_guard lock(mutex_);
    sql::Statement s = db_.prepare(cat("SELECT ", kJobColumns, " FROM jobs WHERE id = ?1 AND deleted_at IS NULL"));
    s.bind(1, id);
    if (!s.step()) return std::nullopt;
    return read_job(s);
}

State::JobPage State::jobs(int64_t after, std::size_t limit) {
    std::lock_guard lock(mutex_);
    // The columns read_job reads, then seq (column 11): the page's position.
    sql::Statement s = db_.prepare(cat("SELECT ", kJobColumns, ", seq FROM jobs WHERE deleted_at IS NULL AND seq > ?1 ORDER BY seq LIMIT ?2"));
    s.bind(1, after).bind(2, int64_t(limit) + 1);  // one more than asked: whether another page follows
    JobPage page;
    int64_t last = after;
    while (s.step()) {
        if (page.jobs.size() == limit) {
            page.next = last;
            break;
        }
        page.jobs.push_back(read_job(s));
        last = s.integer(11);
    }
    return page;
}

State::JobDeletion State::delete_job(const std::string& id) {
    std::lock_guard lock(mutex_);
    sql::Transaction t(db_);
    sql::Statement s = db_.prepare("SELECT state FROM jobs WHERE id = ?1 AND deleted_at IS NULL");
    s.bind(1, id);
    if (!s.step()) return JobDeletion::not_found;
    const std::string state = s.text(0);
    const std::string now = utc_now();
    // A queued job never starts (start_job takes queued or running ones only).
    db_.prepare("UPDATE jobs SET state = 'cancelled', finished_at = ?2 WHERE id = ?1 AND state = 'queued'").bind(1, id).bind(2, now).run();
    db_.prepare("UPDATE jobs SET deleted_at = ?2 WHERE id = ?1").bind(1, id).bind(2, now).run();
    db_.prepare("DELETE FROM idempotency WHERE job = ?1").bind(1, id).run();  // a retry with its key makes a new job
    t.commit();
    return state == "running" ? JobDeletion::stopping : JobDeletion::deleted;
}

std::vector<std::string> State::expire_finished_jobs(const std::string& finished_before) {
    std::lock_guard lock(mutex_);
    sql::Transaction t(db_);
    sql::Statement s = db_.prepare(
        "UPDATE jobs SET deleted_at = ?2 WHERE deleted_at IS NULL AND state IN ('succeeded', 'failed', 'cancelled') "
        "AND finished_at < ?1 RETURNING id");
    s.bind(1, finished_before).bind(2, utc_now());
    std::vector<std::string> ids;
    while (s.step()) ids.push_back(s.text(0));
    for (const std::string& id : ids) db_.prepare("DELETE FROM idempotency WHERE job = ?1").bind(1, id).run();
    t.commit();
    return ids;
}

bool State::job_deleted(const std::string& id) {
    std::lock_guard lock(mutex_);
    sql::Statement s = db_.prepare("SELECT 1 FROM jobs WHERE id = ?1 AND deleted_at IS NOT NULL");
    s.bind(1, id);
    return s.step();
}

std::size_t State::settle_deleted_jobs(const std::optional<std::string>& id) {
    std::lock_guard lock(mutex_);
    db_.prepare("UPDATE jobs SET state = 'cancelled', finished_at = ?1 "
                "WHERE deleted_at IS NOT NULL AND state IN ('queued', 'running') AND (?2 IS NULL OR id = ?2)")
        .bind(1, utc_now())
        .bind(2, id)
        .run();
    return std::size_t(db_.changes());
}

std::optional<JobRecord> State::next_runnable(const std::function<bool(const std::string&)>& taken) {
    std::lock_guard lock(mutex_);
    sql::Statement s = db_.prepare(cat("SELECT ", kJobColumns,
                                       " FROM jobs WHERE state IN ('running', 'queued') AND deleted_at IS NULL ORDER BY state = 'running' DESC, seq"));
    while (s.step()) {
        JobRecord job = read_job(s);
        if (!taken || !taken(job.id)) return job;
    }
    return std::nullopt;
}

std::string State::integrity_check() {
    std::lock_guard lock(mutex_);
    return db_.query_text("PRAGMA integrity_check");
}

bool State::start_job(const std::string& id) {
    std::lock_guard lock(mutex_);
    db_.prepare("UPDATE jobs SET state = 'running', attempts = attempts + 1, started_at = coalesce(started_at, ?2) "
                "WHERE id = ?1 AND state IN ('queued', 'running')")
        .bind(1, id)
        .bind(2, utc_now())
        .run();
    return db_.changes() == 1;
}

void State::forgive_attempt(const std::string& id) {
    std::lock_guard lock(mutex_);
    db_.prepare("UPDATE jobs SET attempts = attempts - 1 WHERE id = ?1 AND state = 'running' AND attempts > 0").bind(1, id).run();
}

void State::finish_job(const std::string& id, JobState state, const nlohmann::json& error, const nlohmann::json& result,
                       const nlohmann::json& progress) {
    std::lock_guard lock(mutex_);
    db_.prepare("UPDATE jobs SET state = ?2, finished_at = ?3, error = ?4, result = ?5, progress = ?6 WHERE id = ?1")
        .bind(1, id)
        .bind(2, std::string(job_state_name(state)))
        .bind(3, utc_now())
        .bind(4, json_column(error))
        .bind(5, json_column(result))
        .bind(6, json_column(progress))
        .run();
}

bool State::cancel_queued(const std::string& id) {
    std::lock_guard lock(mutex_);
    db_.prepare("UPDATE jobs SET state = 'cancelled', finished_at = ?2 WHERE id = ?1 AND state = 'queued'")
        .bind(1, id)
        .bind(2, utc_now())
        .run();
    return db_.changes() == 1;
}

}  // namespace btf::server
