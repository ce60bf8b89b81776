#include "token.h"

#include <array>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

#include "digest.h"
#include "base/error.h"

namespace btf::server {
namespace fs = std::filesystem;

std::string random_hex(std::size_t bytes) {
    std::ifstream urandom("/dev/urandom", std::ios::binary);
    require(bool(urandom), "cannot open /dev/urandom");
    std::string raw(bytes, '\0');
    urandom.read(raw.data(), std::streamsize(bytes));
    require(urandom.gcount() == std::streamsize(bytes), "cannot read ", bytes, " bytes from /dev/urandom");
    return to_hex({reinterpret_cast<const unsigned char*>(raw.data()), raw.size()});
}

namespace {

void write_new_token(const fs::path& file, const std::string& token) {
    if (file.has_parent_path()) fs::create_directories(file.parent_path());
    const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    require(fd >= 0, file.string(), ": cannot create the token file: ", std::strerror(errno));
    const std::string line = token + "\n";
    const bool ok = ::write(fd, line.data(), line.size()) == ssize_t(line.size()) && ::fsync(fd) == 0;
    ::close(fd);
    if (!ok) {
        std::error_code ec;
        fs::remove(file, ec);
        fail(file.string(), ": cannot write the token file");
    }
}

}  // namespace

std::string load_or_create_token(const fs::path& file, bool* created) {
    if (created) *created = false;
    if (!fs::exists(file)) {
        const std::string token = random_hex(32);
        write_new_token(file, token);
        if (created) *created = true;
        return token;
    }
    struct stat st {};
    require(::stat(file.c_str(), &st) == 0, file.string(), ": cannot stat the token file: ", std::strerror(errno));
    require((st.st_mode & 077) == 0, file.string(), ": the token file must be readable by its owner only (chmod 600; it is ",
            cat(std::oct, st.st_mode & 0777), ")");
    std::ifstream in(file);
    require(bool(in), file.string(), ": cannot read the token file");
    std::stringstream text;
    text << in.rdbuf();
    std::string token = text.str();
    while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back()))) token.pop_back();
    std::size_t start = 0;
    while (start < token.size() && std::isspace(static_cast<unsigned char>(token[start]))) ++start;
    token.erase(0, start);
    require(token.size() >= 16, file.string(), ": the token must be at least 16 characters (it has ", token.size(), ")");
    return token;
}

std::optional<std::string_view> bearer_credentials(std::string_view authorization) {
    constexpr std::string_view scheme = "bearer ";
    if (authorization.size() <= scheme.size()) return std::nullopt;
    for (std::size_t i = 0; i < scheme.size(); ++i)
        if (std::tolower(static_cast<unsigned char>(authorization[i])) != scheme[i]) return std::nullopt;
    std::string_view credentials = authorization.substr(scheme.size());
    while (!credentials.empty() && credentials.front() == ' ') credentials.remove_prefix(1);
    while (!credentials.empty() && credentials.back() == ' ') credentials.remove_suffix(1);
    if (credentials.empty()) return std::nullopt;
    return credentials;
}

}  // namespace btf::server
