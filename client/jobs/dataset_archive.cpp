#include "dataset_archive.h"
#include "base/parse.h"

#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include <zip.h>

namespace btf::client {
namespace fs = std::filesystem;

namespace {

// 1980-01-01, the earliest time a zip entry can hold: every member gets it, so that the bytes do not
// depend on when the files were written.
constexpr time_t kFixedTime = 315532800;
constexpr zip_uint32_t kFileMode = 0100644;  // a regular file, rw-r--r--

bool compressed_already(const fs::path& file) {
    const std::string ext = ascii_lower(file.extension().string());
    return ext == ".jpg" || ext == ".jpeg" || ext == ".png";
}

struct ProgressState {
    const std::function<void(double)>* report;
};

void on_progress(zip_t*, double done, void* state) {
    const auto* s = static_cast<const ProgressState*>(state);
    if (*s->report) (*s->report)(done);
}

}  // namespace

void pack_folder(const fs::path& folder, const fs::path& archive, const std::function<void(double)>& progress) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::recursive_directory_iterator(folder))
        if (entry.is_regular_file()) files.push_back(entry.path());
    if (files.empty()) throw std::runtime_error(folder.string() + " holds no files to upload");
    std::sort(files.begin(), files.end());

    int error = 0;
    zip_t* z = zip_open(archive.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &error);
    if (!z) {
        zip_error_t e;
        zip_error_init_with_code(&e, error);
        const std::string why = zip_error_strerror(&e);
        zip_error_fini(&e);
        throw std::runtime_error("cannot create " + archive.string() + ": " + why);
    }
    auto fail = [&](const std::string& what) {
        const std::string why = zip_strerror(z);
        zip_discard(z);
        throw std::runtime_error(what + ": " + why);
    };
    for (const fs::path& file : files) {
        const std::string name = fs::relative(file, folder).generic_string();
        zip_source_t* source = zip_source_file(z, file.c_str(), 0, -1);
        if (!source) fail("cannot read " + file.string());
        const zip_int64_t index = zip_file_add(z, name.c_str(), source, 0);
        if (index < 0) {
            zip_source_free(source);
            fail("cannot add " + file.string() + " to " + archive.string());
        }
        const auto i = zip_uint64_t(index);
        if (zip_file_set_mtime(z, i, kFixedTime, 0) != 0 ||
            zip_file_set_external_attributes(z, i, 0, ZIP_OPSYS_UNIX, kFileMode << 16) != 0 ||
            zip_set_file_compression(z, i, compressed_already(file) ? ZIP_CM_STORE : ZIP_CM_DEFLATE, 0) != 0)
            fail("cannot add " + file.string() + " to " + archive.string());
    }
    ProgressState state{&progress};
    zip_register_progress_callback_with_state(z, 0.01, on_progress, nullptr, &state);
    if (zip_close(z) != 0) fail("cannot write " + archive.string());  // the files are read and written here
}

TemporaryFile::TemporaryFile() {
    std::string pattern = (fs::temp_directory_path() / "btf-client-XXXXXX.zip").string();
    const int fd = mkstemps(pattern.data(), 4);
    if (fd < 0) throw std::runtime_error("cannot create a temporary file in " + fs::temp_directory_path().string() + ": " +
                                         std::strerror(errno));
    ::close(fd);
    path_ = pattern;
}

TemporaryFile::~TemporaryFile() {
    std::error_code ec;
    fs::remove(path_, ec);
}

}  // namespace btf::client
