// The server's bearer token: one secret in a file readable by its owner only.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace btf::server {

// The token in `file` (surrounding whitespace dropped). When the file is absent, a new token (32
// bytes from /dev/urandom as 64 hex digits) is written to it with mode 0600 (created exclusively,
// fsynced) and *created is set. Throws btf::Error when the file is readable or writable by group or
// others, is empty, or holds fewer than 16 characters.
std::string load_or_create_token(const std::filesystem::path& file, bool* created = nullptr);

// `bytes` random bytes from /dev/urandom as 2 * bytes lowercase hex digits (tokens, job ids).
std::string random_hex(std::size_t bytes);

// The credentials of an "Authorization: Bearer <token>" header (the scheme compared
// case-insensitively); nullopt for any other form.
std::optional<std::string_view> bearer_credentials(std::string_view authorization);

}  // namespace btf::server
