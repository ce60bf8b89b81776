#include "base/durable_file.h"

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <unistd.h>

#include "base/error.h"

namespace btf {
namespace fs = std::filesystem;

namespace {

std::atomic<unsigned long> temporaries{0};

std::string reason() { return std::strerror(errno); }

void write_all(int fd, std::string_view bytes, const fs::path& file) {
    while (!bytes.empty()) {
        const ssize_t n = ::write(fd, bytes.data(), bytes.size());
        if (n < 0 && errno == EINTR) continue;
        require(n > 0, file.string(), ": write failed (", n < 0 ? reason() : std::string("nothing written"), ")");
        bytes.remove_prefix(std::size_t(n));
    }
}

// Writes and fsyncs the open `fd`, closing it whatever happens; errors name `file` (the target the
// caller writes, which `fd` may be a temporary of).
void write_synced(int fd, const fs::path& file, std::string_view bytes) {
    try {
        write_all(fd, bytes, file);
        require(::fsync(fd) == 0, file.string(), ": fsync failed (", reason(), ")");
    } catch (...) {
        ::close(fd);
        throw;
    }
    require(::close(fd) == 0, file.string(), ": close failed (", reason(), ")");
}

// A new temporary beside `file`, created (O_EXCL) and open for writing. A name already taken (a
// leftover of a killed process that had the same process id: a container's pid 1, restarted) is
// stepped over, never reused or removed.
int create_temporary(const fs::path& file, fs::path& temporary) {
    for (int attempt = 0;; ++attempt) {
        temporary = temporary_beside(file);
        const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
        if (fd >= 0) return fd;
        require(errno == EEXIST && attempt < 1000, file.string(), ": cannot create (", reason(), ")");
    }
}

void remove_quietly(const fs::path& file) {
    std::error_code ec;
    fs::remove(file, ec);
}

}  // namespace

fs::path temporary_beside(const fs::path& file) {
    return file.parent_path() / cat(".", file.filename().string(), ".partial-", ::getpid(), "-", temporaries++);
}

namespace {

// Opens folder `dir` ("" is the current one), runs `sync` on it (fsync or syncfs: 0 on success, as
// they return), closes it; `what` names the call in the error. `einval_is_done`: for fsync, EINVAL
// is a filesystem that cannot sync folders (some network ones), where nothing more can be done.
void sync_through_folder(const fs::path& dir, int (*sync)(int), const char* what, bool einval_is_done) {
    const fs::path d = dir.empty() ? fs::path(".") : dir;
    const int fd = ::open(d.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    require(fd >= 0, d.string(), ": cannot open the folder to sync it (", reason(), ")");
    const bool synced = sync(fd) == 0 || (einval_is_done && errno == EINVAL);
    const std::string why = synced ? std::string() : reason();
    ::close(fd);
    require(synced, d.string(), ": ", what, " failed (", why, ")");
}

}  // namespace

void sync_folder(const fs::path& dir) { sync_through_folder(dir, ::fsync, "fsync of the folder", true); }

void sync_filesystem(const fs::path& dir) { sync_through_folder(dir, ::syncfs, "syncfs", false); }

namespace {

// The temporary over the target, then (Sync::now) the folder synced; the temporary removed on failure.
void rename_into_place(const fs::path& temporary, const fs::path& file, Sync sync = Sync::now) {
    std::error_code ec;
    fs::rename(temporary, file, ec);
    if (ec) {
        remove_quietly(temporary);
        fail(file.string(), ": cannot put the new file in place (", ec.message(), ")");
    }
    if (sync == Sync::now) sync_folder(file.parent_path());
}

}  // namespace

void commit_file(const fs::path& temporary, const fs::path& file, Sync sync) {
    if (sync == Sync::deferred) return rename_into_place(temporary, file, sync);
    const int fd = ::open(temporary.c_str(), O_RDONLY | O_CLOEXEC);
    const bool synced = fd >= 0 && ::fsync(fd) == 0;
    const std::string why = synced ? std::string() : reason();
    if (fd >= 0) ::close(fd);
    if (!synced) {
        remove_quietly(temporary);
        fail(file.string(), ": fsync of the new file failed (", why, ")");
    }
    rename_into_place(temporary, file);
}

void write_file_durably(const fs::path& file, std::string_view bytes) {
    fs::path temporary;
    const int fd = create_temporary(file, temporary);
    try {
        write_synced(fd, file, bytes);
    } catch (...) {
        remove_quietly(temporary);
        throw;
    }
    rename_into_place(temporary, file);
}

void append_durably(const fs::path& file, std::string_view bytes) {
    const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    require(fd >= 0, file.string(), ": cannot create (", reason(), ")");
    write_synced(fd, file, bytes);
}

}  // namespace btf
