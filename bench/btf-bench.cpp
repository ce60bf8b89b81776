// btf-bench: the benchmark and accuracy study's driver. Runs a named matrix of fits (bench/matrices/
// NAME.json) on named datasets through the library's run_fit (what btf-fit and the server run),
// with the factorisation baselines at equal size (baselines.h), and writes
//
//   OUT/results.json   every row with its settings, per-level numbers and convergence curves, and
//                      the run's device, commit, date and host
//   OUT/results.csv    one line per row (a fit or a baseline)
//   OUT/levels.csv     one line per fitted level of every fit
//
// after every row (a run that is stopped keeps what it finished; --resume goes on from there), then
// runs bench/plot_results.py, which draws OUT/plots/*.png and writes the report (RESULTS.md).
//
//   btf-bench --matrix smoke|default|FILE.json --out DIR [--markdown FILE] [--data-cache DIR] [--resume]
//             [--only GROUP,...] [--budget-minutes M] [--list] [--no-report] [--device D]
//
// Held-out pairs: a fraction `holdout` of the direction pairs (split_holdout with the matrix's seed)
// gets weight 0 in FitOptions::weights, so that the fit never sees them; every method is then scored
// on exactly those pairs (the SRBF model by evaluating it, in double on the CPU, at every level).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <sys/resource.h>
#include <unistd.h>
#include <vector>

#include <nlohmann/json.hpp>

#include "baselines.h"
#include "data/dataset.h"
#include "datasets.h"
#include "base/durable_file.h"
#include "base/error.h"
#include "base/resources.h"
#include "command_line/command_line.h"
#include "data/level_store.h"
#include "data/scene_weights.h"
#include "fit/fit_settings.h"
#include "fit/fitter.h"
#include "fit/sample_subset.h"
#include "model/model_file.h"
#include "model/srbf_model.h"
#include "report/rendered_error.h"
#include "run/fit_run.h"
#include "vk/vulkan.h"

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string env_or(const char* name, const std::string& fallback) {
    const char* v = std::getenv(name);
    return v && *v ? std::string(v) : fallback;
}

std::string run_capture(const std::string& command) {
    std::string out;
    FILE* pipe = popen(command.c_str(), "r");
    if (!pipe) return out;
    char buffer[512];
    std::size_t n;
    while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) out.append(buffer, n);
    pclose(pipe);
    while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
    return out;
}

std::string commit_of(const fs::path& source) {
    const std::string q = "'" + source.string() + "'";
    std::string commit = run_capture("git -C " + q + " rev-parse --short=12 HEAD 2>/dev/null");
    if (commit.empty()) return BTF_BENCH_CONFIGURED_COMMIT;
    if (!run_capture("git -C " + q + " status --porcelain --untracked-files=no 2>/dev/null | head -1").empty()) commit += "-dirty";
    return commit;
}

std::string utc_now() {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return buf;
}

// Resets the peak resident memory (VmHWM, resources.h) to what is resident now (Linux: 5 written to
// clear_refs), so that each fit's peak is its own.
void reset_peak_rss() {
    std::ofstream out("/proc/self/clear_refs");
    out << "5";
}
double mib(std::size_t bytes) { return double(bytes) / double(1 << 20); }

// CPU time of the whole process (every thread: the host's L-BFGS and lavapipe's workers), which
// other work on a shared machine disturbs far less than wall time.
double cpu_seconds() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    auto s = [](const timeval& t) { return double(t.tv_sec) + 1e-6 * double(t.tv_usec); };
    return s(u.ru_utime) + s(u.ru_stime);
}

void write_atomically(const fs::path& file, const std::string& text) { btf::write_file_durably(file, text); }

std::string csv_field(const json& v) {
    std::string s;
    if (v.is_null()) return "";
    if (v.is_string()) s = v.get<std::string>();
    else if (v.is_number_float()) {
        const double d = v.get<double>();
        if (!std::isfinite(d)) return std::isnan(d) ? "nan" : (d > 0 ? "inf" : "-inf");
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.6g", d);
        s = buf;
    } else s = v.dump();
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
}

std::string csv(const std::vector<std::string>& columns, const std::vector<json>& rows) {
    std::string out;
    for (std::size_t i = 0; i < columns.size(); ++i) out += (i ? "," : "") + columns[i];
    out += "\n";
    for (const json& r : rows) {
        for (std::size_t i = 0; i < columns.size(); ++i) {
            if (i) out += ",";
            const auto it = r.find(columns[i]);
            if (it != r.end()) out += csv_field(*it);
        }
        out += "\n";
    }
    return out;
}

const std::vector<std::string> kRowColumns = {
    "matrix", "group", "dataset", "dataset_kind", "method", "variant", "lobes", "modes", "reparam", "rank", "level", "width",
    "height", "pairs", "training_pairs", "holdout_pairs", "rms", "holdout_rms", "data_rms", "holdout_data_rms", "model_rms", "seconds", "cpu_seconds",
    "seconds_finest", "render_centre_rms", "render_texels_rms", "render_parameters_rms", "render_levels_texels_rms",
    "render_levels_parameters_rms", "render_one_frame_rms", "render_levels_one_frame_rms", "render_worst_block_texels", "render_worst_block_parameters", "render_wrap_texels",
    "render_wrap_parameters", "model_bytes", "level_bytes", "bytes_per_texel", "peak_rss_mib", "rss_growth_mib", "store_bytes", "nonfinite",
    "pruned_lobes", "angle_warmup_chosen", "halfway_texels", "error", "device", "commit", "date", "settings"};
const std::vector<std::string> kLevelColumns = {"matrix", "group", "dataset", "method", "variant", "lobes", "modes", "reparam",
                                                "level", "width", "height", "rms", "holdout_rms", "seconds", "mean_iterations",
                                                "evaluations", "halfway_texels"};

// ---- the matrix ----

struct PlannedRow {
    std::string key, group, dataset, variant;
    json settings;      // fit option keys (fit_settings.h), holdout included
    bool baselines = false;
    bool cpu_check = false;  // the model's training RMS recomputed on the CPU (model_rms) and the data's RMS
};

json merged(json base, const json& over) {
    for (auto it = over.begin(); it != over.end(); ++it) base[it.key()] = it.value();
    return base;
}

std::vector<PlannedRow> plan(const json& matrix, const std::set<std::string>& only) {
    std::vector<PlannedRow> rows;
    const json defaults = matrix.value("defaults", json::object());
    for (const json& group : matrix.at("groups")) {
        const std::string name = group.at("name").get<std::string>();
        if (!only.empty() && !only.count(name)) continue;
        const json options = merged(defaults, group.value("options", json::object()));
        // The grid's cartesian product, keys in the file's (sorted) order.
        std::vector<json> points{json::object()};
        const json grid = group.value("grid", json::object());
        for (auto it = grid.begin(); it != grid.end(); ++it) {
            const std::string key = it.key();
            const json& values = it.value();
            btf::require(values.is_array() && !values.empty(), "group ", name, ": grid.", key, " must be a non-empty list");
            std::vector<json> next;
            for (const json& p : points)
                for (const json& v : values) {
                    json q = p;
                    q[key] = v;
                    next.push_back(q);
                }
            points = std::move(next);
        }
        // "exclude": grid points to leave out (a point matching every key of an entry), e.g. what
        // another group runs already.
        const json exclude = group.value("exclude", json::array());
        std::erase_if(points, [&](const json& p) {
            for (const json& e : exclude) {
                bool all = true;
                for (auto it = e.begin(); it != e.end(); ++it) all = all && p.contains(it.key()) && p.at(it.key()) == it.value();
                if (all) return true;
            }
            return false;
        });
        const json variants = group.value("variants", json::array({json{{"name", "default"}}}));
        for (const json& dataset : group.at("datasets"))
            for (const json& p : points)
                for (const json& v : variants) {
                    PlannedRow r;
                    r.group = name;
                    r.dataset = dataset.get<std::string>();
                    r.variant = v.at("name").get<std::string>();
                    r.settings = merged(merged(options, p), v.value("options", json::object()));
                    r.baselines = group.value("baselines", false);
                    r.cpu_check = group.value("cpu_check", r.baselines);
                    r.key = r.group + "|" + r.dataset + "|" + r.variant + "|" + r.settings.dump();
                    btf::require(matrix.at("datasets").contains(r.dataset), "group ", name, ": unknown dataset '", r.dataset, "'");
                    rows.push_back(std::move(r));
                }
    }
    return rows;
}

// ---- measuring a model on the CPU ----

// sqrt(mean over texels, the listed samples and channels of (model - data)^2) at one store level, the
// model evaluated in double (srbf_predict, the shaders' reference); params row-major over the level.
// Also the RMS of the data itself there (`data_rms`), the scale the error compares with.
struct ModelRms {
    double rms = 0, data_rms = 0;
};
ModelRms model_rms(const btf::LevelStore& store, std::size_t level, const btf::ModelShape& shape, std::span<const double> params,
                   std::span<const uint32_t> samples) {
    if (samples.empty()) return {};
    const btf::LevelSize size = store.level_size(level);
    const std::size_t N = size.texel_count(), P = shape.param_count(), V = store.values_per_texel();
    const auto lights = store.sample_lights(), views = store.sample_views();
    double sse = 0, ss = 0;
#pragma omp parallel reduction(+ : sse, ss)
    {
        std::vector<float> data(V);
#pragma omp for schedule(dynamic, 8)
        for (std::size_t t = 0; t < N; ++t) {
            store.read_texel(level, uint32_t(t % size.width), uint32_t(t / size.width), data);
            for (uint32_t s : samples) {
                const auto p = btf::srbf_predict<double>(shape, params.data() + t * P, lights[s], views[s]);
                for (std::size_t c = 0; c < 3; ++c) {
                    const double d = double(data[std::size_t{s} * 3 + c]), e = p[c] - d;
                    sse += e * e;
                    ss += d * d;
                }
            }
        }
    }
    const double n = double(N * samples.size() * 3);
    return {std::sqrt(sse / n), std::sqrt(ss / n)};
}

btf::bench::LevelData level_data(const btf::LevelStore& store, std::size_t level) {
    btf::bench::LevelData d;
    const btf::LevelSize size = store.level_size(level);
    d.texels = size.texel_count();
    d.samples = store.sample_count();
    d.values.resize(d.texels * store.values_per_texel());
    for (std::size_t t = 0; t < d.texels; ++t)
        store.read_texel(level, uint32_t(t % size.width), uint32_t(t / size.width),
                         std::span(d.values).subspan(t * store.values_per_texel(), store.values_per_texel()));
    d.lights.assign(store.sample_lights().begin(), store.sample_lights().end());
    d.views.assign(store.sample_views().begin(), store.sample_views().end());
    return d;
}

// ---- the run ----

struct Args {
    std::string matrix = "smoke";
    fs::path out, markdown, plots, data_cache;
    fs::path shared_data = env_or("BTF_SHARED_DATA", BTF_SHARED_DATA_DEFAULT);
    fs::path shared_tools = env_or("BTF_SHARED_TOOLS", BTF_SHARED_TOOLS_DEFAULT);
    std::string python = env_or("BTF_PYTHON", "/usr/bin/python3");
    fs::path plot_script = env_or("BTF_BENCH_PLOT_SCRIPT", BTF_BENCH_PLOT_SCRIPT);
    std::string device;
    std::set<std::string> only;
    double budget_minutes = 0;
    bool resume = false, list = false, report = true, no_run = false;
    std::string not_run_reason = "the run's time budget was spent";
};

// Returns nullopt when --help or --version was answered.
std::optional<Args> parse_args(int argc, char** argv) {
    Args a;
    btf::CommandLine line("btf-bench", "--matrix NAME|FILE.json --out DIR [options]",
                          "Runs a benchmark matrix (bench/matrices/NAME.json) and writes DIR/results.{json,csv}, DIR/levels.csv,\n"
                          "DIR/plots/*.png and the report DIR/RESULTS.md (bench/plot_results.py).");
    std::string out, markdown, plots, data_cache, shared_data = a.shared_data, shared_tools = a.shared_tools, only;
    line.text("--matrix", a.matrix, "NAME|FILE", "The matrix: a name under bench/matrices or a JSON file (default smoke)");
    line.text("--out", out, "DIR", "Where the results go (required but with --list)");
    line.text("--markdown", markdown, "FILE", "Where the report goes (default DIR/RESULTS.md)");
    line.text("--plots", plots, "DIR2", "Where the plots go (default DIR/plots)");
    line.text("--data-cache", data_cache, "DIR", "Prepared datasets and level stores ($BTF_BENCH_DATA, default DIR/data)");
    line.text("--shared-data", shared_data, "DIR", "The shared real data ($BTF_SHARED_DATA, default ../shared/data)");
    line.text("--shared-tools", shared_tools, "DIR", "The shared decoder's folder ($BTF_SHARED_TOOLS, default ../shared/tools)");
    line.text("--only", only, "G1,G2", "Run only these groups of the matrix");
    line.number("--budget-minutes", a.budget_minutes, "M", 0.0, 1e6, "Start no row after M minutes (what was not run is recorded)");
    line.flag("--resume", a.resume, "Keep DIR/results.json's rows and run only the missing ones");
    line.flag("--no-run", a.no_run, "Run nothing: record the missing rows as not run (with --resume: finish a report)");
    line.text("--not-run-reason", a.not_run_reason, "TEXT", "Why rows were not run (default: the time budget was spent)");
    line.flag("--list", a.list, "Print the rows and exit");
    bool no_report = false;
    line.flag("--no-report", no_report, "Skip plot_results.py");
    line.text("--device", a.device, "D", "Vulkan device (as btf-fit's --device)");
    if (!line.parse(argc, argv)) return std::nullopt;
    if (!a.list && out.empty()) throw btf::UsageError("--out DIR is required");
    a.report = !no_report;
    std::stringstream groups(only);
    for (std::string g; std::getline(groups, g, ',');) a.only.insert(g);
    a.out = out;
    a.shared_data = shared_data;
    a.shared_tools = shared_tools;
    a.markdown = markdown.empty() ? a.out / "RESULTS.md" : fs::path(markdown);
    a.plots = plots.empty() ? a.out / "plots" : fs::path(plots);
    a.data_cache = data_cache.empty() ? fs::path(env_or("BTF_BENCH_DATA", (a.out / "data").string())) : fs::path(data_cache);
    return a;
}

json load_matrix(const std::string& name) {
    fs::path file = name;
    if (!fs::exists(file)) file = fs::path(env_or("BTF_BENCH_MATRICES", BTF_BENCH_MATRIX_DIR)) / (name + ".json");
    std::ifstream in(file);
    btf::require(bool(in), "no matrix '", name, "' (neither a file nor ", file.string(), ")");
    json m = json::parse(in, nullptr, true, /*ignore_comments=*/true);
    m["file"] = file.string();
    if (!m.contains("name")) m["name"] = file.stem().string();
    return m;
}

class Runner {
public:
    Runner(Args args, json matrix) : args_(std::move(args)), matrix_(std::move(matrix)) {}

    int run() {
        const auto rows = plan(matrix_, args_.only);
        if (args_.list) {
            for (const auto& r : rows) std::printf("%s | %s | %s | %s\n", r.group.c_str(), r.dataset.c_str(), r.variant.c_str(), r.settings.dump().c_str());
            std::printf("%zu rows\n", rows.size());
            return 0;
        }
        fs::create_directories(args_.out);
        sources_.cache = args_.data_cache;
        sources_.shared_data = args_.shared_data;
        sources_.decoder = args_.shared_tools / "ubo2003_pca_decode.py";
        sources_.python = args_.python;
        btf::vk::ContextOptions co;
        co.device = args_.device;
        ctx_.emplace(co);
        header_ = {{"matrix", matrix_.at("name")}, {"matrix_file", matrix_.at("file")}, {"description", matrix_.value("description", "")},
                   {"device", ctx_->describe()}, {"commit", commit_of(BTF_SOURCE_DIR)}, {"date", utc_now()},
                   {"host", run_capture("hostname")}, {"cpu", btf::cpu_model()}, {"cores", sysconf(_SC_NPROCESSORS_ONLN)},
                   {"holdout_seed", matrix_.value("holdout_seed", 1)}, {"neighbours", btf::bench::kNeighbours},
                   {"groups", matrix_.at("groups")}, {"notes", matrix_.value("notes", json::array())}};
        double previous_wall = 0;
        if (args_.resume && fs::exists(args_.out / "results.json")) {
            std::ifstream in(args_.out / "results.json");
            const json old = json::parse(in);
            for (const json& r : old.at("rows")) results_.push_back(r);
            for (const json& d : old.value("datasets", json::array())) datasets_json_[d.at("name").get<std::string>()] = d;
            previous_wall = old.value("wall_seconds", 0.0);
            std::fprintf(stderr, "btf-bench: resuming with %zu rows of %s\n", results_.size(), (args_.out / "results.json").c_str());
        }
        std::set<std::string> done;
        for (const json& r : results_)
            if (r.contains("key")) done.insert(r.at("key").get<std::string>());
        const auto t0 = Clock::now();
        std::size_t index = 0;
        for (const PlannedRow& r : rows) {
            ++index;
            if (done.count(r.key)) continue;
            if (args_.no_run || (args_.budget_minutes > 0 && since(t0) > 60 * args_.budget_minutes)) {
                not_run_.push_back({{"key", r.key}, {"group", r.group}, {"dataset", r.dataset}, {"variant", r.variant},
                                    {"settings", r.settings}, {"reason", args_.not_run_reason}});
                continue;
            }
            std::fprintf(stderr, "[%zu/%zu] %s | %s | %s | %s\n", index, rows.size(), r.group.c_str(), r.dataset.c_str(), r.variant.c_str(),
                         r.settings.dump().c_str());
            run_row(r);
            wall_ = previous_wall + since(t0);
            save(false);
        }
        wall_ = previous_wall + since(t0);
        save(true);
        std::fprintf(stderr, "btf-bench: %zu rows, %.1f s this run (%.1f s in all), results in %s\n", results_.size(), since(t0), wall_,
                     args_.out.c_str());
        int rc = 0;
        if (ctx_->validation_error_count() > 0) {
            std::fprintf(stderr, "btf-bench: %zu Vulkan validation errors\n", ctx_->validation_error_count());
            rc = 1;
        }
        if (args_.report) {
            const std::string cmd = "'" + args_.python + "' '" + args_.plot_script.string() + "' '" + (args_.out / "results.json").string() +
                                    "' --markdown '" + args_.markdown.string() + "' --plots '" + args_.plots.string() + "'";
            std::fprintf(stderr, "btf-bench: %s\n", cmd.c_str());
            if (std::system(cmd.c_str()) != 0) {
                std::fprintf(stderr, "btf-bench: the report failed\n");
                rc = 1;
            }
        }
        return rc;
    }

private:
    struct Prepared {
        btf::bench::PreparedDataset dataset;
        std::optional<btf::LevelStore> store;
        std::vector<uint32_t> view_of;  // per store sample: its view's index (pca-view)
    };

    Prepared& prepared(const std::string& name, const btf::StoreOptions& so) {
        const std::string key = btf::cat(name, "|", btf::precision_name(so.precision), "|", so.tile_size);
        auto it = prepared_.find(key);
        if (it != prepared_.end()) return it->second;
        Prepared p;
        p.dataset = btf::bench::prepare_dataset(name, matrix_.at("datasets").at(name), sources_);
        json dj = {{"name", name}, {"spec", p.dataset.spec}, {"kind", p.dataset.kind}, {"description", p.dataset.description}};
        if (!p.dataset.unavailable.empty()) dj["unavailable"] = p.dataset.unavailable;
        if (p.dataset.unavailable.empty()) {
            const auto t0 = Clock::now();
            bool reused = false;
            const btf::Dataset ds = btf::Dataset::open(p.dataset.path);
            p.store.emplace(btf::LevelStore::open_or_build(ds, sources_.cache / "stores", so, {}, &reused));
            const double build = since(t0);
            std::vector<btf::Vec3> views;
            for (std::size_t s = 0; s < ds.sample_count(); ++s) {
                const btf::Vec3 v = ds.view_of(s);
                std::size_t k = 0;
                while (k < views.size() && glm::length(views[k] - v) > 1e-6) ++k;
                if (k == views.size()) views.push_back(v);
                p.view_of.push_back(uint32_t(k));
            }
            const btf::LevelSize l0 = p.store->level_size(0);
            dj.update({{"width", l0.width}, {"height", l0.height}, {"pairs", p.store->sample_count()}, {"lights", ds.lights().size()},
                       {"views", ds.views().size()}, {"levels", p.store->level_count()}, {"store_bytes", p.store->total_bytes()},
                       {"store_precision", btf::precision_name(so.precision)},
                       {"data_bytes_fp32", l0.texel_count() * p.store->values_per_texel() * 4}});
            if (p.dataset.prepare_seconds > 0) dj["prepare_seconds"] = p.dataset.prepare_seconds;
            if (!reused) dj["store_build_seconds"] = build;
        }
        if (!datasets_json_.count(name) || !datasets_json_[name].contains("width")) datasets_json_[name] = dj;
        return prepared_.emplace(key, std::move(p)).first->second;
    }

    json base_row(const PlannedRow& r, const Prepared& p) const {
        json row = {{"matrix", header_.at("matrix")}, {"device", header_.at("device")}, {"commit", header_.at("commit")}};
        row.update({{"key", r.key}, {"group", r.group}, {"dataset", r.dataset}, {"dataset_kind", p.dataset.kind}, {"variant", r.variant},
                    {"settings", r.settings}, {"error", ""}});
        row["date"] = utc_now();
        return row;
    }

    void run_row(const PlannedRow& r) {
        btf::FitSettings fs;
        Prepared* p = nullptr;
        json row;
        try {
            fs = btf::fit_settings_from_json(r.settings);
            p = &prepared(r.dataset, fs.store);
            row = base_row(r, *p);
            if (!p->dataset.unavailable.empty()) {
                not_run_.push_back({{"key", r.key}, {"group", r.group}, {"dataset", r.dataset}, {"variant", r.variant},
                                    {"settings", r.settings}, {"reason", p->dataset.unavailable}});
                std::fprintf(stderr, "  skipped: %s\n", p->dataset.unavailable.c_str());
                return;
            }
            fit_row(r, fs, *p, row);
        } catch (const std::exception& e) {
            if (row.is_null()) row = {{"key", r.key}, {"group", r.group}, {"dataset", r.dataset}, {"variant", r.variant}, {"settings", r.settings}};
            row["method"] = "srbf";
            row["error"] = e.what();
            results_.push_back(row);
            std::fprintf(stderr, "  error: %s\n", e.what());
        }
    }

    void fit_row(const PlannedRow& r, const btf::FitSettings& settings, Prepared& p, json& row) {
        const btf::LevelStore& store = *p.store;
        const btf::LevelSize l0 = store.level_size(0);
        btf::check_fit_levels(settings, l0.width, l0.height);
        btf::FitRun run;  // what btf-fit runs, with the validation samples held out through the weights
        run.settings = settings;
        const double holdout = settings.fit.holdout;
        run.settings.fit.holdout = 0;  // held out through the weights instead, so that every method sees the same pairs
        const std::vector<float> scene = btf::scene_weights(store.sample_lights(), store.sample_views(), settings.max_light_angle,
                                                            settings.max_view_angle);
        const uint64_t seed = matrix_.value("holdout_seed", uint64_t{1});
        const auto [training, held] = btf::split_holdout(store.sample_lights(), store.sample_views(), scene, holdout, seed);
        if (held.size() > 0 || !scene.empty()) {
            run.weights.assign(store.sample_count(), 0.0f);
            for (std::size_t k = 0; k < training.size(); ++k) run.weights[training.index[k]] = training.weights.empty() ? 1.0f : training.weights[k];
        }
        const btf::FitOptions fo = btf::fit_run_options(run, store);
        const btf::ModelShape fitted_shape = fo.shape;
        if (baseline_ && baseline_dataset_ != r.dataset) {  // another dataset's baseline data: not resident during this fit
            baseline_.reset();
            level_data_ = {};
            baseline_key_.clear();
        }
        warm_up(store, fo);
        reset_peak_rss();
        const double rss_before = mib(btf::resident_bytes());
        const double cpu0 = cpu_seconds();
        btf::FitResult result = btf::run_fit(*ctx_, store, run).result;
        const double cpu = cpu_seconds() - cpu0;
        const double rss = mib(btf::peak_resident_bytes());
        result.model.precision = settings.model_precision;
        const btf::ModelShape& shape = result.model.shape;  // after pruning
        // Per level: the fitter's numbers, and the held-out RMS of the model as written (after pruning).
        json levels = json::array();
        double seconds_finest = 0, holdout_finest = 0, rms_finest = 0, holdout_data_finest = 0;
        std::size_t nonfinite = 0, halfway_texels = 0;
        for (const btf::ModelLevel& ml : result.model.levels)
            for (float v : ml.planes) nonfinite += std::isfinite(v) ? 0u : 1u;
        for (const btf::LevelReport& lr : result.levels) {
            const std::size_t mi = lr.level - result.model.first_level;
            const btf::ModelLevel& ml = result.model.levels.at(mi);
            const std::vector<double> params = btf::planes_to_params(shape, ml.planes, std::size_t{ml.width} * ml.height);
            const ModelRms h = model_rms(store, lr.level, shape, params, held.index);
            const double hrms = h.rms;
            json terms = json::object();
            for (std::size_t k = 0; k < btf::kTerminationKinds; ++k)
                if (lr.terminations[k]) terms[std::string(btf::termination_name(btf::Termination(k)))] = lr.terminations[k];
            json curve = json::array();  // 4 significant digits: the shape of the convergence, not its last digits
            for (double v : lr.curve) curve.push_back(std::isfinite(v) && v != 0 ? std::stod(btf::cat(std::setprecision(4), v)) : v);
            levels.push_back({{"level", lr.level}, {"width", lr.width}, {"height", lr.height}, {"rms", lr.rms}, {"holdout_rms", hrms},
                              {"seconds", lr.seconds}, {"mean_iterations", lr.mean_iterations}, {"evaluations", lr.evaluations},
                              {"halfway_texels", lr.halfway_texels}, {"terminations", terms}, {"curve", curve}});
            halfway_texels += lr.halfway_texels;
            if (lr.level == fo.finest_level) seconds_finest = lr.seconds, holdout_finest = hrms, rms_finest = lr.rms, holdout_data_finest = h.data_rms;
        }
        const std::size_t finest = fo.finest_level;
        const btf::ModelLevel& top = result.model.levels.front();
        const std::size_t texels = std::size_t{top.width} * top.height;
        const std::size_t level_bytes = top.planes.size() * btf::bytes_per_value(settings.model_precision);
        row.update({{"method", "srbf"}, {"lobes", fitted_shape.lobes}, {"modes", fitted_shape.modes},
                    {"reparam", std::string(btf::reparam_name(fitted_shape.reparam))}, {"rank", nullptr}, {"level", finest},
                    {"width", top.width}, {"height", top.height}, {"pairs", store.sample_count()}, {"training_pairs", training.size()},
                    {"holdout_pairs", held.size()}, {"rms", rms_finest}, {"holdout_rms", holdout_finest},
                    {"holdout_data_rms", holdout_data_finest}, {"seconds", result.seconds}, {"cpu_seconds", cpu},
                    {"seconds_finest", seconds_finest}, {"model_bytes", btf::model_file_bytes(result.model)}, {"level_bytes", level_bytes},
                    {"bytes_per_texel", double(level_bytes) / double(texels)}, {"peak_rss_mib", rss},
                    {"rss_growth_mib", rss - rss_before}, {"store_bytes", store.total_bytes()},
                    {"nonfinite", nonfinite}, {"pruned_lobes", result.pruned_lobes.size()},
                    {"angle_warmup_chosen", result.chosen_angle_warmup >= 0 ? json(result.chosen_angle_warmup) : json()},
                    {"halfway_texels", halfway_texels}, {"levels", levels}});
        // The finest level as the viewer shows it (rendered_error.h): RMS between texels and levels with each
        // filtering path, the worst 2x2 block over the median, the blocks across the edge over the interior
        // (raw, and as the seam ratio: each relative to its own texels' centre error).
        btf::RenderedErrorOptions render_options;
        render_options.levels = 1;
        const btf::LevelRenderedError rendered = btf::rendered_error(store, result.model, render_options).front();
        row["render_centre_rms"] = rendered.centre_rms;
        row["render_recommended_filter"] = std::string(btf::model_filter_name(btf::recommended_filter({rendered})));
        // And one progressive frame of the texels filter (what a moving view shows; a still one converges to texels').
        row["render_one_frame_rms"] = rendered.one_frame_between_texels.rms;
        row["render_levels_one_frame_rms"] = rendered.one_frame_between_levels ? json(rendered.one_frame_between_levels->rms) : json();
        for (btf::ModelFilter f : btf::kModelFilters) {
            const std::string name(btf::model_filter_name(f));
            const btf::FilteredError& t = rendered.between_texels[std::size_t(f)];
            row["render_" + name + "_rms"] = t.rms;
            row["render_levels_" + name + "_rms"] = rendered.between_levels ? json((*rendered.between_levels)[std::size_t(f)].rms) : json();
            row["render_worst_block_" + name] = t.median_block > 0 ? json(t.worst_block / t.median_block) : json();
            row["render_wrap_" + name] = t.interior_rms > 0 && rendered.wrap_blocks > 0 ? json(t.wrap_rms / t.interior_rms) : json();
            row["render_seam_" + name] = t.seam > 0 ? json(t.seam) : json();
        }
        std::fprintf(stderr, "  level %zu: RMS %.5f, held-out %.5f; %.1f s (finest level %.1f s), %zu bytes/texel; rendered between "
                             "texels %.5f (texels filtered) / %.5f (parameters filtered)\n",
                     finest, rms_finest, holdout_finest, result.seconds, seconds_finest, level_bytes / texels,
                     rendered.between_texels[std::size_t(btf::ModelFilter::texels)].rms,
                     rendered.between_texels[std::size_t(btf::ModelFilter::parameters)].rms);
        if (r.baselines) {
            // The data, the SRBF model's RMS on the CPU (the same definition and data as the baselines'),
            // and the baselines at the model's size.
            auto& b = baselines(p, finest, training.index, held.index);
            const std::vector<double> params = btf::planes_to_params(shape, top.planes, texels);
            const ModelRms m = model_rms(store, finest, shape, params, training.index);
            row["model_rms"] = m.rms;
            row["data_rms"] = m.data_rms;
            results_.push_back(row);
            for (const btf::bench::BaselineResult& br :
                 {b.svd(btf::bench::svd_rank_for_bytes(texels, training.size(), level_bytes)),
                  b.pca_view(btf::bench::pca_view_rank_for_bytes(texels, b.training_pairs_per_view(), level_bytes))}) {
                json brow = row;
                brow.erase("levels");
                brow.erase("model_rms");
                brow.update({{"key", r.key + "|" + br.method}, {"method", br.method}, {"rank", br.rank}, {"rms", br.rms},
                             {"holdout_rms", br.holdout_rms}, {"seconds", br.seconds}, {"seconds_finest", br.seconds},
                             {"model_bytes", br.bytes}, {"level_bytes", br.bytes}, {"bytes_per_texel", double(br.bytes) / double(texels)},
                             {"cpu_seconds", nullptr}, {"peak_rss_mib", nullptr}, {"rss_growth_mib", nullptr}, {"nonfinite", 0}, {"pruned_lobes", nullptr},
                             {"angle_warmup_chosen", nullptr}, {"halfway_texels", nullptr}, {"of", r.key}});
                results_.push_back(brow);
                std::fprintf(stderr, "  %s rank %zu (%zu bytes vs %zu): RMS %.5f, held-out %.5f\n", br.method.c_str(), br.rank, br.bytes,
                             level_bytes, br.rms, br.holdout_rms);
            }
            const std::string ikey = btf::cat(r.dataset, "|interp|", finest, "|", holdout, "|", seed, "|", training.size());
            bool have = false;
            for (const json& x : results_) have = have || x.value("key", "") == ikey;
            if (!have) {
                const btf::bench::BaselineResult br = b.interp();
                json irow = base_row(r, p);
                irow.update({{"key", ikey}, {"method", "interp"}, {"variant", "measured"}, {"settings", json::object()}, {"level", finest},
                             {"width", top.width}, {"height", top.height}, {"pairs", store.sample_count()},
                             {"training_pairs", training.size()}, {"holdout_pairs", held.size()}, {"rms", br.rms},
                             {"holdout_rms", br.holdout_rms}, {"data_rms", b.data_rms()}, {"holdout_data_rms", row["holdout_data_rms"]},
                             {"seconds", br.seconds},
                             {"model_bytes", br.bytes}, {"level_bytes", br.bytes}, {"bytes_per_texel", double(br.bytes) / double(texels)},
                             {"nonfinite", 0}});
                results_.push_back(irow);
            }
        } else {
            if (r.cpu_check) {
                const std::vector<double> params = btf::planes_to_params(shape, top.planes, texels);
                const ModelRms m = model_rms(store, finest, shape, params, training.index);
                row["model_rms"] = m.rms;
                row["data_rms"] = m.data_rms;
            }
            results_.push_back(row);
        }
    }

    // The device compiles a kernel variant on its first use (seconds; docs/MEASUREMENTS.md): a one-texel
    // fit of the coarsest level with the same shape and kernels first, so that the timed fit finds
    // them in the driver's cache and times the fitting alone.
    void warm_up(const btf::LevelStore& store, const btf::FitOptions& fo) {
        const std::string key = btf::cat(fo.shape.describe(), "|", fo.variable_projection, "|", btf::precision_name(store.precision()),
                                         "|", fo.weights.empty(), "|", int(fo.layout));
        if (!warmed_.insert(key).second) return;
        btf::FitOptions w = fo;
        w.finest_level = uint32_t(store.level_count() - 1);
        w.coarsest_level = -1;
        w.iterations = 1;
        w.subsample_iterations = 0;
        w.em_iterations = 0;
        w.checkpoint.clear();
        w.resume = false;
        w.prune_rms = 0;
        (void)btf::fit_store(*ctx_, store, w);
    }

    btf::bench::Baselines& baselines(Prepared& p, std::size_t level, const std::vector<uint32_t>& training,
                                     const std::vector<uint32_t>& held) {
        uint64_t hash = 1469598103934665603ull;  // FNV-1a over the split
        for (uint32_t s : training) hash = (hash ^ s) * 1099511628211ull;
        for (uint32_t s : held) hash = (hash ^ (s + 0x80000000u)) * 1099511628211ull;
        const std::string key = btf::cat(p.dataset.name, "|", level, "|", hash);
        if (baseline_key_ != key) {
            baseline_.reset();
            level_data_ = level_data(*p.store, level);
            baseline_ = std::make_unique<btf::bench::Baselines>(level_data_, training, held, p.view_of);
            baseline_key_ = key;
            baseline_dataset_ = p.dataset.name;
        }
        return *baseline_;
    }

    void save(bool complete) {
        json datasets = json::array();
        for (const auto& [name, d] : datasets_json_) datasets.push_back(d);
        json out = header_;
        out.update({{"rows", results_}, {"not_run", not_run_}, {"datasets", datasets}, {"wall_seconds", wall_}, {"complete", complete}});
        write_atomically(args_.out / "results.json", out.dump());
        std::vector<json> flat, levels;
        for (json r : results_) {
            r["matrix"] = header_.at("matrix");
            if (r.contains("settings")) r["settings"] = r["settings"].dump();
            flat.push_back(r);
            for (const json& l : r.value("levels", json::array())) {
                json x = l;
                for (const char* k : {"matrix", "group", "dataset", "method", "variant", "lobes", "modes", "reparam"})
                    if (r.contains(k)) x[k] = r[k];
                levels.push_back(x);
            }
        }
        write_atomically(args_.out / "results.csv", csv(kRowColumns, flat));
        write_atomically(args_.out / "levels.csv", csv(kLevelColumns, levels));
    }

    Args args_;
    json matrix_, header_;
    btf::bench::DataSources sources_;
    std::optional<btf::vk::Context> ctx_;
    std::map<std::string, Prepared> prepared_;
    std::map<std::string, json> datasets_json_;
    std::vector<json> results_;
    json not_run_ = json::array();
    double wall_ = 0;
    std::string baseline_key_, baseline_dataset_;
    std::set<std::string> warmed_;
    btf::bench::LevelData level_data_;
    std::unique_ptr<btf::bench::Baselines> baseline_;
};

}  // namespace

int main(int argc, char** argv) {
    return btf::run_main("btf-bench", [&] {
        std::optional<Args> args = parse_args(argc, argv);
        if (!args) return 0;
        json matrix = load_matrix(args->matrix);
        return Runner(std::move(*args), std::move(matrix)).run();
    });
}
