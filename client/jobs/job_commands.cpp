#include "job_commands.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "client_config.h"
#include "dataset_archive.h"
#include "base/durable_file.h"
#include "event_stream.h"
#include "file_digest.h"
#include "base/job_state.h"
#include "command_line/command_line.h"
#include "options/fit_option_table.h"
#include "http_client.h"
#include "progress_line.h"

namespace btf::client {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kExitOk = 0;

// Something failed; the message says what (exit 1).
class Failure : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// ---------------------------------------------------------------------------------------------------
// Command lines

// What every job command takes: the server and its token (client_config.h finds them when not given).
struct CommonArgs {
    std::vector<std::string> positional;
    std::string server, token_file;
};

// A job command's command line with the common options, and the config file in its help.
struct JobCommandLine {
    CommonArgs common;
    CommandLine line;

    JobCommandLine(const std::string& command, const std::string& usage, const std::string& description)
        : line("btf-client " + command, usage, description) {
        line.text("--server", common.server, "URL",
                  "The server (default: $BTF_SERVER, else \"server\" in the config file, else " + std::string(kDefaultServer) + ")");
        line.text("--token-file", common.token_file, "FILE",
                  "The file holding the server's bearer token (default: $BTF_TOKEN, which is the token itself, else "
                  "\"token_file\" in the config file; the server writes it to DATA_DIR/token)");
        line.footer("config file: " + config_file_path().string() + " ({\"server\": URL, \"token_file\": FILE})");
    }

    // Parses; false when --help or --version was answered.
    bool parse(int argc, char** argv) { return line.parse(argc, argv); }

    // The server and token as given, checked.
    ServerFlags server_flags() const {
        ServerFlags flags;
        if (line.given("--server")) {
            const auto url = parse_server_url(common.server);
            if (!url) throw UsageError("--server must be a URL like " + std::string(kDefaultServer) + ", got \"" + common.server + "\"");
            flags.server = *url;
        }
        if (line.given("--token-file")) flags.token_file = common.token_file;
        return flags;
    }
};

// A job id as the server gives them; anything else would not name one job's path.
std::string job_id_argument(const std::string& text) {
    const bool plain = !text.empty() && std::all_of(text.begin(), text.end(), [](unsigned char c) {
        return std::isalnum(c) || c == '-' || c == '_';
    });
    if (!plain) throw UsageError("\"" + text + "\" is not a job id (submit and list print them)");
    return text;
}

// The one positional argument of "COMMAND [options] ID".
std::string job_id(const std::vector<std::string>& positional) {
    if (positional.empty()) throw UsageError("which job? give its id");
    if (positional.size() > 1) throw UsageError("unexpected argument \"" + positional[1] + "\"");
    return job_id_argument(positional[0]);
}

const char* const kJobIdHelp = "The job's id, as submit and list print it";

// ---------------------------------------------------------------------------------------------------
// Talking to the server

// A string field of a JSON object; the fallback when it is absent or not a string.
std::string text(const json& j, const char* key, const std::string& fallback = "") {
    const auto it = j.find(key);
    return it != j.end() && it->is_string() ? it->get<std::string>() : fallback;
}

// The job's state (job_state.h); nullopt for one this client does not know. Shown as the server names it.
std::optional<JobState> state_of(const json& job) { return parse_job_state(text(job, "state")); }


struct Session {
    ServerSettings settings;
    ServerConnection connection;
};

Session connect(const JobCommandLine& command_line) {
    ServerSettings settings = resolve_server_settings(command_line.server_flags());
    ServerConnection connection(settings.url, settings.token);
    return {std::move(settings), std::move(connection)};
}

// The server's own message for a refusal ("btf-client: error: <message>"), with a hint where the
// cause is likely on this side.
[[noreturn]] void refused(const Session& session, const HttpReply& reply) {
    std::string message;
    const json body = json::parse(reply.body, nullptr, false);
    if (body.is_object() && body.contains("error") && !text(body["error"], "message").empty()) {
        message = text(body["error"], "message");
    } else {  // not btf-server's error shape (a proxy, another program on that port)
        std::string text = reply.body.substr(0, std::min<std::size_t>(reply.body.find('\n'), 200));
        message = "the server at " + session.settings.url + " answered HTTP " + std::to_string(reply.status) +
                  (text.empty() ? " with no message" : ": " + text) + " (is it btf-server?)";
    }
    if (reply.status == 401)
        message += session.settings.token ? " (the token came from " + session.settings.token_source + ")"
                                          : " (no token was given: use --token-file FILE, $BTF_TOKEN or \"token_file\" in " +
                                                config_file_path().string() + ")";
    throw Failure(message);
}

json parse_body(const Session& session, const HttpReply& reply) {
    json body = json::parse(reply.body, nullptr, false);
    if (!body.is_object()) throw Failure("the server at " + session.settings.url + " answered with something that is not a JSON object");
    return body;
}

std::string job_path(const std::string& id) { return "/v1/jobs/" + id; }

json get_job(Session& session, const std::string& id) {
    const HttpReply reply = session.connection.get(job_path(id));
    if (reply.status != 200) refused(session, reply);
    return parse_body(session, reply);
}

// ---------------------------------------------------------------------------------------------------
// Showing jobs

// An RMS as the tables show it: "0.01234".
std::string rms_text(double x) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.5f", x);
    return buffer;
}

// A share 0..1 as "42%".
std::string percent_text(double share) { return std::to_string(int(std::lround(100 * share))) + "%"; }

// Where a job is: the share done (when known), the phase (changes start a new log line), the rest.
struct JobView {
    std::optional<double> done;
    std::string phase, detail;
};

JobView view_of(const json& job) {
    const std::optional<JobState> state = state_of(job);
    if (state != JobState::running)
        return {state == JobState::succeeded ? std::optional<double>(1.0) : std::nullopt, text(job, "state", "?"), ""};
    const json& p = job.contains("progress") ? job["progress"] : json();
    if (!p.is_object()) return {std::nullopt, "running", ""};
    const std::string stage = text(p, "stage", "running");
    if (stage == "fitting") {
        JobView v;
        v.done = p.value("done", 0.0);
        v.phase = "level " + std::to_string(p.value("level", 0)) + " (" + std::to_string(p.value("level_index", 0) + 1) + "/" +
                  std::to_string(p.value("levels_total", 0)) + ")";
        v.detail = "tile " + std::to_string(p.value("tile", 0) + 1) + "/" + std::to_string(p.value("tiles", 0)) + "  active " +
                   std::to_string(p.value("active", 0)) + "/" + std::to_string(p.value("texels", 0)) + "  RMS " +
                   rms_text(p.value("rms", 0.0)) + "  " + format_seconds(p.value("seconds", 0.0)) + "  ETA " +
                   (p.contains("eta") && p["eta"].is_number() ? format_seconds(p["eta"].get<double>()) : "--");
        return v;
    }
    if (p.contains("images_total") && p.value("images_total", 0) > 0) {
        const int done = p.value("images_done", 0), total = p.value("images_total", 0);
        return {double(done) / total, stage, "image " + std::to_string(done) + "/" + std::to_string(total)};
    }
    return {std::nullopt, stage, ""};
}

// The options that differ from their defaults (the table's), "lobes 3, modes 2"; "defaults" when none do.
std::string options_text(const json& options) {
    std::string out;
    if (!options.is_object()) return "defaults";
    for (const auto& [key, value] : options.items()) {
        const FitOption* o = find_fit_option(key);
        if (o) {
            const auto fallback = parse_fit_option_text(*o, o->default_text);
            const bool is_default = fallback && std::visit([&](const auto& d) { return json(d) == value; }, *fallback);
            if (is_default) continue;
        }
        out += (out.empty() ? "" : ", ") + key + " " + (value.is_string() ? value.get<std::string>() : value.dump());
    }
    return out.empty() ? "defaults" : out;
}

void print_job(const json& job) {
    auto row = [](const char* name, const std::string& value) {
        if (!value.empty()) std::printf("%-10s%s\n", name, value.c_str());
    };
    std::string state_line = text(job, "state") + ", attempt " + std::to_string(job.value("attempts", 0));
    if (job.value("cancel_requested", false)) state_line += ", cancel requested";
    row("job", text(job, "id"));
    row("state", state_line);
    row("dataset", text(job, "dataset"));
    row("options", options_text(job.contains("options") ? job["options"] : json()));
    row("created", text(job, "created_at"));
    row("started", text(job, "started_at"));
    row("finished", text(job, "finished_at"));
    if (state_of(job) == JobState::running) {
        const JobView v = view_of(job);
        row("progress", (v.done ? percent_text(*v.done) + "  " : "") + v.phase + (v.detail.empty() ? "" : "  " + v.detail));
    }
    if (job.contains("error") && job["error"].is_object())
        row("error", text(job["error"], "message") + " (" + text(job["error"], "code") + ")");
    if (job.contains("result") && job["result"].is_object()) {
        const json& r = job["result"];
        if (r.contains("model") && r["model"].is_object())
            row("model", format_bytes(r["model"].value("bytes", uint64_t{0})) + ", sha256 " + text(r["model"], "sha256") +
                             (r["model"].contains("shape") ? ", " + text(r["model"], "shape") : ""));
        row("fit", (r.contains("seconds") ? format_seconds(r.value("seconds", 0.0)) : std::string("?")) +
                       (r.contains("device") ? " on " + text(r, "device") : ""));
        if (r.contains("levels") && r["levels"].is_array()) {
            std::printf("%-10s%5s %11s %10s %10s %9s\n", "levels", "level", "size", "RMS", "held-out", "time s");
            for (const json& l : r["levels"]) {
                const std::string size = std::to_string(l.value("width", 0)) + "x" + std::to_string(l.value("height", 0));
                const double holdout = l.value("holdout_rms", 0.0);
                std::printf("%-10s%5d %11s %10.5f %10s %9.2f\n", "", l.value("level", 0), size.c_str(), l.value("rms", 0.0),
                            holdout > 0 ? rms_text(holdout).c_str() : "-", l.value("seconds", 0.0));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------------
// Watching a job: the event stream, else polling

using ShowJob = std::function<void(const json&)>;

// Follows GET /v1/jobs/{id}/events until the job is done and returns its last state; nullopt when the
// stream is not there (a server without it, too many streams) or keeps breaking off, so that the
// caller polls instead. A stream that breaks is reopened with Last-Event-ID.
std::optional<json> follow_events(Session& session, const std::string& id, const ShowJob& show) {
    constexpr int kReopens = 3;  // in a row without a new event
    constexpr auto kIdle = std::chrono::seconds(35);  // the server's heartbeats come every ~10 s
    std::string last_event_id;
    for (int opened = 0, quiet = 0; quiet <= kReopens; ++opened, ++quiet) {
        if (opened > 0) std::this_thread::sleep_for(std::chrono::seconds(1));  // a reopen, not in a tight loop
        std::optional<json> final_state;
        bool streaming = false;
        EventStreamParser parser([&](const ServerEvent& event) {
            if (event.type != "job") return true;
            const json job = json::parse(event.data, nullptr, false);
            if (!job.is_object()) return true;
            last_event_id = event.id;
            quiet = -1;  // this stream gave something new: it may be reopened again
            show(job);
            if (!job.value("done", false)) return true;
            final_state = job;
            return false;
        });
        HttpHeaders headers = {{"Accept", "text/event-stream"}};
        if (!last_event_id.empty()) headers.emplace_back("Last-Event-ID", last_event_id);
        try {
            const HttpReply reply = session.connection.get_streamed(
                job_path(id) + "/events", headers,
                [&](int status, const HttpHeaders& h) {
                    const auto type = HttpReply{status, h, {}}.header("Content-Type");
                    streaming = status == 200 && type && type->starts_with("text/event-stream");
                    return streaming;
                },
                [&](std::string_view data) { return parser.feed(data); }, kIdle);
            if (final_state) return final_state;
            if (!streaming) {
                if (reply.status == 401 || reply.status == 403) refused(session, reply);
                return std::nullopt;  // no stream here: poll
            }
        } catch (const ConnectionError&) {
            if (final_state) return final_state;
            if (last_event_id.empty()) return std::nullopt;  // never got going: poll
        }
    }
    return std::nullopt;
}

// Polls GET /v1/jobs/{id} until the job is done; rides out a server that is away for up to a minute
// (a restart: its jobs resume).
json poll_job(Session& session, const std::string& id, const ShowJob& show, ProgressLine& line) {
    constexpr auto kInterval = std::chrono::milliseconds(500);
    constexpr auto kPatience = std::chrono::seconds(60);
    bool away = false;
    std::chrono::steady_clock::time_point away_since;
    for (;;) {
        std::this_thread::sleep_for(kInterval);
        HttpReply reply;
        try {
            reply = session.connection.get(job_path(id));
        } catch (const ConnectionError& e) {
            const auto now = std::chrono::steady_clock::now();
            if (!away) away = true, away_since = now;
            if (now - away_since > kPatience) throw Failure(std::string(e.what()) + ", for over a minute");
            line.show(std::nullopt, "the server does not answer", "retrying");
            continue;
        }
        away = false;
        if (reply.status != 200) refused(session, reply);
        const json job = parse_body(session, reply);
        show(job);
        if (job.value("done", false)) return job;
    }
}

// The end of a job: a summary on stderr and 0 when it succeeded; Failure saying why otherwise.
int report_end(const json& job) {
    const std::string id = text(job, "id");
    const std::optional<JobState> state = state_of(job);
    if (state == JobState::succeeded) {
        std::string levels;
        if (job.contains("result") && job["result"].contains("levels") && job["result"]["levels"].is_array())
            for (const json& l : job["result"]["levels"])
                levels += (levels.empty() ? "" : ", ") + std::to_string(l.value("level", 0)) + ": " + rms_text(l.value("rms", 0.0));
        std::fprintf(stderr, "job %s succeeded%s; download the model with: btf-client download %s -o MODEL.btfm\n", id.c_str(),
                    levels.empty() ? "" : (" (RMS per level " + levels + ")").c_str(), id.c_str());
        return kExitOk;
    }
    if (state == JobState::failed) {
        const json& e = job.contains("error") ? job["error"] : json();
        throw Failure("job " + id + " failed: " + (e.is_object() ? text(e, "message", "no reason given") : "no reason given"));
    }
    if (state == JobState::cancelled) {
        std::string where;
        if (job.contains("progress") && job["progress"].is_object() && text(job["progress"], "stage") == "fitting")
            where = " at level " + std::to_string(job["progress"].value("level", 0)) + ", " +
                    percent_text(job["progress"].value("done", 0.0)) + " done";
        throw Failure("job " + id + " was cancelled" + (where.empty() ? "" : where + " (its checkpoint is kept on the server)"));
    }
    throw Failure("job " + id + " ended in state \"" + text(job, "state") + "\", which this client does not know");
}

// Follows the job to its end (the event stream unless `poll`) and reports it.
int watch_job(Session& session, const std::string& id, bool poll = false) {
    ProgressLine line;
    auto show = [&](const json& job) {
        const JobView v = view_of(job);
        line.show(v.done, v.phase, v.detail);
    };
    json job = get_job(session, id);
    show(job);
    if (!job.value("done", false)) {
        if (auto streamed = poll ? std::nullopt : follow_events(session, id, show)) job = std::move(*streamed);
        else job = poll_job(session, id, show, line);
    }
    line.end();
    return report_end(job);
}

// ---------------------------------------------------------------------------------------------------
// Uploading a dataset

struct UploadedDataset {
    json dataset;       // as GET /v1/datasets/{id} shows it
    bool known = false; // the server had these bytes already
};

UploadedDataset upload_dataset(Session& session, const fs::path& dataset) {
    std::error_code ec;
    const fs::file_status status = fs::status(dataset, ec);
    if (!fs::exists(status)) throw Failure("no such file or folder: " + dataset.string());
    std::optional<TemporaryFile> packed;
    fs::path archive = dataset;
    if (fs::is_directory(status)) {
        packed.emplace();
        ProgressLine line;
        pack_folder(dataset, packed->path(), [&](double done) { line.show(done, "packing " + dataset.string(), ""); });
        archive = packed->path();
    } else if (!fs::is_regular_file(status)) {
        throw Failure(dataset.string() + " is neither a folder nor a file (.zip or .btf)");
    }
    const FileDigest digest = sha256_file(archive);
    const auto bytes = uint64_t(fs::file_size(archive));

    // The server names datasets by their SHA-256: bytes it has need not travel again. This also
    // checks the token before a large body is sent.
    const HttpReply known = session.connection.get("/v1/datasets/" + digest.hex);
    if (known.status == 200) return {parse_body(session, known), true};
    if (known.status != 404) refused(session, known);

    // The server keeps the name the lab gave it (the folder's, or the archive's without .zip).
    const fs::path whole = fs::absolute(dataset).lexically_normal();  // "." and "data/" have names too
    const fs::path named = whole.filename().empty() ? whole.parent_path() : whole;
    const std::string name = fs::is_directory(status) ? named.filename().string() : named.stem().string();
    const std::string target = name.empty() ? std::string("/v1/datasets") : "/v1/datasets?name=" + query_value(name);
    ProgressLine line;
    HttpReply reply;
    try {
        const bool btf_file = archive.extension() == ".btf";  // the server knows it by its signature
        reply = session.connection.post_file(target, archive, btf_file ? "application/octet-stream" : "application/zip", {{"Content-Digest", "sha-256=:" + digest.base64 + ":"}},
                                             [&](uint64_t sent, uint64_t total) {
                                                 line.show(total ? double(sent) / double(total) : 1.0, "upload",
                                                           format_bytes(sent) + " of " + format_bytes(total));
                                             });
    } catch (const ConnectionError& e) {
        throw Failure(std::string(e.what()) + " (where a server stops reading an upload, the dataset, " + format_bytes(bytes) +
                      ", may be over its --max-upload-bytes)");
    }
    line.end();
    if (reply.status != 200 && reply.status != 201) refused(session, reply);
    return {parse_body(session, reply), reply.status == 200};
}

// ---------------------------------------------------------------------------------------------------
// The commands

int submit(int argc, char** argv) {
    JobCommandLine command("submit", "DATASET [fit options] [--watch]",
                           "Uploads DATASET to the server (a .zip of a Bonn UBO2003 folder or of a manifest, or a UBO2014 .btf file,\n"
                           "as btf-fit reads them; a folder is packed into a .zip first) unless the server has the same bytes already, creates a fit job\n"
                           "with the fit options, and prints the job's id on stdout. Progress goes to stderr.");
    bool watch = false;
    command.line.positionals("DATASET", command.common.positional, "A .zip, a .btf or a folder");
    command.line.flag("--watch", watch, "Then follow the job as btf-client watch does, and exit as it does");
    const FitOptionFlags fit_flags(command.line, "fit options (btf-fit's; the server's defaults are the library's)");
    if (!command.parse(argc, argv)) return kExitOk;
    const std::vector<std::string>& positional = command.common.positional;
    if (positional.empty()) throw UsageError("which dataset? give a .zip, a .btf or a folder");
    if (positional.size() > 1) throw UsageError("unexpected argument \"" + positional[1] + "\"");
    const json options = fit_flags.values();
    const std::string& dataset = positional[0];

    Session session = connect(command);
    const UploadedDataset uploaded = upload_dataset(session, dataset);
    const std::string dataset_id = text(uploaded.dataset, "id");
    const std::string summary = text(uploaded.dataset, "summary");
    std::fprintf(stderr, "dataset  %s%s\n", summary.starts_with(dataset_id) ? summary.c_str() : (dataset_id + ": " + summary).c_str(),
                 uploaded.known ? " (on the server already)" : "");
    const HttpReply created = session.connection.post_json("/v1/jobs", json{{"dataset", dataset_id}, {"options", options}}.dump());
    if (created.status != 201) refused(session, created);
    const std::string id = text(parse_body(session, created), "id");
    std::printf("%s\n", id.c_str());
    std::fflush(stdout);
    return watch ? watch_job(session, id) : kExitOk;
}

int status(int argc, char** argv) {
    JobCommandLine command("status", "ID [--json]",
                           "Shows a job: its state, options (those not at their defaults), progress while it runs, and its result\n"
                           "(the model's size and SHA-256, the RMS per level) or its error.");
    bool as_json = false;
    command.line.positionals("ID", command.common.positional, kJobIdHelp);
    command.line.flag("--json", as_json, "The job as the server gives it (GET /v1/jobs/ID)");
    if (!command.parse(argc, argv)) return kExitOk;
    const std::string id = job_id(command.common.positional);
    Session session = connect(command);
    const json job = get_job(session, id);
    if (as_json) std::printf("%s\n", job.dump(2).c_str());
    else print_job(job);
    return kExitOk;
}

int watch(int argc, char** argv) {
    JobCommandLine command("watch", "ID [--poll]",
                           "Shows the job's progress (a bar on a terminal, a line per level and per tenth elsewhere) until it ends,\n"
                           "from the server's event stream (GET /v1/jobs/ID/events), else by polling. Exits 0 when the job\n"
                           "succeeded, 1 when it failed (saying why) or was cancelled.");
    bool poll = false;
    command.line.positionals("ID", command.common.positional, kJobIdHelp);
    command.line.flag("--poll", poll,
                      "Poll GET /v1/jobs/ID twice a second instead of following the event stream (for proxies that hold streams back)");
    if (!command.parse(argc, argv)) return kExitOk;
    const std::string id = job_id(command.common.positional);
    Session session = connect(command);
    return watch_job(session, id, poll);
}

int cancel(int argc, char** argv) {
    JobCommandLine command("cancel", "ID",
                           "Cancels a job: a queued one at once, a running one at the fit's next round (its checkpoint is kept on\n"
                           "the server). A job that already succeeded or failed cannot be cancelled.");
    command.line.positionals("ID", command.common.positional, kJobIdHelp);
    if (!command.parse(argc, argv)) return kExitOk;
    const std::string id = job_id(command.common.positional);
    Session session = connect(command);
    const HttpReply reply = session.connection.post_json(job_path(id) + ":cancel", "");
    if (reply.status == 202)
        std::fprintf(stderr, "job %s is asked to stop: it ends cancelled at the fit's next round (btf-client watch %s follows it)\n", id.c_str(),
                    id.c_str());
    else if (reply.status == 200)
        std::fprintf(stderr, "job %s is cancelled\n", id.c_str());
    else
        refused(session, reply);
    return kExitOk;
}

int delete_job(int argc, char** argv) {
    JobCommandLine command("delete", "ID",
                           "Deletes a job and its files on the server (checkpoint, model, report): it is no longer listed. A\n"
                           "running job is cancelled first. Its dataset stays.");
    command.line.positionals("ID", command.common.positional, kJobIdHelp);
    if (!command.parse(argc, argv)) return kExitOk;
    const std::string id = job_id(command.common.positional);
    Session session = connect(command);
    const HttpReply reply = session.connection.del(job_path(id));
    if (reply.status != 204) refused(session, reply);
    std::fprintf(stderr, "job %s is deleted\n", id.c_str());
    return kExitOk;
}

// Every item of a paged list (GET path, the items under `key`), following next_page_token.
json every_page(Session& session, const std::string& path, const std::string& key) {
    json items = json::array();
    std::string token;
    do {
        const HttpReply reply =
            session.connection.get(path + "?page_size=1000" + (token.empty() ? std::string() : "&page_token=" + query_value(token)));
        if (reply.status != 200) refused(session, reply);
        const json page = parse_body(session, reply);
        for (const json& item : page.value(key, json::array())) items.push_back(item);
        token = page.value("next_page_token", std::string());
    } while (!token.empty());
    return items;
}

int list(int argc, char** argv) {
    JobCommandLine command("list", "[--json]",
                           "Lists every job on the server, oldest first: id, state, progress, when it was created, its dataset.");
    bool as_json = false;
    command.line.flag("--json", as_json, "The list as the server gives it (GET /v1/jobs, every page: {\"jobs\": [...]})");
    if (!command.parse(argc, argv)) return kExitOk;
    Session session = connect(command);
    const json jobs = every_page(session, "/v1/jobs", "jobs");
    if (as_json) {
        std::printf("%s\n", json{{"jobs", jobs}}.dump(2).c_str());
        return kExitOk;
    }
    if (jobs.empty()) {
        std::printf("no jobs\n");
        return kExitOk;
    }
    // Datasets by name as uploaded (their ids are SHA-256s); the id's start where there is none.
    std::map<std::string, std::string> dataset_names;
    for (const json& d : every_page(session, "/v1/datasets", "datasets")) dataset_names[text(d, "id")] = text(d, "name");
    auto dataset_of = [&](const json& job) {
        const std::string id = text(job, "dataset");
        const auto it = dataset_names.find(id);
        return it != dataset_names.end() && !it->second.empty() && it->second != id ? it->second + " (" + id.substr(0, 8) + ")"
                                                                                      : id.substr(0, 16);
    };
    std::printf("%-32s  %-9s  %8s  %-20s  %s\n", "ID", "STATE", "PROGRESS", "CREATED", "DATASET");
    for (const json& job : jobs) {
        const JobView v = view_of(job);
        const std::optional<JobState> state = state_of(job);
        const std::string progress = state == JobState::running && v.done ? percent_text(*v.done)
                                     : state == JobState::succeeded        ? "100%"
                                                                           : "-";
        std::printf("%-32s  %-9s  %8s  %-20s  %s\n", text(job, "id").c_str(), text(job, "state").c_str(), progress.c_str(),
                    text(job, "created_at").c_str(), dataset_of(job).c_str());
    }
    return kExitOk;
}

// The download of a model into FILE.part: what is there already is kept and the rest asked for with
// Range; the part becomes FILE only when its SHA-256 is the server's.
int download(int argc, char** argv) {
    JobCommandLine command("download", "ID -o FILE",
                           "Downloads the model of a succeeded job into FILE.part, continuing a part left by an interrupted\n"
                           "download (HTTP Range), checks its SHA-256 against the job's result, and only then renames it to FILE.\n"
                           "A part whose bytes turn out wrong is removed, and FILE is left as it was.");
    std::string output;
    command.line.positionals("ID", command.common.positional, kJobIdHelp);
    command.line.text("-o,--output", output, "FILE", "Where the model goes (required)");
    if (!command.parse(argc, argv)) return kExitOk;
    const std::string job_id = btf::client::job_id(command.common.positional);
    if (output.empty()) throw UsageError("where to? give -o FILE");
    const fs::path file = output, part = output + ".part";

    Session session = connect(command);
    json job = get_job(session, job_id);
    if (state_of(job) != JobState::succeeded) {
        // The server says why there is no model (or, where the job succeeded just now, sends it). No
        // Range here: cpp-httplib cuts error bodies to the range too.
        const HttpReply reply = session.connection.get(job_path(job_id) + "/model");
        if (reply.status != 200 && reply.status != 206) refused(session, reply);
        job = get_job(session, job_id);
    }
    std::string expected_sha;
    std::optional<uint64_t> expected_bytes;
    if (job.contains("result") && job["result"].is_object() && job["result"].contains("model")) {
        expected_sha = text(job["result"]["model"], "sha256");
        expected_bytes = job["result"]["model"].value("bytes", uint64_t{0});
    }

    std::error_code ec;
    uint64_t have = fs::exists(part, ec) ? uint64_t(fs::file_size(part, ec)) : 0;
    if (ec) throw Failure("cannot read " + part.string() + ": " + ec.message());
    if (expected_bytes && have > *expected_bytes) {
        std::fprintf(stderr, "%s is longer than the model (%s): starting over\n", part.c_str(), format_bytes(*expected_bytes).c_str());
        fs::resize_file(part, 0);
        have = 0;
    }
    const bool resumed = have > 0;
    std::string etag;
    if (!expected_bytes || have < *expected_bytes) {
        const std::unique_ptr<std::FILE, int (*)(std::FILE*)> out(std::fopen(part.c_str(), "ab"), std::fclose);
        if (!out) throw Failure("cannot write " + part.string() + ": " + std::strerror(errno));
        HttpHeaders headers;
        if (have > 0) headers.emplace_back("Range", "bytes=" + std::to_string(have) + "-");
        ProgressLine line;
        std::string problem;
        uint64_t written = have, total = expected_bytes.value_or(0);
        const HttpReply reply = session.connection.get_streamed(
            job_path(job_id) + "/model", headers,
            [&](int status, const HttpHeaders& h) {
                const HttpReply head{status, h, {}};
                etag = head.header("ETag").value_or("");
                if (status == 206) {
                    const std::string range = head.header("Content-Range").value_or("");
                    if (!range.starts_with("bytes " + std::to_string(have) + "-"))
                        problem = "the server sent the range \"" + range + "\" where bytes " + std::to_string(have) + "- were asked for";
                    else
                        std::fprintf(stderr, "resuming %s at %s\n", part.c_str(), format_bytes(have).c_str());
                    return true;
                }
                if (status == 200) {
                    if (have > 0) std::fprintf(stderr, "the server sent the whole model: %s starts over\n", part.c_str());
                    if (::ftruncate(fileno(out.get()), 0) != 0) problem = "cannot truncate " + part.string() + ": " + std::strerror(errno);
                    written = 0;
                    return true;
                }
                return false;  // a refusal: its body is the message
            },
            [&](std::string_view data) {
                if (!problem.empty()) return false;
                if (std::fwrite(data.data(), 1, data.size(), out.get()) != data.size()) {
                    problem = "cannot write " + part.string() + ": " + std::strerror(errno);
                    return false;
                }
                written += data.size();
                line.show(total ? std::optional<double>(double(written) / double(total)) : std::nullopt, "download",
                          format_bytes(written) + (total ? " of " + format_bytes(total) : ""));
                return true;
            });
        line.end();
        if (!problem.empty()) throw Failure(problem);
        // cpp-httplib cuts an error body to the Range asked for too: ask again without it for the whole message.
        if (reply.status != 200 && reply.status != 206) refused(session, have > 0 ? session.connection.get(job_path(job_id) + "/model") : reply);
        if (std::fflush(out.get()) != 0 || ::fsync(fileno(out.get())) != 0)
            throw Failure("cannot write " + part.string() + ": " + std::strerror(errno));
    }

    // The bytes are the model only if their SHA-256 is the one the job's result (and the ETag) names.
    if (etag.size() >= 2 && etag.front() == '"' && etag.back() == '"') etag = etag.substr(1, etag.size() - 2);
    if (expected_sha.empty()) expected_sha = etag;
    if (expected_sha.empty()) throw Failure("the server named no SHA-256 for the model of job " + job_id + ": it cannot be checked");
    if (!etag.empty() && etag != expected_sha)
        throw Failure("the server's ETag (" + etag + ") is not the SHA-256 in job " + job_id + "'s result (" + expected_sha + ")");
    const FileDigest got = sha256_file(part);
    if (got.hex != expected_sha) {
        fs::remove(part, ec);
        throw Failure("the downloaded model's SHA-256 is " + got.hex + ", not the server's " + expected_sha +
                      (resumed ? ": the part kept from an earlier download was not this model's beginning" : "") + "; " + part.string() +
                      " is removed and " + file.string() + " left as it was: run the command again");
    }
    fs::rename(part, file, ec);
    if (ec) throw Failure("cannot rename " + part.string() + " to " + file.string() + ": " + ec.message());
    sync_folder(fs::absolute(file).parent_path());  // the rename is durable once the folder is
    std::fprintf(stderr, "%s: %s, sha256 %s (checked)\n", file.c_str(), format_bytes(uint64_t(fs::file_size(file))).c_str(), got.hex.c_str());
    return kExitOk;
}

// Every job command by its name.
const std::map<std::string_view, int (*)(int, char**)>& job_commands() {
    static const std::map<std::string_view, int (*)(int, char**)> commands = {
        {"submit", submit}, {"status", status}, {"watch", watch}, {"cancel", cancel}, {"delete", delete_job}, {"list", list}, {"download", download}};
    return commands;
}

}  // namespace

bool is_job_command(std::string_view command) { return job_commands().contains(command); }

int run_job_command(std::string_view command, int argc, char** argv) {
    // A server that refuses an upload closes the connection while the body is still going out: that
    // must be a write error to report, not SIGPIPE ending the program without a word.
    std::signal(SIGPIPE, SIG_IGN);
    const auto it = job_commands().find(command);
    // Failure, ConnectionError, files that cannot be read or written: exit 1; a bad command line: 2.
    return run_main("btf-client", [&]() -> int {
        if (it == job_commands().end()) throw UsageError(std::string(command) + " is not a job command");
        return it->second(argc, argv);
    }, "btf-client " + std::string(command));
}

}  // namespace btf::client
