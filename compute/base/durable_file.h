// Durable files: whatever a kill or a power loss interrupts, what is left at the target is the old
// file or the new one, whole, never a part; once a call returns, the new file survives a power loss.
// Every writer of a file that others read (models, reports, level stores, checkpoints, images,
// downloads) goes through here.
//
//   write_file_durably  writes the bytes to a temporary beside the target (temporary_beside), fsyncs
//                       it, renames it over the target and fsyncs the folder (so that the rename is
//                       durable too).
//   commit_file         the last three steps for a temporary that another writer filled (an image
//                       library, a stream): fsync, rename over the target, fsync the folder.
//   append_durably      appends to a file (created if absent) and fsyncs it: for logs of records
//                       that carry their own checksums (fit_checkpoint.h).
//   sync_folder         fsyncs a folder, after creating, renaming or removing entries in it.
//   sync_filesystem     flushes the whole filesystem holding a folder (syncfs): for a bulk writer of
//                       thousands of files into a folder it then moves into place whole (btf-synth's
//                       images), one flush instead of one per file: 6561 images of 32x32 take
//                       5.0 s so, 7.7 s synced one by one, 2.7 s not synced at all (ext4, this
//                       2-core machine). Its files are committed with Sync::deferred.
//
// On failure the temporary is removed and btf::Error names the file and the system's reason (its
// text is strerror's, so that a full disk reads as one: server/storage.h).
#pragma once

#include <filesystem>
#include <string_view>

namespace btf {

// ".NAME.partial-PID-N" in the target's folder: hidden, and never shared by two writers (process id
// and a per-process counter).
std::filesystem::path temporary_beside(const std::filesystem::path& file);

// now: fsync the file and its folder before returning; deferred: rename only, atomic but not yet
// durable (the caller calls sync_filesystem before it relies on the files).
enum class Sync { now, deferred };

void write_file_durably(const std::filesystem::path& file, std::string_view bytes);
// A JSON document (anything with nlohmann::json's dump(indent)), indented by `indent` and ending in a
// newline, written durably: the one way the project writes its JSON files. A template, so that
// base/ needs no JSON library.
template <class Json>
void write_json_durably(const std::filesystem::path& file, const Json& document, int indent = 1) {
    write_file_durably(file, document.dump(indent) + "\n");
}
void commit_file(const std::filesystem::path& temporary, const std::filesystem::path& file, Sync sync = Sync::now);
void append_durably(const std::filesystem::path& file, std::string_view bytes);
void sync_folder(const std::filesystem::path& dir);
void sync_filesystem(const std::filesystem::path& dir);

}  // namespace btf
