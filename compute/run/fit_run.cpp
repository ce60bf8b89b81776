#include "run/fit_run.h"

#include "base/error.h"
#include "data/scene_weights.h"

namespace btf {

FitOptions fit_run_options(const FitRun& run, const LevelStore& store) {
    FitOptions options = run.settings.fit;
    options.weights = run.weights.empty()
                          ? scene_weights(store.sample_lights(), store.sample_views(), run.settings.max_light_angle,
                                          run.settings.max_view_angle)
                          : run.weights;
    options.checkpoint = run.checkpoint;
    options.resume = run.resume;
    options.shard = run.shard;
    return options;
}

FinishedFit run_fit(const vk::Context& ctx, const LevelStore& store, const FitRun& run, const FitCallback& progress) {
    require(run.model_file.empty() || run.dataset, run.model_file.string(), ": a model needs the dataset it was fitted from (FitRun::dataset)");
    const FitOptions options = fit_run_options(run, store);
    FinishedFit finished{fit_store(ctx, store, options, progress), std::nullopt};
    if (run.model_file.empty()) return finished;
    if (!run.source_name.empty()) finished.result.model.source_name = run.source_name;
    finished.written =
        write_model_and_report(run.model_file, finished.result, run.settings.model_precision, *run.dataset, store, ctx.describe());
    // The model holds it all now, durably: only then is the record of the tiles given up.
    if (run.remove_checkpoint && !options.checkpoint.empty()) std::filesystem::remove_all(options.checkpoint);
    return finished;
}

}  // namespace btf
