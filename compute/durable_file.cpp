#include "durable_file.h"

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <unistd.h>

#include "error.h"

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

// Opens `path` with the open flags given, writes and fsyncs it, closes it whatever happens; errors
// name `file` (the target the caller writes, which `path` may be a temporary of).
void write_synced(const fs::path& path, const fs::path& file, std::string_view bytes, int flags) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC | flags, 0644);
    require(fd >= 0, file.string(), ": cannot create (", reason(), ")");
    try {
        write_all(fd, bytes, file);
        require(::fsync(fd) == 0, file.string(), ": fsync failed (", reason(), ")");
    } catch (...) {
        ::close(fd);
        throw;
    }
    require(::close(fd) == 0, file.string(), ": close failed (", reason(), ")");
}

void remove_quietly(const fs::path& file) {
    std::error_code ec;
    fs::remove(file, ec);
}

}  // namespace

fs::path temporary_beside(const fs::path& file) {
    return file.parent_path() / cat(".", file.filename().string(), ".partial-", ::getpid(), "-", temporaries++);
}

void sync_folder(const fs::path& dir) {
    const fs::path d = dir.empty() ? fs::path(".") : dir;
    const int fd = ::open(d.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    require(fd >= 0, d.string(), ": cannot open the folder to sync it (", reason(), ")");
    // EINVAL: a filesystem that cannot sync folders (some network ones); nothing more can be done there.
    const bool synced = ::fsync(fd) == 0 || errno == EINVAL;
    const std::string why = synced ? std::string() : reason();
    ::close(fd);
    require(synced, d.string(), ": fsync of the folder failed (", why, ")");
}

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
    const fs::path temporary = temporary_beside(file);
    try {
        write_synced(temporary, file, bytes, O_EXCL);
    } catch (...) {
        remove_quietly(temporary);
        throw;
    }
    rename_into_place(temporary, file);
}

void sync_filesystem(const fs::path& dir) {
    const fs::path d = dir.empty() ? fs::path(".") : dir;
    const int fd = ::open(d.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    require(fd >= 0, d.string(), ": cannot open the folder to sync its filesystem (", reason(), ")");
    const bool synced = ::syncfs(fd) == 0;
    const std::string why = synced ? std::string() : reason();
    ::close(fd);
    require(synced, d.string(), ": syncfs failed (", why, ")");
}

void append_durably(const fs::path& file, std::string_view bytes) { write_synced(file, file, bytes, O_APPEND); }

}  // namespace btf
