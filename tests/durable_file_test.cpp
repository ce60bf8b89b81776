// Durable files (durable_file.h): whole files and no temporaries left; failures that remove the
// temporary and name the file; and writers killed at random moments, after which the target is
// always one whole version, the old or a new one.
#include <chrono>
#include <csignal>
#include <cstdint>
#include <fstream>
#include <random>
#include <string>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <xxhash.h>

#include "base/durable_file.h"
#include "base/error.h"
#include "model/model_file.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string read_bytes(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

std::size_t entries(const fs::path& dir) {
    std::size_t n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
    return n;
}

TEST(DurableFile, WritesWholeFilesAndLeavesNoTemporary) {
    test::TempDir dir;
    const fs::path file = dir / "a.json";
    write_file_durably(file, "first");
    EXPECT_EQ(read_bytes(file), "first");
    write_file_durably(file, std::string(3 << 20, 'x'));  // over an existing file, several write() calls
    EXPECT_EQ(read_bytes(file), std::string(3 << 20, 'x'));
    write_file_durably(file, "");
    EXPECT_EQ(fs::file_size(file), 0u);
    EXPECT_EQ(entries(dir.path()), 1u);
    EXPECT_NE(temporary_beside(file), temporary_beside(file)) << "two writers never share a temporary";
    EXPECT_EQ(temporary_beside(file).parent_path(), file.parent_path());

    // A bulk writer's files: renamed into place at once, made durable by one flush of the filesystem.
    std::ofstream(dir / "filled-by-a-library") << "bulk";
    commit_file(dir / "filled-by-a-library", dir / "bulk", Sync::deferred);
    sync_filesystem(dir.path());
    EXPECT_EQ(read_bytes(dir / "bulk"), "bulk");
    EXPECT_FALSE(fs::exists(dir / "filled-by-a-library"));
    fs::remove(dir / "bulk");

    append_durably(dir / "log", "ab");
    append_durably(dir / "log", "cd");
    EXPECT_EQ(read_bytes(dir / "log"), "abcd");
}

TEST(DurableFile, FailuresNameTheFileAndLeaveNothingBehind) {
    test::TempDir dir;
    // The target is a folder: the rename fails after the temporary was written.
    fs::create_directories(dir / "taken" / "inside");
    EXPECT_THAT(test::error_of([&] { write_file_durably(dir / "taken", "bytes"); }), HasSubstr("taken: cannot put the new file in place"));
    EXPECT_EQ(entries(dir.path()), 1u) << "the temporary must be removed";
    // No such folder.
    EXPECT_THAT(test::error_of([&] { write_file_durably(dir / "absent" / "f", "bytes"); }),
                HasSubstr((dir / "absent" / "f").string() + ": cannot create (No such file or directory)"));
    // A temporary another writer filled, committed over a target that cannot be replaced.
    std::ofstream(dir / "filled") << "x";
    EXPECT_NE(test::error_of([&] { commit_file(dir / "filled", dir / "taken"); }), "(no btf::Error thrown)");
    EXPECT_FALSE(fs::exists(dir / "filled"));
    EXPECT_THAT(test::error_of([&] { commit_file(dir / "never-written", dir / "f"); }), HasSubstr("f: fsync of the new file failed"));
    EXPECT_THAT(test::error_of([&] { sync_folder(dir / "absent"); }), HasSubstr("absent: cannot open the folder"));
}

// A killed process's temporary under the very name this one would take next (a container restarted
// as the same pid 1): stepped over, neither reused nor removed.
TEST(DurableFile, ALeftoverTemporaryOfTheSameNameIsSteppedOver) {
    test::TempDir dir;
    const fs::path file = dir / "m.btfm";
    const std::string taken = temporary_beside(file).string();  // ".m.btfm.partial-PID-N"
    const std::size_t dash = taken.rfind('-');
    const unsigned long n = std::stoul(taken.substr(dash + 1));
    for (unsigned long next : {n + 1, n + 2}) std::ofstream(taken.substr(0, dash + 1) + std::to_string(next)) << "left by a killed writer";
    write_file_durably(file, "new");
    EXPECT_EQ(read_bytes(file), "new");
    EXPECT_EQ(read_bytes(taken.substr(0, dash + 1) + std::to_string(n + 1)), "left by a killed writer");
    EXPECT_EQ(entries(dir.path()), 3u) << "the leftovers stay, the new temporary is gone";
}

// Version v of the file: a header naming v and its length, then bytes that depend on v, then a
// checksum of all before it. Lengths differ between versions, so a torn file cannot pass for one.
std::string version(uint64_t v) {
    std::mt19937_64 rng(v);
    std::string body(std::size_t(64 << 10) + (v % 7) * 4096 + 1, '\0');
    for (char& c : body) c = char(rng());
    std::string bytes = cat("v", v, ":", body.size(), ":") + body;
    const uint64_t sum = XXH3_64bits(bytes.data(), bytes.size());
    bytes.append(reinterpret_cast<const char*>(&sum), sizeof sum);
    return bytes;
}

// The version the bytes are, or 0 where they are not one whole version.
uint64_t whole_version(const std::string& bytes) {
    if (bytes.size() < 8 || bytes[0] != 'v') return 0;
    const std::size_t colon = bytes.find(':');
    if (colon == std::string::npos) return 0;
    const uint64_t v = std::stoull(bytes.substr(1, colon - 1));
    return version(v) == bytes ? v : 0;
}

TEST(DurableFile, KilledWritersLeaveTheOldFileOrANewOneWhole) {
    test::TempDir dir;
    const fs::path file = dir / "model.btfm";
    write_file_durably(file, version(1));
    std::mt19937 rng(7);
    uint64_t newest = 1;
    std::size_t replaced = 0;
    for (int round = 0; round < 40; ++round) {
        const pid_t child = ::fork();
        ASSERT_GE(child, 0);
        if (child == 0) {  // writes newer versions until it is killed
            for (uint64_t v = newest + 1;; ++v) write_file_durably(file, version(v));
        }
        std::this_thread::sleep_for(std::chrono::microseconds(std::uniform_int_distribution<int>(0, 20000)(rng)));
        ::kill(child, SIGKILL);
        int status = 0;
        ASSERT_EQ(::waitpid(child, &status, 0), child);
        ASSERT_TRUE(WIFSIGNALED(status)) << "round " << round << ": the writer must have been killed, not have ended";
        const uint64_t found = whole_version(read_bytes(file));
        ASSERT_NE(found, 0u) << "round " << round << ": the file is not one whole version";
        ASSERT_GE(found, newest) << "round " << round << ": an older version came back";
        replaced += found > newest;
        newest = found;
        // What a killed writer leaves: at most its one temporary, hidden beside the target.
        for (const auto& e : fs::directory_iterator(dir.path()))
            if (e.path() != file) {
                EXPECT_EQ(e.path().filename().string().rfind(".model.btfm.partial-", 0), 0u) << e.path();
                fs::remove(e.path());
            }
    }
    EXPECT_GT(replaced, 5u) << "the writers should often have finished a version before being killed";
    std::printf("40 writers killed: %zu replaced the file, the newest version %llu\n", replaced, (unsigned long long)newest);
}

// The model file goes through it: a write over a model that fails leaves the old model whole.
TEST(DurableFile, AModelThatCannotBeWrittenLeavesTheOldOne) {
    test::TempDir dir;
    ModelFile m;
    m.shape = {1, 1, Reparam::halfway};
    ModelLevel l;
    l.width = l.height = 1;
    l.planes = params_to_planes(m.shape, default_params(m.shape), 1);
    m.levels.push_back(l);
    write_model(dir / "m.btfm", m);
    const std::string before = read_bytes(dir / "m.btfm");
    ModelFile bad = m;
    bad.levels[0].width = 2;  // inconsistent: refused before anything is written
    EXPECT_NE(test::error_of([&] { write_model(dir / "m.btfm", bad); }), "(no btf::Error thrown)");
    EXPECT_EQ(read_bytes(dir / "m.btfm"), before);
    EXPECT_EQ(entries(dir.path()), 1u);
}

}  // namespace
}  // namespace btf
