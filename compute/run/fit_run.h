// The fit run: what btf-fit, the server's worker, btf-shard and btf-bench do with an opened dataset
// and its level store. One function, so that "the server runs exactly what btf-fit runs" holds by
// construction: the settings' fit options with the scene's weights (or the caller's), the
// checkpoint, fit_store, then the model and its report written durably and the checkpoint removed.
//
// Contract: nothing is written but the checkpoint until the fit has finished; the model file is
// durable (write_model fsyncs it and its folder) before the checkpoint is removed, so that a crash
// at any point leaves either the checkpoint to resume or the finished model. A Cancelled (the
// progress callback returned abort) leaves the checkpoint as it is.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "data/level_store.h"
#include "fit/fit_settings.h"
#include "fit/fitter.h"
#include "report/fit_report.h"
#include "vk/vulkan.h"

namespace btf {

struct FitRun {
    FitSettings settings;
    // Where the finished tiles are recorded (empty: nowhere) and whether one there is continued.
    std::filesystem::path checkpoint;
    bool resume = false;
    // Whether the checkpoint is removed once the model is written: a fit's own checkpoint is; the
    // merged levels of a sharded fit (btf-shard finish) stay, read again by a second finish.
    bool remove_checkpoint = true;
    std::optional<FitOptions::ShardTask> shard;  // one shard of one level (btf-shard run): no model
    // The samples' weights instead of the scene's (scene_weights of the settings' angles): btf-bench
    // holds its validation samples out through them. Empty: the scene's.
    std::vector<float> weights;
    // Where the model goes (its report beside it); empty: nowhere (a shard, a benchmark's fit). With
    // a model, `dataset` is the one the store was built from (the report summarises it).
    std::filesystem::path model_file;
    const Dataset* dataset = nullptr;
    // The model's source name instead of the store's (the server's: the name the dataset was
    // uploaded with, not its archive's hash). Empty: the store's.
    std::string source_name;
};

// The fit options `run` fits with: the settings' own, the weights (the scene's unless given), the
// checkpoint, resume and shard. Cheap; btf-fit prints from it before the fit starts.
FitOptions fit_run_options(const FitRun& run, const LevelStore& store);

struct FinishedFit {
    FitResult result;
    std::optional<WrittenFit> written;  // when run.model_file was given
};

// Runs the fit (see the header's contract); the report names ctx's device.
FinishedFit run_fit(const vk::Context& ctx, const LevelStore& store, const FitRun& run, const FitCallback& progress = {});

}  // namespace btf
