// btf-shard: a fit split over many workers, level by level (docs/CLUSTER.md). Within a mipmap level
// the tiles are independent once the coarser levels are fitted, so each level is fitted by N shards
// (any machines sharing the work folder: Slurm array tasks, Kubernetes indexed jobs), merged, and the
// next finer level started from it; the finished model is btf-fit's, bit for bit, on the same device
// type and settings (FitOptions::shard, merge_shard_records).
//
//   btf-shard plan DATASET --work DIR --shards N [fit options]   the level store, plan.json
//   btf-shard run --work DIR --level L [--shard K]               one shard (K from the array index)
//   btf-shard merge --work DIR --level L                         the level whole, for the next one
//   btf-shard finish --work DIR -o MODEL                         the model and its report
//   btf-shard status --work DIR [--json]                         what is done
//
// The work folder: plan.json, store/ (the level store), checkpoint/ (the merged levels),
// shards/level_<L>/shard_<K>/ (each shard's records, resumed when a shard is run again) and
// shard_<K>.done beside them, merged_<L>.json per merged level. Every file is written atomically or
// append-only with checksums: a shard that dies is run again and overwrites nothing of another's.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_common.h"
#include "base/durable_file.h"
#include "base/error.h"
#include "base/parse.h"
#include "base/version.h"
#include "data/dataset.h"
#include "data/level_store.h"
#include "fit/fit_checkpoint.h"
#include "fit/fit_settings.h"
#include "fit/fitter.h"
#include "report/fit_report.h"
#include "run/fit_run.h"

namespace fs = std::filesystem;
using nlohmann::json;
using btf::cat;
using btf::UsageError;

namespace {

constexpr const char* kPlanFormat = "btf-shard-plan";
constexpr int kPlanVersion = 1;

// The work folder's layout.
struct Work {
    fs::path dir;
    fs::path plan() const { return dir / "plan.json"; }
    fs::path store() const { return dir / "store"; }
    fs::path checkpoint() const { return dir / "checkpoint"; }
    fs::path level_dir(uint32_t level) const { return dir / "shards" / cat("level_", level); }
    fs::path shard_dir(uint32_t level, uint32_t shard) const { return level_dir(level) / cat("shard_", shard); }
    fs::path shard_done(uint32_t level, uint32_t shard) const { return level_dir(level) / cat("shard_", shard, ".done"); }
    fs::path merged(uint32_t level) const { return dir / cat("merged_", level, ".json"); }
};

json read_json(const fs::path& file) {
    std::ifstream in(file);
    btf::require(bool(in), file.string(), ": missing");
    try {
        return json::parse(in);
    } catch (const json::exception& e) {
        btf::fail(file.string(), ": not readable JSON (", e.what(), ")");
    }
}

// The plan, as `plan` wrote it.
struct Plan {
    Work work;
    json doc;
    btf::FitSettings settings;
    // The plan's dataset, opened as the plan decodes it: the model's report summarises it.
    btf::Dataset dataset() const {
        return btf::Dataset::open(doc.at("dataset").get<std::string>(), btf::dataset_options(settings));
    }

    json level(uint32_t level) const {
        for (const json& l : doc.at("levels"))
            if (l.at("level") == level) return l;
        btf::fail(work.plan().string(), ": level ", level, " is not part of this fit (levels ", doc.at("levels").front().at("level").dump(),
                  " down to ", doc.at("levels").back().at("level").dump(), ")");
    }
};

Plan load_plan(const fs::path& dir) {
    Plan p{Work{dir}, read_json(Work{dir}.plan()), {}};
    btf::require(p.doc.value("format", "") == kPlanFormat && p.doc.value("version", 0) == kPlanVersion, p.work.plan().string(),
                 ": not a plan of this version of btf-shard");
    p.settings = btf::fit_settings_from_json(p.doc.at("settings"));
    return p;
}

// The fit as every step runs it: the plan's settings and the merged levels' checkpoint, which stays
// (a second finish reads it again).
btf::FitRun fit_run(const Plan& plan) {
    btf::FitRun run;
    run.settings = plan.settings;
    run.checkpoint = plan.work.checkpoint();
    run.remove_checkpoint = false;
    return run;
}

// The options more than one step takes.
const char* const kDeviceHelp = "Vulkan device by name or index (default: $BTF_DEVICE, else the best)";
const char* const kLevelHelp = "The level (as the plan lists it)";

fs::path work_dir(const std::string& work) {
    if (work.empty()) throw UsageError("no work folder given (--work DIR)");
    return fs::absolute(work);
}

btf::vk::ContextOptions device_options(const std::string& device) {
    btf::vk::ContextOptions o;
    o.device = device;
    return o;
}

int plan_command(int argc, const char** argv) {
    btf::CommandLine line("btf-shard plan", "DATASET --work DIR --shards N [fit options]",
                          "Reads DATASET, builds its level store in the work folder (a filesystem every worker sees) and plans\n"
                          "the fit: its levels, coarsest first, each split into at most N shards of tiles.");
    std::vector<std::string> positional;
    std::string work_text;
    uint32_t shards = 4;
    line.positionals("DATASET", positional, "the dataset, as btf-fit reads it");
    line.text("--work", work_text, "DIR", "The work folder (created; must not hold another plan)");
    line.number("--shards", shards, "N", 1u, 100000u, "Workers per level (default 4; a level of fewer tiles gets one per tile)");
    const btf::FitOptionFlags fit_flags(line, "fit options (btf-fit's)");
    if (!line.parse(argc, argv)) return 0;
    if (positional.size() != 1) throw UsageError("expected one DATASET");
    const Work work{work_dir(work_text)};
    btf::require(!fs::exists(work.plan()), work.plan().string(), " exists: this folder holds a fit already (use another one)");
    const btf::FitSettings settings = btf::cli::fit_settings_from(fit_flags);
    fs::create_directories(work.dir);
    const auto ingested = btf::cli::ingest_dataset(positional[0], btf::dataset_options(settings), settings.store, {}, work.store().string());
    const btf::LevelStore& store = ingested.store;
    btf::check_fit_levels(settings, ingested.dataset.width(), ingested.dataset.height());
    settings.fit.validate(store);
    const std::size_t coarsest = settings.fit.coarsest_level < 0 ? store.level_count() - 1 : std::size_t(settings.fit.coarsest_level);
    json levels = json::array();
    for (std::size_t level = coarsest + 1; level-- > settings.fit.finest_level;) {
        const uint32_t tiles = store.tiles_x(level) * store.tiles_y(level);
        levels.push_back({{"level", level},
                          {"width", store.level_size(level).width},
                          {"height", store.level_size(level).height},
                          {"tiles", tiles},
                          {"shards", std::min(tiles, shards)}});
    }
    const json plan = {{"format", kPlanFormat},
                       {"version", kPlanVersion},
                       {"dataset", fs::absolute(positional[0]).string()},
                       {"settings", btf::fit_settings_json(settings)},
                       {"shards", shards},
                       {"levels", levels}};
    btf::write_json_durably(work.plan(), plan);
    std::printf("%s\n", plan.dump(1).c_str());
    return 0;
}

// The level --level names, and the plan's entry for it.
std::pair<uint32_t, json> chosen_level(const std::optional<uint32_t>& level, const Plan& plan) {
    if (!level) throw UsageError("which level? give --level L");
    return {*level, plan.level(*level)};
}

// The shard index: --shard, else the array index of Slurm or of a Kubernetes indexed job.
uint32_t shard_index(std::string text, uint32_t shards) {
    std::string from = "--shard";
    for (const char* variable : {"SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"}) {
        if (!text.empty()) break;
        if (const char* v = std::getenv(variable)) text = v, from = cat("$", variable);
    }
    if (text.empty()) throw UsageError("which shard? give --shard K (or run as an array task: $SLURM_ARRAY_TASK_ID, $JOB_COMPLETION_INDEX)");
    const auto k = btf::parse_number<uint32_t>(text);
    if (!k || *k >= shards) throw UsageError(cat(from, " is \"", text, "\", but the level has shards 0..", shards - 1));
    return *k;
}

int run_command(int argc, const char** argv) {
    btf::CommandLine line("btf-shard run", "--work DIR --level L [--shard K]",
                          "Fits one shard of one level: the level's tiles t with t % shards == K, from the merged coarser\n"
                          "levels. Run again after a failure, it continues its own records.");
    std::string work_text, shard_text, device;
    std::optional<uint32_t> level_given;
    uint32_t level_value = 0;
    line.text("--work", work_text, "DIR", "The work folder of the plan");
    line.number("--level", level_value, "L", 0u, 31u, kLevelHelp);
    line.text("--shard", shard_text, "K", "The shard, 0-based (default: $SLURM_ARRAY_TASK_ID, else $JOB_COMPLETION_INDEX)");
    line.text("--device", device, "D", kDeviceHelp);
    if (!line.parse(argc, argv)) return 0;
    if (line.given("--level")) level_given = level_value;
    const Plan plan = load_plan(work_dir(work_text));
    const auto [level, planned] = chosen_level(level_given, plan);
    const auto shards = planned.at("shards").get<uint32_t>();
    const uint32_t shard = shard_index(shard_text, shards);
    const btf::LevelStore store = btf::LevelStore::open(plan.work.store());
    btf::FitRun run = fit_run(plan);
    run.shard = btf::FitOptions::ShardTask{level, shard, shards, plan.work.shard_dir(level, shard)};
    const btf::vk::Context ctx(device_options(device));
    std::printf("shard    %u of %u of level %u (%ux%u texels, %u tiles) on %s\n", shard, shards, level, planned.at("width").get<uint32_t>(),
                planned.at("height").get<uint32_t>(), planned.at("tiles").get<uint32_t>(), ctx.describe().c_str());
    std::fflush(stdout);
    btf::cli::install_interrupt_handler();
    try {
        const btf::FitResult result = btf::run_fit(ctx, store, run, btf::cli::fit_progress_printer()).result;
        std::printf("done     in %.1f s (%zu tiles read back)\n", result.seconds, result.resumed_tiles);
    } catch (const btf::Cancelled&) {
        std::fprintf(stderr, "\nbtf-shard: interrupted; the shard's finished tiles are recorded: run it again to continue\n");
        return 130;
    }
    btf::write_json_durably(plan.work.shard_done(level, shard), json{{"level", level}, {"shard", shard}, {"device", ctx.describe()}});
    return 0;
}

int merge_command(int argc, const char** argv) {
    btf::CommandLine line("btf-shard merge", "--work DIR --level L",
                          "Checks that every shard of the level is finished and merges them into the fit's checkpoint, so\n"
                          "that the next finer level can start. Merging again changes nothing.");
    std::string work_text;
    uint32_t level_value = 0;
    line.text("--work", work_text, "DIR", "The work folder of the plan");
    line.number("--level", level_value, "L", 0u, 31u, kLevelHelp);
    if (!line.parse(argc, argv)) return 0;
    const Plan plan = load_plan(work_dir(work_text));
    const auto [level, planned] = chosen_level(line.given("--level") ? std::optional(level_value) : std::nullopt, plan);
    const auto shards = planned.at("shards").get<uint32_t>(), tiles = planned.at("tiles").get<uint32_t>();
    std::vector<fs::path> dirs;
    for (uint32_t s = 0; s < shards; ++s) dirs.push_back(plan.work.shard_dir(level, s));
    btf::merge_shard_records(plan.work.checkpoint(), level, tiles, dirs, plan.settings.fit.shape.param_count());
    btf::write_json_durably(plan.work.merged(level), json{{"level", level}, {"tiles", tiles}, {"shards", shards}});
    std::printf("merged   level %u: %u tiles from %u shards\n", level, tiles, shards);
    return 0;
}

int finish_command(int argc, const char** argv) {
    btf::CommandLine line("btf-shard finish", "--work DIR -o MODEL.btfm",
                          "Makes the model (and its report) from the merged levels: the model btf-fit makes from the same\n"
                          "dataset and settings on the same device type, bit for bit.");
    std::string work_text, output, device;
    line.text("--work", work_text, "DIR", "The work folder of the plan");
    line.text("-o", output, "MODEL", "The model file to write; the report goes to MODEL.report.json");
    line.text("--device", device, "D", kDeviceHelp);
    if (!line.parse(argc, argv)) return 0;
    const Plan plan = load_plan(work_dir(work_text));
    if (output.empty()) throw UsageError("no model file given (-o MODEL.btfm)");
    for (const json& l : plan.doc.at("levels"))
        btf::require(fs::exists(plan.work.merged(l.at("level").get<uint32_t>())), "level ", l.at("level").dump(),
                     " is not merged yet (btf-shard merge --level ", l.at("level").dump(), ")");
    const btf::LevelStore store = btf::LevelStore::open(plan.work.store());
    btf::FitRun run = fit_run(plan);
    run.resume = true;
    run.model_file = output;
    const btf::Dataset dataset = plan.dataset();
    run.dataset = &dataset;
    const btf::vk::Context ctx(device_options(device));
    const btf::FinishedFit finished = btf::run_fit(ctx, store, run);
    btf::cli::print_fit_result(finished.result, btf::fit_run_options(run, store), output, store, finished.written->report);
    return 0;
}

int status_command(int argc, const char** argv) {
    btf::CommandLine line("btf-shard status", "--work DIR [--json]",
                          "The plan's levels, which are merged, and which shards of the others are done.");
    std::string work_text;
    bool as_json = false;
    line.text("--work", work_text, "DIR", "The work folder of the plan");
    line.flag("--json", as_json, "As JSON: {\"levels\": [{\"level\", \"shards\", \"done\": [K...], \"merged\"}], \"finished\"}");
    if (!line.parse(argc, argv)) return 0;
    const Plan plan = load_plan(work_dir(work_text));
    json levels = json::array();
    bool finished = true;
    for (const json& l : plan.doc.at("levels")) {
        const auto level = l.at("level").get<uint32_t>(), shards = l.at("shards").get<uint32_t>();
        json done = json::array();
        for (uint32_t s = 0; s < shards; ++s)
            if (fs::exists(plan.work.shard_done(level, s))) done.push_back(s);
        const bool merged = fs::exists(plan.work.merged(level));
        finished = finished && merged;
        levels.push_back({{"level", level}, {"tiles", l.at("tiles")}, {"shards", shards}, {"done", done}, {"merged", merged}});
    }
    if (as_json) {
        std::printf("%s\n", json{{"levels", levels}, {"finished", finished}}.dump().c_str());
        return 0;
    }
    for (const json& l : levels)
        std::printf("level %2u  %4u tiles  %3zu/%-3u shards done  %s\n", l.at("level").get<uint32_t>(), l.at("tiles").get<uint32_t>(),
                    l.at("done").size(), l.at("shards").get<uint32_t>(), l.at("merged").get<bool>() ? "merged" : "");
    std::printf("%s\n", finished ? "every level merged: run btf-shard finish" : "not finished");
    return 0;
}

void usage(std::FILE* out) {
    std::fputs("usage: btf-shard COMMAND [options]   (btf-shard COMMAND --help for its options)\n"
               "A fit split over many workers sharing a work folder, level by level, coarsest first:\n"
               "  plan DATASET --work DIR --shards N [fit options]   build the level store, plan the levels and shards\n"
               "  run --work DIR --level L [--shard K]               fit one shard (K from $SLURM_ARRAY_TASK_ID or\n"
               "                                                     $JOB_COMPLETION_INDEX when not given)\n"
               "  merge --work DIR --level L                         merge a level's shards (before the next level)\n"
               "  finish --work DIR -o MODEL                         write the model: btf-fit's, bit for bit\n"
               "  status --work DIR [--json]                         what is done\n"
               "scripts/btf-slurm-fit runs the whole chain on Slurm; docs/CLUSTER.md explains.\n"
               "--version prints the version and the commit it was built from.\n",
               out);
}

}  // namespace

int main(int argc, const char** argv) {
    if (btf::print_version_if_asked("btf-shard", argc, argv)) return 0;
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    const std::string command = argv[1];
    if (command == "--help" || command == "-h" || command == "help") {
        usage(stdout);
        return 0;
    }
    // The step's own arguments, argv[0] its name; a bad one points at the step's --help.
    const std::map<std::string, int (*)(int, const char**)> steps = {
        {"plan", plan_command}, {"run", run_command}, {"merge", merge_command}, {"finish", finish_command}, {"status", status_command}};
    const auto step = steps.find(command);
    if (step == steps.end())
        return btf::run_main("btf-shard", [&]() -> int { throw UsageError(cat("unknown command \"", command, "\" (plan, run, merge, finish, status)")); });
    return btf::run_main("btf-shard", [&] { return step->second(argc - 1, argv + 1); }, "btf-shard " + command);
}
