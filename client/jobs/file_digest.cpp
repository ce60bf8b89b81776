#include "file_digest.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <vector>

#include <openssl/evp.h>

namespace btf::client {

FileDigest sha256_file(const std::filesystem::path& file) {
    const std::unique_ptr<std::FILE, int (*)(std::FILE*)> in(std::fopen(file.c_str(), "rb"), std::fclose);
    if (!in) throw std::runtime_error("cannot open " + file.string() + ": " + std::strerror(errno));
    const std::unique_ptr<EVP_MD_CTX, void (*)(EVP_MD_CTX*)> ctx(EVP_MD_CTX_new(), EVP_MD_CTX_free);
    if (!ctx || EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) != 1) throw std::runtime_error("SHA-256 is unavailable (OpenSSL)");
    std::vector<unsigned char> buffer(std::size_t{1} << 20);
    while (const std::size_t n = std::fread(buffer.data(), 1, buffer.size(), in.get())) EVP_DigestUpdate(ctx.get(), buffer.data(), n);
    if (std::ferror(in.get())) throw std::runtime_error("cannot read " + file.string() + ": " + std::strerror(errno));
    unsigned char digest[EVP_MAX_MD_SIZE];
    unsigned int size = 0;
    EVP_DigestFinal_ex(ctx.get(), digest, &size);

    FileDigest out;
    static const char* hex = "0123456789abcdef";
    for (unsigned int i = 0; i < size; ++i) out.hex += hex[digest[i] >> 4], out.hex += hex[digest[i] & 15];
    unsigned char base64[4 * ((EVP_MAX_MD_SIZE + 2) / 3) + 1];
    const int length = EVP_EncodeBlock(base64, digest, int(size));
    out.base64.assign(reinterpret_cast<const char*>(base64), std::size_t(length));
    return out;
}

}  // namespace btf::client
