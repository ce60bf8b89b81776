// What btf-client uploads: the server takes a dataset as one .zip, so a dataset folder is packed into
// one first (libzip), into a temporary file that is removed again.
#pragma once

#include <filesystem>
#include <functional>

namespace btf::client {

// Packs every regular file under `folder` (recursively; names relative to it, '/'-separated) into a
// new zip archive `archive`, reporting the share done (0..1) as it writes. The archive is the same,
// byte for byte, for the same files (sorted names, fixed times and attributes), so that a folder sent
// twice is one dataset on the server, which stores datasets by content. Images that are compressed
// already (JPEG, PNG) are stored; the rest is deflated. Throws std::runtime_error naming the file
// that failed, or when the folder holds no files.
void pack_folder(const std::filesystem::path& folder, const std::filesystem::path& archive,
                 const std::function<void(double done)>& progress);

// A new, unique file name in the system's temporary folder ("btf-client-XXXXXX.zip", created empty);
// the file is removed when this goes out of scope.
class TemporaryFile {
public:
    TemporaryFile();
    ~TemporaryFile();
    TemporaryFile(const TemporaryFile&) = delete;
    TemporaryFile& operator=(const TemporaryFile&) = delete;
    const std::filesystem::path& path() const { return path_; }

private:
    std::filesystem::path path_;
};

}  // namespace btf::client
