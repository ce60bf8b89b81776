#include "http_client.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <regex>

#include <httplib.h>

namespace btf::client {

std::string query_value(std::string_view value) {
    static constexpr char hex[] = "0123456789ABCDEF";
    std::string out;
    for (const char ch : value) {
        const auto c = static_cast<unsigned char>(ch);
        if (std::isalnum(c) || c == '-' || c == '.' || c == '_' || c == '~') {
            out += ch;
        } else {
            out += '%';
            out += hex[c >> 4];
            out += hex[c & 15];
        }
    }
    return out;
}
namespace {

constexpr std::chrono::seconds kConnectTimeout{10};
// An answer can take a while: the server reads an uploaded archive through before it answers.
constexpr std::chrono::seconds kReadTimeout{300}, kWriteTimeout{120};

bool iequal(std::string_view a, std::string_view b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
               return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
           });
}

httplib::Client make_client(const std::string& url, std::chrono::seconds read_timeout) {
    httplib::Client client(url);
    client.set_connection_timeout(kConnectTimeout);
    client.set_read_timeout(read_timeout);
    client.set_write_timeout(kWriteTimeout);
    client.set_keep_alive(false);
    client.set_follow_location(false);
    return client;
}

httplib::Headers request_headers(const std::optional<std::string>& token, const HttpHeaders& extra) {
    httplib::Headers headers;
    if (token) headers.emplace("Authorization", "Bearer " + *token);
    for (const auto& [name, value] : extra) headers.emplace(name, value);
    return headers;
}

HttpHeaders reply_headers(const httplib::Headers& headers) { return {headers.begin(), headers.end()}; }

// No answer: what went wrong, in words that name the server (cpp-httplib's own names for its errors
// are single words: "Connection", "Read").
[[noreturn]] void no_answer(const std::string& url, httplib::Error error) {
    switch (error) {
    case httplib::Error::Connection:
        throw ConnectionError("cannot connect to the server at " + url + ": is btf-server running there, and is the URL right?");
    case httplib::Error::ConnectionTimeout:
        throw ConnectionError("cannot connect to the server at " + url + " within " + std::to_string(kConnectTimeout.count()) + " s");
    case httplib::Error::Read:
        throw ConnectionError("the server at " + url + " closed the connection or did not answer in time");
    case httplib::Error::Write:
        throw ConnectionError("the server at " + url + " closed the connection while the request was being sent");
    case httplib::Error::SSLConnection:
    case httplib::Error::SSLLoadingCerts:
    case httplib::Error::SSLServerVerification:
        throw ConnectionError("TLS with the server at " + url + " failed (" + httplib::to_string(error) + ")");
    default: throw ConnectionError("the request to the server at " + url + " failed (" + httplib::to_string(error) + ")");
    }
}

HttpReply reply_of(const std::string& url, const httplib::Result& result) {
    if (!result) no_answer(url, result.error());
    return {result->status, reply_headers(result->headers), result->body};
}

}  // namespace

std::optional<std::string> HttpReply::header(std::string_view name) const {
    for (const auto& [key, value] : headers)
        if (iequal(key, name)) return value;
    return std::nullopt;
}

ServerConnection::ServerConnection(std::string url, std::optional<std::string> token) : url_(std::move(url)), token_(std::move(token)) {}

HttpReply ServerConnection::get(const std::string& path, const HttpHeaders& headers) {
    auto client = make_client(url_, kReadTimeout);
    return reply_of(url_, client.Get(path, request_headers(token_, headers)));
}

HttpReply ServerConnection::post_json(const std::string& path, const std::string& body) {
    auto client = make_client(url_, kReadTimeout);
    return reply_of(url_, client.Post(path, request_headers(token_, {}), body, "application/json"));
}

HttpReply ServerConnection::del(const std::string& path) {
    auto client = make_client(url_, kReadTimeout);
    return reply_of(url_, client.Delete(path, request_headers(token_, {})));
}

HttpReply ServerConnection::post_file(const std::string& path, const std::filesystem::path& file, const std::string& content_type,
                                      const HttpHeaders& headers, const UploadProgress& progress) {
    const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw std::runtime_error("cannot open " + file.string() + ": " + std::strerror(errno));
    struct Closer {
        int fd;
        ~Closer() { ::close(fd); }
    } closer{fd};
    const auto size = uint64_t(std::filesystem::file_size(file));
    std::string read_error;
    bool send_failed = false;
    auto provide = [&](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
        std::vector<char> buffer(std::min<std::size_t>(length, std::size_t{1} << 18));
        const ssize_t n = ::pread(fd, buffer.data(), buffer.size(), off_t(offset));
        if (n <= 0) {
            read_error = n < 0 ? std::strerror(errno) : "the file got shorter while it was sent";
            return false;
        }
        if (!sink.write(buffer.data(), std::size_t(n))) {
            send_failed = true;  // the server closed the connection (a refusal answered before the body was read)
            return false;
        }
        if (progress) progress(offset + uint64_t(n), size);
        return true;
    };
    auto client = make_client(url_, kReadTimeout);
    const auto result = client.Post(path, request_headers(token_, headers), std::size_t(size), provide, content_type);
    if (!read_error.empty()) throw std::runtime_error("cannot read " + file.string() + ": " + read_error);
    if (!result && send_failed) no_answer(url_, httplib::Error::Write);
    return reply_of(url_, result);
}

HttpReply ServerConnection::get_streamed(const std::string& path, const HttpHeaders& headers, const ResponseStart& start,
                                         const BodyReceiver& receive, std::chrono::seconds idle_timeout) {
    HttpReply reply;
    bool to_receiver = false, stopped = false;
    auto client = make_client(url_, idle_timeout);
    const auto result = client.Get(
        path, request_headers(token_, headers),
        [&](const httplib::Response& response) {
            reply.status = response.status;
            reply.headers = reply_headers(response.headers);
            to_receiver = start(reply.status, reply.headers);
            return true;
        },
        [&](const char* data, std::size_t size) {
            if (!to_receiver) {
                reply.body.append(data, size);
                return true;
            }
            if (receive(std::string_view(data, size))) return true;
            stopped = true;
            return false;
        });
    if (!result && !(stopped && result.error() == httplib::Error::Canceled)) no_answer(url_, result.error());
    return reply;
}

std::optional<std::string> parse_server_url(std::string_view text) {
    static const std::regex form(R"(^(?:(https?)://)?([A-Za-z0-9.-]+|\[[0-9A-Fa-f:.]+\])(?::([0-9]{1,5}))?/?$)");
    std::match_results<std::string_view::const_iterator> m;
    if (!std::regex_match(text.begin(), text.end(), m, form)) return std::nullopt;
    if (m[3].matched) {
        int port = 0;
        const std::string digits = m[3].str();
        std::from_chars(digits.data(), digits.data() + digits.size(), port);
        if (port < 1 || port > 65535) return std::nullopt;
    }
    return (m[1].matched ? m[1].str() : std::string("http")) + "://" + m[2].str() + (m[3].matched ? ":" + m[3].str() : "");
}

}  // namespace btf::client
