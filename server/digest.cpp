#include "digest.h"

#include <algorithm>
#include <fstream>
#include <vector>

#include <openssl/crypto.h>
#include <openssl/evp.h>

#include "base/error.h"

namespace btf::server {
namespace {

std::optional<std::vector<unsigned char>> base64_decode(std::string_view text) {
    auto value = [](char c) -> int {
        if (c >= 'A' && c <= 'Z') return c - 'A';
        if (c >= 'a' && c <= 'z') return c - 'a' + 26;
        if (c >= '0' && c <= '9') return c - '0' + 52;
        if (c == '+') return 62;
        if (c == '/') return 63;
        return -1;
    };
    if (text.size() % 4 != 0) return std::nullopt;
    std::size_t padding = 0;
    while (padding < 2 && padding < text.size() && text[text.size() - 1 - padding] == '=') ++padding;
    std::vector<unsigned char> out;
    uint32_t bits = 0;
    int count = 0;
    for (std::size_t i = 0; i < text.size() - padding; ++i) {
        const int v = value(text[i]);
        if (v < 0) return std::nullopt;
        bits = (bits << 6) | uint32_t(v);
        if (++count == 4) {
            out.push_back(static_cast<unsigned char>(bits >> 16));
            out.push_back(static_cast<unsigned char>(bits >> 8));
            out.push_back(static_cast<unsigned char>(bits));
            bits = 0, count = 0;
        }
    }
    if (count == 3) {
        out.push_back(static_cast<unsigned char>(bits >> 10));
        out.push_back(static_cast<unsigned char>(bits >> 2));
    } else if (count == 2) {
        out.push_back(static_cast<unsigned char>(bits >> 4));
    } else if (count == 1) {
        return std::nullopt;
    }
    return out;
}

std::string_view trim(std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
    return s;
}

}  // namespace

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
    require(ctx_ && EVP_DigestInit_ex(ctx_, EVP_sha256(), nullptr) == 1, "SHA-256: OpenSSL could not start a digest");
}

Sha256::~Sha256() { EVP_MD_CTX_free(ctx_); }

void Sha256::update(const void* data, std::size_t size) {
    require(EVP_DigestUpdate(ctx_, data, size) == 1, "SHA-256: OpenSSL digest update failed");
}

Sha256Digest Sha256::finish() {
    Sha256Digest digest{};
    unsigned int size = 0;
    require(EVP_DigestFinal_ex(ctx_, digest.data(), &size) == 1 && size == digest.size(), "SHA-256: OpenSSL digest failed");
    return digest;
}

std::string to_hex(std::span<const unsigned char> bytes) {
    static constexpr char digits[] = "0123456789abcdef";
    std::string out;
    out.reserve(bytes.size() * 2);
    for (unsigned char b : bytes) out += digits[b >> 4], out += digits[b & 15];
    return out;
}

std::string sha256_file_hex(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    require(bool(in), file.string(), ": cannot open to hash");
    Sha256 sha;
    std::vector<char> buffer(std::size_t{1} << 16);
    while (in) {
        in.read(buffer.data(), std::streamsize(buffer.size()));
        if (in.gcount() > 0) sha.update(buffer.data(), std::size_t(in.gcount()));
    }
    require(in.eof(), file.string(), ": read failed while hashing");
    return to_hex(sha.finish());
}

std::optional<Sha256Digest> content_digest_sha256(std::string_view header) {
    // A dictionary of structured fields (RFC 8941): key=:base64:, separated by commas.
    while (!header.empty()) {
        const std::size_t comma = header.find(',');
        const std::string_view member = trim(header.substr(0, comma));
        header = comma == std::string_view::npos ? std::string_view() : header.substr(comma + 1);
        const std::size_t eq = member.find('=');
        require(eq != std::string_view::npos, "Content-Digest entry '", member, "' is not algorithm=:base64:");
        if (trim(member.substr(0, eq)) != "sha-256") continue;
        const std::string_view value = trim(member.substr(eq + 1));
        require(value.size() >= 2 && value.front() == ':' && value.back() == ':', "Content-Digest sha-256 value '", value,
                "' is not enclosed in colons (sha-256=:base64:)");
        const auto bytes = base64_decode(value.substr(1, value.size() - 2));
        require(bytes.has_value(), "Content-Digest sha-256 value '", value, "' is not base64");
        require(bytes->size() == 32, "Content-Digest sha-256 value holds ", bytes->size(), " bytes, a SHA-256 is 32");
        Sha256Digest digest{};
        std::copy(bytes->begin(), bytes->end(), digest.begin());
        return digest;
    }
    return std::nullopt;
}

bool constant_time_equal(std::string_view a, std::string_view b) {
    auto hash = [](std::string_view s) {
        Sha256 sha;
        sha.update(s.data(), s.size());
        return sha.finish();
    };
    const Sha256Digest ha = hash(a), hb = hash(b);
    return CRYPTO_memcmp(ha.data(), hb.data(), ha.size()) == 0;
}

}  // namespace btf::server
