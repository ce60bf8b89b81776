// Where the server keeps its files, all under the data folder (--data-dir):
//   server.db            the state (state.h), with its -wal and -shm files
//   token                the bearer token (unless --token-file names another file)
//   datasets/<id>.zip    uploaded datasets as sent, by SHA-256 (never extracted: Dataset::open reads the zip),
//   datasets/<id>.btf    or a UBO2014 .btf file (recognised by its signature)
//   uploads/             uploads in progress (emptied at start)
//   stores/<key>/        level stores, cached by content key (level_store.h)
//   jobs/<id>/checkpoint the fit's checkpoint (fit_checkpoint.h), removed when the model is written
//   jobs/<id>/model.btfm the model of a succeeded job, its report beside it (fit_report.h)
//                        (jobs/<id>/ is removed when the job is deleted: DELETE or the retention)
#pragma once

#include <filesystem>
#include <string>

namespace btf::server {

struct ServerPaths {
    std::filesystem::path root;

    std::filesystem::path database() const { return root / "server.db"; }
    std::filesystem::path default_token() const { return root / "token"; }
    std::filesystem::path datasets() const { return root / "datasets"; }
    // The dataset's file: <id>.btf where that is there, else <id>.zip.
    std::filesystem::path dataset_file(const std::string& id) const {
        std::error_code ec;
        const std::filesystem::path btf = dataset_file(id, ".btf");
        return std::filesystem::exists(btf, ec) ? btf : dataset_file(id, ".zip");
    }
    std::filesystem::path dataset_file(const std::string& id, const std::string& extension) const { return datasets() / (id + extension); }
    std::filesystem::path uploads() const { return root / "uploads"; }
    std::filesystem::path stores() const { return root / "stores"; }
    std::filesystem::path job_dir(const std::string& id) const { return root / "jobs" / id; }
    std::filesystem::path checkpoint(const std::string& id) const { return job_dir(id) / "checkpoint"; }
    std::filesystem::path model(const std::string& id) const { return job_dir(id) / "model.btfm"; }
    // model.btfm.report.json and model.btfm.report/ (fit_report.h)

    // Removes a deleted job's folder (State::delete_job, the retention); a failure only leaves disk
    // space behind (swept again at the next start).
    void remove_job_files(const std::string& id) const {
        std::error_code ec;
        std::filesystem::remove_all(job_dir(id), ec);
    }
};

// A message as a client may read it: `folder` (one of the server's own) left out of every path in it
// ("datasets/<id>.zip:member", not "/srv/btf/datasets/<id>.zip:member").
inline std::string without_folder(std::string message, const std::filesystem::path& folder) {
    const std::string prefix = folder.string() + "/";
    for (std::size_t at; (at = message.find(prefix)) != std::string::npos;) message.erase(at, prefix.size());
    return message;
}

}  // namespace btf::server
