#include "test_support.h"

#include <array>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <stdexcept>
#include <sys/wait.h>
#include <unistd.h>

namespace btf::test {
namespace fs = std::filesystem;

namespace {
fs::path from_env(const char* variable, const char* fallback) {
    const char* v = std::getenv(variable);
    return fs::path(v && *v ? v : fallback);
}
}  // namespace

fs::path shared_data_dir() { return from_env("BTF_SHARED_DATA", BTF_SHARED_DATA_DEFAULT); }
fs::path shared_tools_dir() { return from_env("BTF_SHARED_TOOLS", BTF_SHARED_TOOLS_DEFAULT); }
fs::path cli_dir() { return from_env("BTF_CLI_DIR", BTF_CLI_DIR); }

TempDir::TempDir() {
    static std::atomic<int> counter{0};
    std::random_device rd;
    for (int attempt = 0; attempt < 100; ++attempt) {
        fs::path p = fs::temp_directory_path() /
                     ("btf-test-" + std::to_string(getpid()) + "-" + std::to_string(counter++) + "-" +
                      std::to_string(rd() % 100000));
        if (fs::create_directory(p)) {
            path_ = p;
            return;
        }
    }
    throw std::runtime_error("could not create a temporary folder");
}

TempDir::~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
}

CommandResult run_command(const std::string& command_line) {
    CommandResult result;
    FILE* pipe = popen((command_line + " 2>&1").c_str(), "r");
    if (!pipe) throw std::runtime_error("popen failed for: " + command_line);
    std::array<char, 4096> buffer{};
    std::size_t n;
    while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) result.output.append(buffer.data(), n);
    const int status = pclose(pipe);
    result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return result;
}

void write_file(const fs::path& file, const std::string& bytes) {
    std::ofstream out(file, std::ios::binary);
    out << bytes;
    if (!out) throw std::runtime_error("could not write " + file.string());
}

}  // namespace btf::test
