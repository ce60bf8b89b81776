// SHA-256 (OpenSSL's EVP interface) for content ids, model ETags and the Content-Digest header
// (RFC 9530), and constant-time comparison for the bearer token.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>

struct evp_md_ctx_st;  // OpenSSL's EVP_MD_CTX

namespace btf::server {

using Sha256Digest = std::array<unsigned char, 32>;

// Incremental SHA-256: update() with the bytes as they arrive, finish() once.
class Sha256 {
public:
    Sha256();
    ~Sha256();
    Sha256(const Sha256&) = delete;
    Sha256& operator=(const Sha256&) = delete;
    void update(const void* data, std::size_t size);
    Sha256Digest finish();

private:
    ::evp_md_ctx_st* ctx_;
};

std::string to_hex(std::span<const unsigned char> bytes);
// The file's SHA-256 as 64 lowercase hex digits, read in pieces; throws btf::Error naming the file.
std::string sha256_file_hex(const std::filesystem::path& file);

// The sha-256 entry of a Content-Digest header ("sha-256=:<base64>:", other algorithms beside it
// ignored); nullopt when the header has none. Throws btf::Error saying what is malformed.
std::optional<Sha256Digest> content_digest_sha256(std::string_view header);

// Whether two strings are equal, in time that depends on neither's contents (only on their lengths
// through a hash of each).
bool constant_time_equal(std::string_view a, std::string_view b);

}  // namespace btf::server
