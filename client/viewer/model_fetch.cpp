#include "model_fetch.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "jobs/client_config.h"
#include "jobs/http_client.h"

namespace btf::viewer {
namespace {

// The server's origin and the model's path of a --model-url.
std::pair<std::string, std::string> split_model_url(const std::string& url) {
    static const std::regex pattern(R"(^(http://[^/]+)(/.*)$)");
    std::smatch m;
    require(std::regex_match(url, m, pattern), "--model-url ", url, ": expected http://HOST[:PORT]/v1/jobs/ID[/model]");
    const std::string path = m[2];
    return {m[1], path.ends_with("/model") ? path : path + "/model"};
}

}  // namespace

ModelFile fetch_model(const std::string& url, const std::string& token) {
    const auto [origin, path] = split_model_url(url);
    client::HttpReply reply;
    try {
        client::ServerConnection connection(origin, token.empty() ? std::nullopt : std::optional<std::string>(token));
        reply = connection.get(path);
    } catch (const std::exception& e) {
        fail("--model-url ", origin, path, ": ", e.what());
    }
    if (reply.status != 200) {
        std::string message = reply.body;
        try {  // the server's one error shape: {"error": {"code", "message", ...}}
            message = nlohmann::json::parse(reply.body).at("error").at("message").get<std::string>();
        } catch (const std::exception&) {
        }
        fail("--model-url ", origin, path, ": HTTP ", reply.status, ": ", message);
    }
    // read_model validates a file: the body goes to a private temporary one first.
    std::string temporary = (std::filesystem::temp_directory_path() / "btf-client-model-XXXXXX").string();
    const int fd = mkstemp(temporary.data());
    require(fd >= 0, "cannot create a temporary file for the downloaded model");
    close(fd);
    struct Remove {
        std::string file;
        ~Remove() { std::filesystem::remove(file); }
    } remove{temporary};
    {
        std::ofstream out(temporary, std::ios::binary);
        out.write(reply.body.data(), std::streamsize(reply.body.size()));
        require(out.good(), "cannot write the downloaded model to ", temporary);
    }
    try {
        return read_model(temporary);
    } catch (const Error& e) {
        fail("the model from ", origin, path, " is not valid: ", e.what());
    }
}

std::string model_url_token(const std::string& url, const std::string& token_file) {
    client::ServerFlags flags;
    flags.server = split_model_url(url).first;
    if (!token_file.empty()) flags.token_file = token_file;
    try {
        return client::resolve_server_settings(flags).token.value_or("");
    } catch (const std::exception& e) {
        fail(e.what());
    }
}

}  // namespace btf::viewer
