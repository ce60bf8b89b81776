#include "api.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <chrono>
#include <memory>
#include <mutex>
#include <span>
#include <thread>
#include <tuple>
#include <cctype>
#include <cmath>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "data/dataset.h"
#include "data/ubo2014_btf.h"
#include "export/model_export.h"
#include "options/fit_option_table.h"
#include "model/model_filter.h"
#include "model/texture_layout.h"
#include "texture_map/texture_map.h"
#include "digest.h"
#include "base/durable_file.h"
#include "base/parse.h"
#include "fit/fit_settings.h"
#include "report/fit_report.h"
#include "openapi_yaml.h"  // generated from proto/openapi.yaml (server/CMakeLists.txt)
#include "data/pyramid.h"
#include "token.h"
#include "base/version.h"
#include "web.h"

namespace btf::server {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kEventsPerSecond = 4;  // the most events a stream sends a second
// The largest texture map the preview reads (zip-compressed EXR; an 8192x8192 map is about 100 MB).
constexpr std::size_t kMaxTextureMapBytes = std::size_t{256} << 20;

bool is_hex_id(const std::string& s, std::size_t digits) {
    return s.size() == digits && std::all_of(s.begin(), s.end(), [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

json dataset_json(const DatasetRecord& r) {
    json out = r.summary;
    out["id"] = r.id;
    out["bytes"] = r.bytes;
    out["created_at"] = r.created_at;
    return out;
}

json dataset_summary(const Dataset& d) {
    return {{"name", d.name()},
            {"format", d.format() == DatasetFormat::bonn ? "bonn" : d.format() == DatasetFormat::manifest ? "manifest" : "ubo2014"},
            {"width", d.width()},
            {"height", d.height()},
            {"levels", pyramid_level_sizes(d.width(), d.height()).size()},
            {"lights", d.lights().size()},
            {"views", d.views().size()},
            {"samples", d.sample_count()},
            {"grid", d.is_grid()},
            {"summary", d.summary()}};
}

json job_json(const JobRecord& r, const Worker& worker) {
    json progress = r.progress;
    if (r.state == JobState::running) {
        if (auto live = worker.progress(r.id)) progress = std::move(*live);
    }
    return {{"id", r.id},
            {"dataset", r.dataset},
            {"state", job_state_name(r.state)},
            {"done", r.done()},
            {"options", r.options},
            {"attempts", r.attempts},
            {"created_at", r.created_at},
            {"started_at", r.started_at ? json(*r.started_at) : json(nullptr)},
            {"finished_at", r.finished_at ? json(*r.finished_at) : json(nullptr)},
            {"cancel_requested", !r.done() && worker.cancel_requested(r.id)},
            {"progress", progress},
            {"error", r.error},
            {"result", r.result}};
}

// A job's option that the settings refuse: 400, naming it as the field of the request ("options.lobes").
HttpError invalid_option(const OptionError& e) {
    const std::string field = e.key().empty() ? "options" : "options." + e.key();
    return HttpError(400, "invalid_option", e.key().empty() ? "options must be a JSON object" : "options." + std::string(e.what()),
                     {{"field", field}});
}

HttpError not_found(const std::string& what, const std::string& id) {
    return HttpError(404, "not_found", cat("no ", what, " '", id, "'"), {{what, id}});
}

// A list's page as the request asks for it: ?page_size=N (1..kMaxPageSize, default kDefaultPageSize)
// and ?page_token=T, the next_page_token of the page before (opaque to clients; empty: the first page).
// A token is a position in the list's order, not a record: any well-formed one is valid (the page
// after it), also when the record it was made from has been deleted since.
constexpr std::size_t kDefaultPageSize = 100, kMaxPageSize = 1000;
struct PageRequest {
    std::size_t size = kDefaultPageSize;
    std::optional<std::string> token;
};

PageRequest page_request(const Request& request) {
    PageRequest page;
    if (const auto size = request.query("page_size")) {
        const auto n = parse_number<std::size_t>(*size);
        if (!n || *n < 1 || *n > kMaxPageSize)
            throw HttpError(400, "bad_page_size", cat("page_size must be an integer in 1..", kMaxPageSize, ", got \"", *size, "\""),
                            {{"field", "page_size"}});
        page.size = *n;
    }
    if (auto token = request.query("page_token"); token && !token->empty()) page.token = std::move(token);
    return page;
}

HttpError bad_page_token(const std::string& token, const char* form) {
    return HttpError(400, "bad_page_token", cat("page_token \"", token, "\" is not one this server gives (", form, ": the next_page_token of a list)"),
                     {{"field", "page_token"}});
}

// A dataset list's token: the hex digits of "<created_at> <id>" of the last one seen (URL-safe); a
// job list's, the last job's seq in decimal.
std::string dataset_page_token(const State::DatasetPosition& at) {
    const std::string text = at.created_at + " " + at.id;
    return to_hex({reinterpret_cast<const unsigned char*>(text.data()), text.size()});
}

State::DatasetPosition dataset_page_position(const std::string& token) {
    if (token.size() % 2 != 0 || token.size() > 256 || !is_hex_id(token, token.size()))
        throw bad_page_token(token, "pairs of lowercase hex digits, at most 256");
    std::string text;
    for (std::size_t i = 0; i < token.size(); i += 2) text += char(std::stoi(token.substr(i, 2), nullptr, 16));
    const std::size_t space = std::min(text.find(' '), text.size());
    return {text.substr(0, space), space < text.size() ? text.substr(space + 1) : std::string()};
}

int64_t job_page_position(const std::optional<std::string>& token) {
    if (!token) return 0;  // before the first job
    const std::optional<int64_t> seq = token->size() <= 18 ? parse_number<int64_t>(*token) : std::nullopt;
    if (!seq || *seq < 0) throw bad_page_token(*token, "up to 18 decimal digits");
    return *seq;
}

JobRecord find_job(State& state, const std::string& id) {
    std::optional<JobRecord> job;
    if (is_hex_id(id, 32)) job = state.job(id);
    if (!job) throw not_found("job", id);
    return *job;
}

// Removes a folder and everything in it when the scope ends (an upload's staging folder).
struct RemoveOnExit {
    fs::path dir;
    ~RemoveOnExit() {
        std::error_code ec;
        fs::remove_all(dir, ec);
    }
};

// An upload written to a file as it arrives, made durable (fsync) before it is used.
class UploadFile {
public:
    explicit UploadFile(const fs::path& file) : fd_(::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600)) {
        if (fd_ < 0) throw HttpError(500, "internal", cat("cannot create ", file.string(), ": ", std::strerror(errno)));
    }
    ~UploadFile() {
        if (fd_ >= 0) ::close(fd_);
    }
    UploadFile(const UploadFile&) = delete;
    UploadFile& operator=(const UploadFile&) = delete;
    bool write(const char* data, std::size_t size) {
        while (size > 0) {
            const ssize_t n = ::write(fd_, data, size);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) return false;
            data += n, size -= std::size_t(n);
        }
        return true;
    }
    bool sync_and_close() {
        const bool ok = ::fsync(fd_) == 0;
        const bool closed = ::close(fd_) == 0;
        fd_ = -1;
        return ok && closed;
    }

private:
    int fd_;
};

HttpError too_large(uint64_t max_bytes) {
    return HttpError(413, "payload_too_large", cat("the dataset is over the server's limit of ", max_bytes, " bytes (--max-upload-bytes)"),
                     {{"max_bytes", max_bytes}});
}

// Uploads and deletions of one dataset, serialised by its id: the file's move into place and the
// record's insertion on one side, the record's deletion and the file's removal on the other, so that
// an answered upload always has its file (an upload racing a DELETE of the same bytes used to answer
// 201 with its zip removed). A fixed set of mutexes, chosen by the id: datasets that share one only
// wait for each other's renames, never for a validation.
class DatasetLocks {
public:
    std::unique_lock<std::mutex> lock(const std::string& id) {
        return std::unique_lock(mutexes_[std::hash<std::string>{}(id) % mutexes_.size()]);
    }

private:
    std::array<std::mutex, 64> mutexes_;
};

bool dataset_file_exists(const ServerPaths& paths, const std::string& id) {
    std::error_code ec;
    return fs::is_regular_file(paths.dataset_file(id), ec);
}

// If-None-Match (RFC 9110 §13.1.2): "*", or a comma-separated list of entity tags, weak ones
// (W/"...") compared weakly.
bool etag_matches(const std::string& header, const std::string& etag) {
    std::size_t at = 0;
    while (at < header.size()) {
        std::size_t end = header.find(',', at);
        if (end == std::string::npos) end = header.size();
        std::string tag = header.substr(at, end - at);
        tag.erase(0, tag.find_first_not_of(" \t"));
        tag.erase(tag.find_last_not_of(" \t") + 1);
        if (tag.rfind("W/", 0) == 0) tag.erase(0, 2);
        if (tag == "*" || tag == etag) return true;
        at = end + 1;
    }
    return false;
}

// The dataset's name from the upload (?name=): what lists, models and plots show instead of its
// SHA-256. Checked before the body is read: 1 to kMaxDatasetName bytes, no control characters.
constexpr std::size_t kMaxDatasetName = 200;
std::optional<std::string> dataset_name_option(const Request& request) {
    std::optional<std::string> name = request.query("name");
    if (!name) return std::nullopt;
    auto refuse = [&](const std::string& why) { throw HttpError(400, "bad_name", cat("name: ", why), {{"parameter", "name"}}); };
    if (name->empty()) refuse("empty (leave the parameter out to keep the archive's own name)");
    if (name->size() > kMaxDatasetName) refuse(cat(name->size(), " bytes, over the limit of ", kMaxDatasetName));
    for (std::size_t i = 0; i < name->size(); ++i)
        if (const auto c = static_cast<unsigned char>((*name)[i]); c < 0x20 || c == 0x7f)
            refuse(cat("holds control character ", int(c), " at position ", i));
    return name;
}

Response upload_dataset(Request& request, State& state, const ServerPaths& paths, const ApiOptions& options, DatasetLocks& locks) {
    const std::optional<std::string> name = dataset_name_option(request);
    if (const auto n = request.content_length(); n && *n > options.max_upload_bytes) throw too_large(options.max_upload_bytes);
    if (!request.has_body())
        throw HttpError(400, "empty_body",
                        "the body is empty: send the dataset's .zip (Content-Type: application/zip) or UBO2014 .btf file "
                        "(application/octet-stream) as the body");
    std::optional<Sha256Digest> announced;
    if (const auto header = request.header("Content-Digest")) {
        try {
            announced = content_digest_sha256(*header);
        } catch (const Error& e) {
            throw HttpError(400, "bad_digest", e.what(), {{"header", "Content-Digest"}});
        }
        if (!announced)
            throw HttpError(400, "bad_digest", "Content-Digest has no sha-256 entry (the only algorithm this server checks)",
                            {{"header", "Content-Digest"}});
    }

    // Streamed into a staging folder of its own, hashed on the way; nothing of it stays on failure.
    const fs::path staging = paths.uploads() / random_hex(16);
    fs::create_directories(staging);
    const RemoveOnExit cleanup{staging};
    const fs::path partial = staging / "upload.partial";
    UploadFile out(partial);
    Sha256 sha;
    uint64_t bytes = 0;
    bool over = false, write_failed = false;
    const bool complete = request.read_body([&](const char* data, std::size_t size) {
        if (bytes + size > options.max_upload_bytes) {
            over = true;
            return false;
        }
        if (!out.write(data, size)) {
            write_failed = true;
            return false;
        }
        sha.update(data, size);
        bytes += size;
        return true;
    });
    if (over) throw too_large(options.max_upload_bytes);
    if (write_failed) throw HttpError(507, "insufficient_storage", cat("cannot write the upload: ", std::strerror(errno)));
    if (!complete) throw HttpError(400, "incomplete_body", "the body could not be read in full (the client stopped or timed out)");
    if (!out.sync_and_close()) throw HttpError(507, "insufficient_storage", "cannot make the upload durable (fsync failed)");
    const Sha256Digest digest = sha.finish();
    const std::string id = to_hex(digest);
    if (announced && *announced != digest)
        throw HttpError(400, "digest_mismatch", "the body's SHA-256 differs from its Content-Digest: it was changed on the way",
                        {{"received_sha256", id}, {"announced_sha256", to_hex(*announced)}});

    // Stored once. A record whose file is gone (lost to that race before, or removed by hand) is
    // healed below by this upload's bytes, which are the same.
    if (const auto existing = state.dataset(id); existing && dataset_file_exists(paths, id))
        return Response::json(200, dataset_json(*existing));

    // Validated where it is, under its final name (the reader names the dataset by its file, and
    // knows a .btf by its extension), then moved into place.
    const std::string extension = Ubo2014File::has_signature(partial) ? ".btf" : ".zip";
    const fs::path zip = staging / (id + extension);
    fs::rename(partial, zip);
    json summary;
    try {
        summary = dataset_summary(Dataset::open(zip));
        if (name) summary["name"] = *name;
    } catch (const Error& e) {
        throw HttpError(422, "invalid_dataset", without_folder(e.what(), staging), {{"sha256", id}});
    }
    const auto lock = locks.lock(id);
    if (const auto existing = state.dataset(id)) {  // recorded meanwhile, or a record without its file
        if (!dataset_file_exists(paths, id)) commit_file(zip, paths.dataset_file(id, extension));
        return Response::json(200, dataset_json(*existing));
    }
    commit_file(zip, paths.dataset_file(id, extension));  // in place durably (file, rename, folder) before it is recorded
    const DatasetRecord record{id, bytes, summary, utc_now()};
    // New, or a deleted record of the same bytes brought back; under the lock no live one can appear.
    if (!state.insert_dataset(record))
        if (const auto existing = state.dataset(id)) return Response::json(200, dataset_json(*existing));
    Response response = Response::json(201, dataset_json(record));
    response.headers.emplace_back("Location", "/v1/datasets/" + id);
    return response;
}

// The Idempotency-Key of a request (draft-ietf-httpapi-idempotency-key-header): 1..255 visible
// ASCII characters; nullopt when absent.
std::optional<std::string> idempotency_key(const Request& request) {
    const auto key = request.header("Idempotency-Key");
    if (!key) return std::nullopt;
    const bool visible = std::all_of(key->begin(), key->end(), [](unsigned char c) { return c > 32 && c < 127; });
    if (key->empty() || key->size() > 255 || !visible)
        throw HttpError(400, "bad_idempotency_key", "Idempotency-Key must be 1 to 255 visible ASCII characters (a UUID, say)",
                        {{"header", "Idempotency-Key"}});
    return key;
}

Response create_job(Request& request, State& state, Worker& worker, JobEvents& events, const ApiOptions& options) {
    const std::optional<std::string> key = idempotency_key(request);
    const std::string body = request.body(options.max_json_bytes);
    json doc;
    try {
        doc = json::parse(body);
    } catch (const json::exception& e) {
        throw HttpError(400, "malformed_json", cat("the body is not JSON: ", e.what()));
    }
    if (!doc.is_object()) throw HttpError(400, "invalid_request", "the body must be a JSON object {\"dataset\": id, \"options\": {...}}");
    for (const auto& [field, value] : doc.items())
        if (field != "dataset" && field != "options")
            throw HttpError(400, "invalid_request", cat("'", field, "' is not a field of a job (the fields are: dataset, options)"),
                            {{"field", field}});
    if (!doc.contains("dataset") || !doc["dataset"].is_string())
        throw HttpError(400, "invalid_request", "'dataset' must be the id of an uploaded dataset (a string)", {{"field", "dataset"}});
    const std::string dataset_id = doc["dataset"].get<std::string>();
    FitSettings spec;
    try {
        spec = fit_settings_from_json(doc.contains("options") ? doc["options"] : json::object());
    } catch (const OptionError& e) {
        throw invalid_option(e);
    }
    std::optional<DatasetRecord> dataset;
    if (is_hex_id(dataset_id, 64)) dataset = state.dataset(dataset_id);
    if (!dataset) throw not_found("dataset", dataset_id);
    try {
        check_fit_levels(spec, dataset->summary.at("width").get<uint32_t>(), dataset->summary.at("height").get<uint32_t>());
    } catch (const OptionError& e) {
        throw invalid_option(e);
    }

    JobRecord job;
    job.id = random_hex(16);
    job.dataset = dataset_id;
    job.state = JobState::queued;
    job.options = fit_settings_json(spec);
    job.created_at = utc_now();
    std::optional<State::IdempotencyKey> idempotency;
    if (key) {  // the request as the server understood it: the same job asked for twice is the same request
        const std::string normalised = json{{"dataset", dataset_id}, {"options", job.options}}.dump();
        Sha256 sha;
        sha.update(normalised.data(), normalised.size());
        idempotency = State::IdempotencyKey{*key, to_hex(sha.finish())};
    }
    const State::JobInsertion insertion = state.insert_job(job, idempotency);
    switch (insertion.outcome) {
    case State::JobInsertion::no_dataset: throw not_found("dataset", dataset_id);  // deleted just now
    case State::JobInsertion::key_reused:
        throw HttpError(422, "idempotency_key_reused",
                        cat("Idempotency-Key '", *key, "' was used for a different request (job ", insertion.job,
                            "): use a new key for a new job"),
                        {{"header", "Idempotency-Key"}, {"job", insertion.job}});
    case State::JobInsertion::replayed: {
        Response response = Response::json(200, job_json(find_job(state, insertion.job), worker));
        response.headers.emplace_back("Location", "/v1/jobs/" + insertion.job);
        response.headers.emplace_back("Idempotent-Replayed", "true");
        return response;
    }
    case State::JobInsertion::inserted: break;
    }
    events.changed(job.id);
    worker.notify();
    Response response = Response::json(201, job_json(job, worker));
    response.headers.emplace_back("Location", "/v1/jobs/" + job.id);
    return response;
}

Response delete_dataset(const std::string& id, State& state, const ServerPaths& paths, DatasetLocks& locks) {
    std::vector<std::string> store_keys;
    const auto lock = locks.lock(id);
    State::DatasetDeletion outcome = State::DatasetDeletion::not_found;
    if (is_hex_id(id, 64)) outcome = state.delete_dataset(id, &store_keys);
    if (outcome == State::DatasetDeletion::not_found) throw not_found("dataset", id);
    if (outcome == State::DatasetDeletion::in_use)
        throw HttpError(409, "dataset_in_use", cat("dataset ", id, " is used by a queued or running job: cancel it or wait for it to end"),
                        {{"dataset", id}});
    std::error_code ec;  // marked deleted first: a file left by a failure here is only disk space
    fs::remove(paths.dataset_file(id), ec);
    for (const std::string& key : store_keys)
        if (is_hex_id(key, 32)) fs::remove_all(paths.stores() / key, ec);  // a store key is 128 bits in hex
    return Response::no_content();
}

// 204 at once: the job is gone from the API. A running one is cancelled, and the worker removes its
// files when its fit has stopped (Worker::release); any other's are removed here.
Response delete_job(const std::string& id, State& state, Worker& worker, JobEvents& events, const ServerPaths& paths) {
    State::JobDeletion outcome = State::JobDeletion::not_found;
    if (is_hex_id(id, 32)) outcome = state.delete_job(id);
    if (outcome == State::JobDeletion::not_found) throw not_found("job", id);
    if (outcome == State::JobDeletion::stopping) worker.request_cancel(id);
    else paths.remove_job_files(id);
    events.changed(id);  // its event streams end
    return Response::no_content();
}

Response cancel_job(const std::string& id, State& state, Worker& worker, JobEvents& events) {
    const JobRecord job = find_job(state, id);
    if (job.state == JobState::cancelled) return Response::json(200, job_json(job, worker));
    if (job.done())
        throw HttpError(409, "already_done", cat("job ", id, " has already ", job_state_name(job.state)), {{"state", job_state_name(job.state)}});
    bool cancelled = false;
    if (job.state == JobState::queued) events.record(id, [&] { return cancelled = state.cancel_queued(id); });
    if (cancelled) return Response::json(200, job_json(find_job(state, id), worker));
    worker.request_cancel(id);  // running, or started just now
    return Response::json(202, job_json(find_job(state, id), worker));
}

JobRecord succeeded_job(State& state, const std::string& id, const char* what) {
    JobRecord job = find_job(state, id);
    if (job.state != JobState::succeeded)
        throw HttpError(409, cat("no_", what), cat("job ", id, " is ", job_state_name(job.state), ": only a succeeded job has a ", what),
                        {{"state", job_state_name(job.state)}});
    return job;
}

Response job_model(const Request& request, const std::string& id, State& state, const ServerPaths& paths) {
    const JobRecord job = succeeded_job(state, id, "model");
    const fs::path file = paths.model(id);
    if (!fs::exists(file)) throw HttpError(500, "internal", cat("the model of job ", id, " is missing from the data folder"));
    const std::string etag = "\"" + job.result.at("model").at("sha256").get<std::string>() + "\"";
    Response response;
    response.headers.emplace_back("ETag", etag);
    // The client's copy is current: its ETag, one of a list of them, or "*" (any copy of it).
    if (const auto match = request.header("If-None-Match"); match && etag_matches(*match, etag)) {
        response.status = 304;
        response.content_type.clear();
        return response;
    }
    response.content_type = "application/octet-stream";
    response.file = file;
    response.headers.emplace_back("Content-Disposition", "attachment; filename=\"" + id + ".btfm\"");
    return response;
}

// The report that the fit wrote beside the model, its model and its files (images) named by the
// routes that serve them: no server path leaves the server.
Response job_report(const std::string& id, State& state, const ServerPaths& paths) {
    succeeded_job(state, id, "report");
    std::ifstream in(fit_report_file(paths.model(id)));
    if (!in) throw HttpError(500, "internal", cat("the report of job ", id, " is missing from the data folder"));
    json report = json::parse(in, nullptr, false);
    if (report.is_discarded()) throw HttpError(500, "internal", cat("the report of job ", id, " is not readable"));
    report["model"]["file"] = "/v1/jobs/" + id + "/model";
    json files = json::array();
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(fit_report_dir(paths.model(id)), ec))
        if (entry.is_regular_file()) files.push_back(entry.path().filename().string());
    std::sort(files.begin(), files.end());
    report["files"] = {{"base", "/v1/jobs/" + id + "/report/"}, {"names", files}};
    return Response::json(200, report);
}

// One file of the report's folder (an image) by its name; the name cannot leave the folder.
Response job_report_file(const std::string& id, const std::string& name, State& state, const ServerPaths& paths) {
    succeeded_job(state, id, "report");
    const bool plain = !name.empty() && name.size() <= 128 && name[0] != '.' &&
                       std::all_of(name.begin(), name.end(), [](unsigned char c) { return std::isalnum(c) || c == '_' || c == '-' || c == '.'; });
    const fs::path file = fit_report_dir(paths.model(id)) / name;
    if (!plain || !fs::is_regular_file(file))
        throw HttpError(404, "not_found", cat("job ", id, "'s report has no file '", name, "' (GET /v1/jobs/", id, "/report lists them)"),
                        {{"file", name}});
    Response response;
    const std::string extension = file.extension().string();
    response.content_type = extension == ".png"    ? "image/png"
                            : extension == ".svg"  ? "image/svg+xml"
                            : extension == ".exr"  ? "image/x-exr"
                            : extension == ".json" ? "application/json"
                                                   : "application/octet-stream";
    response.file = file;
    return response;
}

// The model as a WebGL2 renderer draws it (the dashboard's preview): btf-export's GLSL ES 3.00 text
// for this model (the project's own shader source, built in) and the texture layers it reads, in
// order, as planes of the model file (GET /v1/jobs/{id}/model).
Response job_shader(const Request& request, const std::string& id, State& state, const ServerPaths& paths) {
    succeeded_job(state, id, "model");
    std::optional<ModelFilter> asked;
    if (const auto filter = request.query("filter"); filter && !parse_filter_choice(*filter, asked))
        throw HttpError(400, "bad_filter", cat("filter must be ", model_filter_choices(), ", got \"", *filter, "\""), {{"parameter", "filter"}});
    const ModelFile model = read_model(paths.model(id));
    const TextureLayout layout = texture_layout(model);
    const ModelFilter filter = chosen_model_filter(asked, model);
    json levels = json::array();
    for (const ModelLevel& level : model.levels) levels.push_back({{"width", level.width}, {"height", level.height}});
    return Response::json(200, {{"dialect", "glsl-es-3.00"},
                                {"text", standalone_glsl_es(layout, filter, model.levels.size())},
                                {"filter", model_filter_name(filter)},
                                {"lobes", layout.shape.lobes},
                                {"modes", layout.shape.modes},
                                {"layers", layout.planes},
                                {"levels", levels},
                                {"color", model.color}});
}

// A texture map (btf-texture's file, proto/texture-map.md) sent as the body, read and checked against
// the job's model by the library that every renderer uses, and answered as the dashboard's preview
// uploads it: little-endian uint32 width, height, then (X, Y) per texel, row-major. Nothing is kept.
Response decode_texture_map(Request& request, const std::string& id, State& state, const ServerPaths& paths) {
    succeeded_job(state, id, "model");
    if (!request.has_body()) throw HttpError(400, "no_texture_map", "send the texture map file (btf-texture's .exr) as the body");
    const std::string body = request.body(kMaxTextureMapBytes);
    TextureMapFile map;
    try {
        map = read_texture_map(std::as_bytes(std::span(body.data(), body.size())), "the texture map");
    } catch (const Error& e) {
        throw HttpError(400, "bad_texture_map", e.what());
    }
    const ModelFile model = read_model(paths.model(id));  // only for a readable map: a model is large
    try {
        check_map_fits_model(map, model, "the texture map");
    } catch (const Error& e) {
        throw HttpError(422, "texture_map_of_another_model", e.what(),
                        {{"map_exemplar", {map.map.exemplar_width, map.map.exemplar_height}},
                         {"model", {model.levels.front().width, model.levels.front().height}}});
    }
    Response response;
    response.content_type = "application/octet-stream";
    const uint32_t header[2] = {map.map.width, map.map.height};
    static_assert(std::endian::native == std::endian::little, "the answer is little-endian, as this machine");
    response.body.reserve(sizeof header + map.map.coords.size() * sizeof(uint32_t));
    response.body.append(reinterpret_cast<const char*>(header), sizeof header);
    response.body.append(reinterpret_cast<const char*>(map.map.coords.data()), map.map.coords.size() * sizeof(uint32_t));
    return response;
}

// The fit option table (compute/options/fit_option_table.h) as data, for forms: what btf-fit's
// --help says of each option, and the bounds its readers check.
json fit_options_json() {
    json list = json::array();
    for (const FitOption& o : fit_options()) {
        const char* kind = o.kind == FitOptionKind::integer ? "integer" : o.kind == FitOptionKind::number ? "number"
                         : o.kind == FitOptionKind::boolean ? "boolean" : "word";
        json option = {{"key", o.key}, {"flag", o.flag}, {"kind", kind}, {"default", o.default_text},
                       {"help", o.help}, {"help_text", o.help_text()}, {"requirement", o.requirement()}};
        if (o.kind == FitOptionKind::integer || o.kind == FitOptionKind::number) {
            option["min"] = o.min;
            option["max"] = std::isfinite(o.max) ? json(o.max) : json(nullptr);
            option["min_open"] = o.min_open;
            option["max_open"] = o.max_open;
        }
        if (o.kind == FitOptionKind::word) option["choices"] = std::vector<std::string>(o.choices.begin(), o.choices.end());
        list.push_back(std::move(option));
    }
    return {{"options", list}};
}

// Server-Sent Events: the job as GET /v1/jobs/{id} shows it, each time it changes (at most
// kEventsPerSecond a second: a stream shows the latest state, not every step), a heartbeat comment
// while nothing changes, and the end of the stream after the event in which the job is done. Event
// ids grow (JobEvents); with Last-Event-ID, the state of that id is not sent again.
Response job_events(Request& request, State& state, Worker& worker, JobEvents& events, const ApiOptions& options,
                    const std::shared_ptr<std::atomic<int>>& open_streams) {
    const std::string id = find_job(state, request.capture(0)).id;
    uint64_t last_sent = 0;
    if (const auto header = request.header("Last-Event-ID"); header && !header->empty()) {
        const auto n = parse_number<uint64_t>(*header);
        if (!n) throw HttpError(400, "bad_last_event_id", cat("Last-Event-ID '", *header, "' is not an event id of this server (a number)"),
                                {{"header", "Last-Event-ID"}});
        last_sent = *n;
    }
    if (open_streams->fetch_add(1) >= int(options.max_event_streams)) {
        open_streams->fetch_sub(1);
        Response busy = Response::error(HttpError(503, "too_many_streams",
                                                  cat("the server already serves ", options.max_event_streams,
                                                      " event streams: poll GET /v1/jobs/", id, " instead, or retry later"),
                                                  {{"max_event_streams", options.max_event_streams}}));
        busy.headers.emplace_back("Retry-After", "5");
        return busy;
    }
    Response response;
    response.content_type = "text/event-stream";
    response.headers.emplace_back("Cache-Control", "no-store");
    response.headers.emplace_back("X-Accel-Buffering", "no");
    const auto heartbeat = options.event_heartbeat;
    response.stream = [&state, &worker, &events, id, last_sent, heartbeat, open_streams](const Response::StreamWrite& write) mutable {
        struct Release {
            std::shared_ptr<std::atomic<int>> count;
            ~Release() { count->fetch_sub(1); }
        } release{open_streams};
        if (!write("retry: 2000\n\n")) return;
        uint64_t latest = events.current(id);
        auto next_allowed = std::chrono::steady_clock::now();
        std::optional<JobState> sent_state;  // the state this connection sent last
        auto job_event = [&worker](uint64_t event_id, const JobRecord& job) {
            return cat("id: ", event_id, "\nevent: job\ndata: ", json_text(job_json(job, worker)), "\n\n");
        };
        while (!events.stopping()) {
            if (latest != last_sent) {
                std::this_thread::sleep_until(next_allowed);
                // The state and its event id together (what changed while waiting is in this event too).
                std::optional<JobRecord> job;
                std::tie(latest, job) = events.read(id, [&] { return state.job(id); });
                if (!job) return;
                if (!write(job_event(latest, *job))) return;
                last_sent = latest;
                sent_state = job->state;
                if (job->done()) return;
                next_allowed = std::chrono::steady_clock::now() + std::chrono::milliseconds(1000 / kEventsPerSecond);
            } else if (const std::optional<JobRecord> job = state.job(id); !job || job->done()) {
                // Done with no new event: the client had this state before (Last-Event-ID), or it came by
                // a change announced after it was written (not through JobEvents::record): then this
                // connection has sent another state, and the final one follows.
                if (!job || !sent_state || *sent_state == job->state) return;
                write(job_event(events.current(id), *job));
                return;
            }
            latest = events.wait(id, last_sent, heartbeat);
            if (latest == last_sent && !events.stopping() && !write(": heartbeat\n\n")) return;
        }
    };
    return response;
}

}  // namespace

void add_api_routes(HttpServer& http, State& state, Worker& worker, JobEvents& events, const ServerPaths& paths,
                    const ApiOptions& options, Sessions& sessions) {
    http.set_gate([options, &sessions](const Request& request) -> std::optional<Response> {
        if (request.path() == "/health") return std::nullopt;
        const Caller caller = identify_caller(request, options.token, sessions);
        if (is_web_path(request.path())) return web_gate(request, caller);
        if (caller.kind == Caller::Kind::anonymous) {
            Response refusal = Response::error(HttpError(401, "unauthorized", caller.refusal));
            refusal.headers.emplace_back("WWW-Authenticate", "Bearer");
            return refusal;
        }
        if (caller.kind == Caller::Kind::session && request.method() != "GET" && request.method() != "HEAD")
            check_session_request(request, *caller.session);
        if (const auto encoding = request.header("Content-Encoding"); encoding && ascii_lower(*encoding) != "identity")
            throw HttpError(415, "unsupported_encoding", cat("Content-Encoding '", *encoding, "' is not accepted: send the body as it is"));
        if (const auto type = request.header("Content-Type"); type && ascii_lower(*type).rfind("multipart/", 0) == 0)
            throw HttpError(415, "unsupported_media_type", "multipart bodies are not accepted: send the file itself as the body");
        if (const auto n = request.content_length(); n && *n > options.max_upload_bytes) throw too_large(options.max_upload_bytes);
        return std::nullopt;
    });
    add_web_routes(http, sessions, options.token);

    http.route("GET", "/health", [&worker](Request&) {
        const Worker::DeviceStatus device = worker.device();
        if (device.state == Worker::DeviceState::ready) return Response::json(200, {{"status", "ok"}, {"device", device.text}, {"version", software_version()}});
        if (device.state == Worker::DeviceState::failed) throw HttpError(503, "device_failed", device.text);
        throw HttpError(503, "starting", "the Vulkan device is being opened");
    });
    http.route("GET", "/v1/openapi.yaml", [](Request&) {
        Response response;
        response.content_type = "application/yaml";
        response.body.assign(reinterpret_cast<const char*>(embedded::openapi_yaml), sizeof embedded::openapi_yaml - 1);
        return response;
    });
    auto dataset_locks = std::make_shared<DatasetLocks>();
    http.route("POST", "/v1/datasets", [&state, &paths, options, dataset_locks](Request& request) {
        return upload_dataset(request, state, paths, options, *dataset_locks);
    });
    http.route("GET", "/v1/datasets", [&state](Request& request) {
        const PageRequest page = page_request(request);
        const State::DatasetPage found = state.datasets(page.token ? std::optional(dataset_page_position(*page.token)) : std::nullopt, page.size);
        json list = json::array();
        for (const DatasetRecord& r : found.datasets) list.push_back(dataset_json(r));
        json out = {{"datasets", list}};
        if (found.next) out["next_page_token"] = dataset_page_token(*found.next);
        return Response::json(200, out);
    });
    http.route("GET", "/v1/datasets/([^/]+)", [&state](Request& request) {
        const std::string& id = request.capture(0);
        std::optional<DatasetRecord> dataset;
        if (is_hex_id(id, 64)) dataset = state.dataset(id);
        if (!dataset) throw not_found("dataset", id);
        return Response::json(200, dataset_json(*dataset));
    });
    http.route("DELETE", "/v1/datasets/([^/]+)",
               [&state, &paths, dataset_locks](Request& request) { return delete_dataset(request.capture(0), state, paths, *dataset_locks); });
    http.route("POST", "/v1/jobs",
               [&state, &worker, &events, options](Request& request) { return create_job(request, state, worker, events, options); });
    http.route("GET", "/v1/jobs", [&state, &worker](Request& request) {
        const PageRequest page = page_request(request);
        const State::JobPage found = state.jobs(job_page_position(page.token), page.size);
        json list = json::array();
        for (const JobRecord& r : found.jobs) list.push_back(job_json(r, worker));
        json out = {{"jobs", list}};
        if (found.next) out["next_page_token"] = std::to_string(*found.next);
        return Response::json(200, out);
    });
    http.route("DELETE", "/v1/jobs/([^/:]+)", [&state, &worker, &events, &paths](Request& request) {
        return delete_job(request.capture(0), state, worker, events, paths);
    });
    http.route("GET", "/v1/jobs/([^/:]+)", [&state, &worker](Request& request) {
        return Response::json(200, job_json(find_job(state, request.capture(0)), worker));
    });
    http.route("POST", "/v1/jobs/([^/:]+):cancel",
               [&state, &worker, &events](Request& request) { return cancel_job(request.capture(0), state, worker, events); });
    auto open_streams = std::make_shared<std::atomic<int>>(0);
    http.route("GET", "/v1/jobs/([^/:]+)/events", [&state, &worker, &events, options, open_streams](Request& request) {
        return job_events(request, state, worker, events, options, open_streams);
    });
    http.route("GET", "/v1/jobs/([^/:]+)/model",
               [&state, &paths](Request& request) { return job_model(request, request.capture(0), state, paths); });
    http.route("GET", "/v1/jobs/([^/:]+)/report",
               [&state, &paths](Request& request) { return job_report(request.capture(0), state, paths); });
    http.route("GET", "/v1/jobs/([^/:]+)/shader",
               [&state, &paths](Request& request) { return job_shader(request, request.capture(0), state, paths); });
    http.route("POST", "/v1/jobs/([^/:]+)/texture-map:decode",
               [&state, &paths](Request& request) { return decode_texture_map(request, request.capture(0), state, paths); });
    http.route("GET", "/v1/fit-options", [](Request&) { return Response::json(200, fit_options_json()); });
    http.route("GET", "/v1/jobs/([^/:]+)/report/([^/]+)", [&state, &paths](Request& request) {
        return job_report_file(request.capture(0), request.capture(1), state, paths);
    });
}

}  // namespace btf::server
