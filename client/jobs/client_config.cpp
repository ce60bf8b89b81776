#include "client_config.h"

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "http_client.h"

namespace btf::client {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::optional<std::string> environment(const char* name) {
    const char* v = std::getenv(name);
    if (!v || !*v) return std::nullopt;
    return std::string(v);
}

fs::path expand_home(const std::string& path) {
    if (path == "~" || path.starts_with("~/")) {
        if (const auto home = environment("HOME")) return fs::path(*home) / path.substr(std::min<std::size_t>(path.size(), 2));
    }
    return path;
}

// The token in a file: its first line, without surrounding white space (a trailing newline is usual).
std::string read_token_file(const fs::path& file, const std::string& source) {
    std::ifstream in(file);
    if (!in) throw std::runtime_error("cannot read the token file " + file.string() + " (" + source + "): " + std::strerror(errno));
    std::string token;
    std::getline(in, token);
    const auto first = token.find_first_not_of(" \t\r\n"), last = token.find_last_not_of(" \t\r\n");
    if (first == std::string::npos) throw std::runtime_error("the token file " + file.string() + " (" + source + ") is empty");
    return token.substr(first, last - first + 1);
}

struct ConfigFile {
    fs::path path;
    std::optional<std::string> server;
    std::optional<fs::path> token_file;
};

ConfigFile read_config() {
    ConfigFile config{config_file_path(), {}, {}};
    std::ifstream in(config.path);
    if (!in) return config;  // no config file: nothing set there
    std::stringstream text;
    text << in.rdbuf();
    json j;
    try {
        j = json::parse(text.str());
    } catch (const json::exception& e) {
        throw std::runtime_error(config.path.string() + ": not valid JSON (" + e.what() + ")");
    }
    if (!j.is_object())
        throw std::runtime_error(config.path.string() + ": must be a JSON object such as {\"server\": \"" + kDefaultServer +
                                 "\", \"token_file\": \"...\"}");
    for (const auto& [key, value] : j.items()) {
        if (key != "server" && key != "token_file")
            throw std::runtime_error(config.path.string() + ": unknown key \"" + key + "\" (the keys are server and token_file)");
        if (!value.is_string()) throw std::runtime_error(config.path.string() + ": \"" + key + "\" must be a string");
    }
    if (j.contains("server")) config.server = j["server"].get<std::string>();
    if (j.contains("token_file")) {
        fs::path file = expand_home(j["token_file"].get<std::string>());
        config.token_file = file.is_relative() ? config.path.parent_path() / file : file;
    }
    return config;
}

}  // namespace

fs::path config_file_path() {
    if (const auto xdg = environment("XDG_CONFIG_HOME")) return fs::path(*xdg) / "btf" / "client.json";
    if (const auto home = environment("HOME")) return fs::path(*home) / ".config" / "btf" / "client.json";
    return fs::path(".config") / "btf" / "client.json";
}

ServerSettings resolve_server_settings(const ServerFlags& flags) {
    ServerSettings s;
    if (flags.server) {
        s.url = *flags.server, s.url_source = "--server";
    } else if (const auto env = environment("BTF_SERVER")) {
        const auto url = parse_server_url(*env);
        if (!url) throw std::runtime_error("$BTF_SERVER must be a URL like " + std::string(kDefaultServer) + ", got \"" + *env + "\"");
        s.url = *url, s.url_source = "$BTF_SERVER";
    }
    if (flags.token_file) {
        s.token_source = "--token-file " + *flags.token_file;
        s.token = read_token_file(expand_home(*flags.token_file), "--token-file");
    } else if (const auto env = environment("BTF_TOKEN")) {
        s.token = *env, s.token_source = "$BTF_TOKEN";
    }
    if (s.url.empty() || !s.token) {
        const ConfigFile config = read_config();
        if (s.url.empty() && config.server) {
            const auto url = parse_server_url(*config.server);
            if (!url)
                throw std::runtime_error(config.path.string() + ": \"server\" must be a URL like " + kDefaultServer + ", got \"" +
                                         *config.server + "\"");
            s.url = *url, s.url_source = config.path.string();
        }
        if (!s.token && config.token_file) {
            s.token_source = "token_file " + config.token_file->string() + " in " + config.path.string();
            s.token = read_token_file(*config.token_file, "token_file in " + config.path.string());
        }
    }
    if (s.url.empty()) s.url = kDefaultServer, s.url_source = "the default";
    return s;
}

}  // namespace btf::client
