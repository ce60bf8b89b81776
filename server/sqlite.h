// A thin RAII wrapper over sqlite3: a connection and prepared statements, every failure a btf::Error
// naming the database file, the statement and SQLite's message. sqlite.cpp is the only file that
// includes sqlite3.h.
//
// The connection is opened in SQLite's serialized threading mode, but a Database and its
// Statements are meant to be used by one thread at a time: the caller (server/state.h) holds a mutex.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

struct sqlite3;
struct sqlite3_stmt;

namespace btf::server::sql {

class Database;

class Statement {
public:
    Statement(Statement&& other) noexcept;
    Statement& operator=(Statement&&) = delete;
    Statement(const Statement&) = delete;
    ~Statement();

    // Parameters are numbered from 1, as in SQL's "?1".
    Statement& bind(int index, std::string_view text);
    Statement& bind(int index, const std::string& text) { return bind(index, std::string_view(text)); }
    Statement& bind(int index, int64_t value);
    Statement& bind(int index, std::nullopt_t);
    Statement& bind(int index, const std::optional<std::string>& text);
    // Runs the statement to its next row: true while there is one, false when done.
    bool step();
    // Runs a statement that returns no rows.
    void run();

    // Columns of the current row, numbered from 0.
    std::string text(int column) const;  // "" for NULL
    std::optional<std::string> optional_text(int column) const;
    int64_t integer(int column) const;

private:
    friend class Database;
    Statement(const Database& db, sqlite3_stmt* statement, std::string sql);
    const Database* db_;
    sqlite3_stmt* statement_;
    std::string sql_;
};

class Database {
public:
    // Opens (creating) the file with journal_mode=WAL, synchronous=FULL, foreign keys on and a busy
    // timeout; throws btf::Error when WAL cannot be turned on.
    explicit Database(const std::filesystem::path& file);
    ~Database();
    Database(const Database&) = delete;
    Database& operator=(const Database&) = delete;

    // Runs one or more statements that return no rows.
    void exec(const std::string& sql);
    Statement prepare(std::string_view sql) const;
    // Rows changed by the last INSERT, UPDATE or DELETE.
    int64_t changes() const;
    // The result of a one-value query ("PRAGMA journal_mode").
    std::string query_text(std::string_view sql) const;
    const std::filesystem::path& file() const { return file_; }

private:
    friend class Statement;
    [[noreturn]] void fail_with(std::string_view what, std::string_view sql) const;
    std::filesystem::path file_;
    sqlite3* db_ = nullptr;
};

// BEGIN IMMEDIATE ... COMMIT, rolled back when the scope is left without commit().
class Transaction {
public:
    explicit Transaction(Database& db);
    ~Transaction();
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;
    void commit();

private:
    Database& db_;
    bool done_ = false;
};

}  // namespace btf::server::sql
