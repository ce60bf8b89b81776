// Storage that ran out, told apart from a request's or a job's own failure: the server answers 507
// instead of 500, and a job whose fit meets a full disk is paused and retried (worker.h) instead of
// failed with a message that is stale once space returns.
#pragma once

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <initializer_list>
#include <string_view>

#include <sys/statvfs.h>

namespace btf::server {

// Whether an error message says storage ran out: the disk or the quota is full (strerror of ENOSPC,
// EDQUOT: the library's write errors carry them), or SQLite's "database or disk is full".
inline bool says_storage_is_full(std::string_view message) {
    for (const char* sign : std::initializer_list<const char*>{std::strerror(ENOSPC), std::strerror(EDQUOT), "database or disk is full"})
        if (message.find(sign) != std::string_view::npos) return true;
    return false;
}

// Whether the filesystem holding `dir` has under 16 MiB left for unprivileged writes: a write error
// there without an errno in its message ("write failed") is then storage's too.
inline bool storage_low(const std::filesystem::path& dir) {
    struct statvfs st {};
    return ::statvfs(dir.c_str(), &st) == 0 && uint64_t(st.f_bavail) * st.f_frsize < (uint64_t{16} << 20);
}

}  // namespace btf::server
