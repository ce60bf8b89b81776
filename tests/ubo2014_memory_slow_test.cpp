// A .btf far larger than the memory its ingest may take: btf-ingest builds its level store with a
// peak resident set bounded by the store's budget and the decode's batch, not by the file (the
// reader streams the spatial factor with pread, a batch of images at a time). The peak is measured
// on the child process (wait4's ru_maxrss) and printed.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>

#include <gtest/gtest.h>

#include "data/dataset.h"
#include "data/level_store.h"
#include "test_support.h"
#include "ubo2014_writer.h"

namespace btf {
namespace {
namespace fs = std::filesystem;

TEST(Ubo2014Ingest, AFileLargerThanTheBudgetIsIngestedInBoundedMemory) {
    test::TempDir dir;
    test::Ubo2014Spec spec;
    spec.width = 256, spec.height = 256, spec.scalar_bytes = 4, spec.colour_model = 11;
    spec.components = {320, 160, 160};  // 640 components: 168 MiB of spatial factor
    for (int i = 0; i < 12; ++i) {
        spec.lights.push_back({0.1f * float(i % 12), 0.5f * float(i)});
        spec.views.push_back({0.08f * float(i), 0.5f * float(i) + 0.25f});
    }
    const fs::path file = dir.path() / "large.btf";
    test::write_ubo2014(spec, file);
    const uint64_t file_bytes = fs::file_size(file);
    ASSERT_GT(file_bytes, uint64_t{160} << 20);

    // The peak resident memory of `btf-ingest --memory-mib 16` on a file, MiB. fork, not posix_spawn:
    // a vfork-style child shares this process's memory until it execs, and the kernel counts that
    // memory's high-water mark as the child's.
    auto ingest_peak_mib = [&](const fs::path& dataset, const std::string& store) {
        std::vector<std::string> args = {(test::cli_dir() / "btf-ingest").string(), "--store", store, "--memory-mib", "16",
                                         "--precision", "fp32", dataset.string()};
        std::vector<char*> argv;
        for (std::string& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        const pid_t pid = fork();
        if (pid == 0) {
            execv(argv[0], argv.data());
            _exit(127);
        }
        int status = 0;
        rusage usage{};
        EXPECT_EQ(wait4(pid, &status, 0, &usage), pid);
        EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "btf-ingest failed on " << dataset;
        return double(usage.ru_maxrss) / 1024.0;
    };
    // The program's own floor (its libraries), on a file of a few kilobytes.
    const fs::path tiny = dir.path() / "tiny.btf";
    test::write_ubo2014({}, tiny);
    const double floor_mib = ingest_peak_mib(tiny, (dir.path() / "tiny-store").string());
    const std::string store = (dir.path() / "store").string();
    const double peak_mib = ingest_peak_mib(file, store), file_mib = double(file_bytes) / double(1 << 20);
    std::printf("btf-ingest --memory-mib 16: peak resident %.1f MiB on a %.0f MiB .btf, %.1f MiB on a tiny one: "
                "%.1f MiB for the file (%.2f of its size)\n",
                peak_mib, file_mib, floor_mib, peak_mib - floor_mib, (peak_mib - floor_mib) / file_mib);
    RecordProperty("peak_resident_mib", std::to_string(peak_mib));
    RecordProperty("floor_resident_mib", std::to_string(floor_mib));
    // Above the floor: the store's 16 MiB of pyramids, a batch of as many decoded images and the
    // chunks in flight, whatever the file's size (a reader holding the spatial factor would take
    // its 160 MiB).
    EXPECT_LT(peak_mib - floor_mib, 3.0 * 16);

    // And it is the file's content.
    const LevelStore built = LevelStore::open(store);
    const Dataset d = Dataset::open(file);
    for (std::size_t s : {std::size_t{0}, std::size_t{77}, d.sample_count() - 1})
        EXPECT_EQ(built.sample_image(0, s).pixels, d.read_image(s).pixels) << s;
}

}  // namespace
}  // namespace btf
