// SHA-256 of files (OpenSSL's EVP interface): the dataset's id on the server and its Content-Digest
// (RFC 9530) when uploading, and the check of a downloaded model against the job's result.
#pragma once

#include <filesystem>
#include <string>

namespace btf::client {

struct FileDigest {
    std::string hex;     // 64 lowercase hex digits: the server's dataset id, the model's ETag
    std::string base64;  // for "Content-Digest: sha-256=:<base64>:"
};

// Reads the file in pieces; throws std::runtime_error naming it when it cannot be read.
FileDigest sha256_file(const std::filesystem::path& file);

}  // namespace btf::client
