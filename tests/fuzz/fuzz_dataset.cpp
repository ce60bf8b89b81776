// libFuzzer targets for the dataset readers (issue 21): the bytes given are a zip archive
// (FUZZ_ZIP), a manifest beside two small images (FUZZ_MANIFEST), a UBO2014 .btf file (FUZZ_BTF), or
// a Content-Digest header (FUZZ_DIGEST, the HTTP layer's own parsing). Each opens what it was given as the server does
// with an upload and reads every image, under small archive limits. The contract: a bad input is a
// btf::Error with a message, never another exception, a crash, a leak of memory bounds (ASan) or
// an allocation past the limits. Built and run by tests/fuzz/run.sh (clang's libFuzzer).
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <unistd.h>

#include "base/error.h"
#include "data/dataset.h"
#include "image/image.h"
#if defined(FUZZ_DIGEST)
#include "digest.h"
#endif

namespace fs = std::filesystem;

namespace {

// A folder of this process's own, for the files an input becomes.
const fs::path& work_dir() {
    static const fs::path dir = [] {
        fs::path d = fs::temp_directory_path() / ("btf-fuzz-" + std::to_string(::getpid()));
        fs::create_directories(d);
        return d;
    }();
    return dir;
}

void write(const fs::path& file, const uint8_t* data, std::size_t size) {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
}

void read_all(const btf::Dataset& d) {
    for (std::size_t i = 0; i < d.sample_count() && i < 16; ++i) (void)d.read_image(i);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
    try {
#if defined(FUZZ_ZIP)
        const fs::path zip = work_dir() / "input.zip";
        write(zip, data, size);
        btf::DatasetOptions options;
        options.archive.max_member_bytes = 1 << 20;
        options.archive.min_total_bytes = 4 << 20;
        read_all(btf::Dataset::open(zip, options));
#elif defined(FUZZ_MANIFEST)
        const fs::path dir = work_dir() / "manifest";
        static const bool images = [&] {
            fs::create_directories(dir);
            btf::write_image(dir / "a.png", btf::Image(2, 2, 3, 0.5f), btf::PixelFormat::uint8);
            btf::write_image(dir / "b.exr", btf::Image(2, 2, 3, 0.25f), btf::PixelFormat::half);
            return true;
        }();
        (void)images;
        write(dir / "manifest.json", data, size);
        read_all(btf::Dataset::open(dir / "manifest.json"));
#elif defined(FUZZ_BTF)
        const fs::path file = work_dir() / "input.btf";
        write(file, data, size);
        read_all(btf::Dataset::open(file));
#elif defined(FUZZ_DIGEST)
        (void)btf::server::content_digest_sha256(std::string_view(reinterpret_cast<const char*>(data), size));
#else
#error "define FUZZ_ZIP, FUZZ_MANIFEST, FUZZ_BTF or FUZZ_DIGEST"
#endif
    } catch (const btf::Error&) {  // the documented answer to bad input
    }
    return 0;
}
