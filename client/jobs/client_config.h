// Which server btf-client talks to and with which token. Each comes from the first of
//   1. the flags: --server URL, --token-file FILE
//   2. the environment: BTF_SERVER (a URL), BTF_TOKEN (the token itself)
//   3. the config file, $XDG_CONFIG_HOME/btf/client.json (else ~/.config/btf/client.json):
//        {"server": "http://host:8080", "token_file": "~/btf-token"}
//      (a relative token_file is relative to the config file's folder)
//   4. the default: http://127.0.0.1:8080 and no token.
// Each setting remembers where it came from, for messages.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

namespace btf::client {

inline constexpr const char* kDefaultServer = "http://127.0.0.1:8080";

struct ServerFlags {
    std::optional<std::string> server;      // checked by parse_server_url already
    std::optional<std::string> token_file;
};

struct ServerSettings {
    std::string url;
    std::string url_source;  // "--server", "$BTF_SERVER", the config file's path or "the default"
    std::optional<std::string> token;
    std::string token_source;  // "--token-file FILE", "$BTF_TOKEN", "token_file FILE in CONFIG"; "" without a token
};

// $XDG_CONFIG_HOME/btf/client.json, else $HOME/.config/btf/client.json.
std::filesystem::path config_file_path();

// Throws std::runtime_error naming the file or variable that is wrong: an unreadable or empty token
// file, a URL that is not one, a config file that is not a JSON object of those keys. The config
// file is read only when the flags and the environment leave something open.
ServerSettings resolve_server_settings(const ServerFlags& flags);

}  // namespace btf::client
