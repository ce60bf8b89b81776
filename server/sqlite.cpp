#include "sqlite.h"

#include <cstdint>

#include <sqlite3.h>

#include "base/error.h"

namespace btf::server::sql {
namespace {
// SQLITE_TRANSIENT (SQLite copies the bound bytes) without the macro's C-style cast.
const sqlite3_destructor_type kTransient = reinterpret_cast<sqlite3_destructor_type>(intptr_t{-1});
}  // namespace

Statement::Statement(const Database& db, sqlite3_stmt* statement, std::string sql)
    : db_(&db), statement_(statement), sql_(std::move(sql)) {}

Statement::Statement(Statement&& other) noexcept
    : db_(other.db_), statement_(other.statement_), sql_(std::move(other.sql_)) {
    other.statement_ = nullptr;
}

Statement::~Statement() { sqlite3_finalize(statement_); }

Statement& Statement::bind(int index, std::string_view text) {
    if (sqlite3_bind_text64(statement_, index, text.data(), text.size(), kTransient, SQLITE_UTF8) != SQLITE_OK)
        db_->fail_with("bind", sql_);
    return *this;
}

Statement& Statement::bind(int index, int64_t value) {
    if (sqlite3_bind_int64(statement_, index, value) != SQLITE_OK) db_->fail_with("bind", sql_);
    return *this;
}

Statement& Statement::bind(int index, std::nullopt_t) {
    if (sqlite3_bind_null(statement_, index) != SQLITE_OK) db_->fail_with("bind", sql_);
    return *this;
}

Statement& Statement::bind(int index, const std::optional<std::string>& text) {
    return text ? bind(index, std::string_view(*text)) : bind(index, std::nullopt);
}

bool Statement::step() {
    const int rc = sqlite3_step(statement_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    db_->fail_with("step", sql_);
}

void Statement::run() {
    while (step()) {
    }
}

std::string Statement::text(int column) const { return optional_text(column).value_or(std::string()); }

std::optional<std::string> Statement::optional_text(int column) const {
    const auto* p = sqlite3_column_text(statement_, column);
    if (!p) return std::nullopt;
    return std::string(reinterpret_cast<const char*>(p), std::size_t(sqlite3_column_bytes(statement_, column)));
}

int64_t Statement::integer(int column) const { return sqlite3_column_int64(statement_, column); }

Database::Database(const std::filesystem::path& file) : file_(file) {
    const int rc = sqlite3_open_v2(file.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX, nullptr);
    if (rc != SQLITE_OK) {
        const std::string message = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
        sqlite3_close(db_);
        fail(file.string(), ": cannot open the database: ", message);
    }
    sqlite3_busy_timeout(db_, 5000);
    const std::string mode = query_text("PRAGMA journal_mode=WAL");
    require(mode == "wal", file.string(), ": cannot use write-ahead logging (journal mode is '", mode, "')");
    exec("PRAGMA synchronous=FULL; PRAGMA foreign_keys=ON;");
}

Database::~Database() { sqlite3_close(db_); }

void Database::exec(const std::string& sql) {
    char* message = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &message) != SQLITE_OK) {
        const std::string m = message ? message : sqlite3_errmsg(db_);
        sqlite3_free(message);
        fail(file_.string(), ": ", m, " (in: ", sql, ")");
    }
}

Statement Database::prepare(std::string_view sql) const {
    sqlite3_stmt* statement = nullptr;
    if (sqlite3_prepare_v2(db_, sql.data(), int(sql.size()), &statement, nullptr) != SQLITE_OK) fail_with("prepare", sql);
    return Statement(*this, statement, std::string(sql));
}

int64_t Database::changes() const { return sqlite3_changes64(db_); }

std::string Database::query_text(std::string_view sql) const {
    Statement s = prepare(sql);
    return s.step() ? s.text(0) : std::string();
}

void Database::fail_with(std::string_view what, std::string_view sql) const {
    fail(file_.string(), ": ", what, " failed: ", sqlite3_errmsg(db_), " (in: ", sql, ")");
}

Transaction::Transaction(Database& db) : db_(db) { db_.exec("BEGIN IMMEDIATE"); }

Transaction::~Transaction() {
    if (!done_) {
        try {
            db_.exec("ROLLBACK");
        } catch (const std::exception&) {  // nothing more to do in a destructor
        }
    }
}

void Transaction::commit() {
    db_.exec("COMMIT");
    done_ = true;
}

}  // namespace btf::server::sql
