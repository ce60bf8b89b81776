// Durable fits (fit_checkpoint.h): the same inputs give the same model bit for bit; a fit cancelled
// mid-level and resumed from its checkpoint ends with exactly the uninterrupted fit's model, also
// when the last record was torn by a crash; a checkpoint is never silently discarded or reused for
// other settings. Tile-sharded fits merge into the unsharded model bit for bit. The one fit run
// (fit_run.h) writes fit_store's model and gives up its checkpoint only then. And the sample subsets
// the fitter uses (sample_subset.h).
#include <cstring>
#include <fstream>

#include <gtest/gtest.h>

#include "fit/fit_checkpoint.h"
#include "fit/fitter.h"
#include "fit/sample_subset.h"
#include "model/model_file.h"
#include "run/fit_run.h"
#include "synth/synth.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;

// Weave, 8x8 texels in tiles of 4x4 (4 tiles at level 0), the 81 Bonn lights under 9 views.
struct TiledSynthetic : test::SyntheticFit {
    TiledSynthetic() : SyntheticFit("weave", 8, 9, 4) {}
};

TiledSynthetic& data() {
    static TiledSynthetic d;
    return d;
}

// The angle warm-up given: with the default's probes every level of this 8x8 set would be a probe
// level, fitted three times before anything is recorded (their own resume test is below).
FitOptions small_fit(const fs::path& checkpoint) {
    FitOptions o;
    o.shape = {4, 2, Reparam::optimal};
    o.angle_warmup = 0;
    o.iterations = 8;
    o.subsample_iterations = 4;
    o.subsample_fraction = 0.5;
    o.checkpoint = checkpoint;
    return o;
}

void expect_identical(const ModelFile& a, const ModelFile& b) {
    ASSERT_EQ(a.levels.size(), b.levels.size());
    for (std::size_t l = 0; l < a.levels.size(); ++l) {
        EXPECT_EQ(a.levels[l].rms, b.levels[l].rms) << "level " << l;
        ASSERT_EQ(a.levels[l].planes.size(), b.levels[l].planes.size());
        EXPECT_EQ(0, std::memcmp(a.levels[l].planes.data(), b.levels[l].planes.data(), a.levels[l].planes.size() * sizeof(float)))
            << "level " << l << " differs";
    }
}

TEST(FitCheckpoint, RerunIsBitIdenticalAndAResumedFitEqualsAnUninterruptedOne) {
    const TiledSynthetic& d = data();
    ASSERT_EQ(d.store->tiles_x(0) * d.store->tiles_y(0), 4u);
    const FitResult reference = fit_store(d.ctx, *d.store, small_fit(d.dir / "ref.checkpoint"));
    EXPECT_EQ(reference.resumed_tiles, 0u);
    const FitResult rerun = fit_store(d.ctx, *d.store, small_fit({}));  // no checkpoint at all: the same result
    expect_identical(reference.model, rerun.model);

    // Cancel in level 0's third tile: tiles 0 and 1 of it (and every coarser level) are recorded.
    const fs::path dir = d.dir / "cut.checkpoint";
    EXPECT_THROW(fit_store(d.ctx, *d.store, small_fit(dir),
                           [](const FitProgress& p) { return p.level == 0 && p.tile == 2 ? CallbackReturn::abort : CallbackReturn::proceed; }),
                 Cancelled);
    ASSERT_TRUE(fs::exists(dir / "level_0.tiles"));
    // Running again without --resume refuses to throw that work away.
    try {
        fit_store(d.ctx, *d.store, small_fit(dir));
        ADD_FAILURE() << "an unfinished checkpoint was overwritten";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("--resume"), std::string::npos) << e.what();
    }
    // Other settings cannot resume it: the message names the setting.
    FitOptions other = small_fit(dir);
    other.c_mip = 1e-3;
    other.resume = true;
    EXPECT_NE(test::error_of([&] { fit_store(d.ctx, *d.store, other); }).find("c_mip"), std::string::npos);

    FitOptions resume = small_fit(dir);
    resume.resume = true;
    const FitResult resumed = fit_store(d.ctx, *d.store, resume);
    EXPECT_EQ(resumed.resumed_tiles, 1u + 1u + 1u + 2u);  // 1x1, 2x2, 4x4 (a tile each), half of 8x8
    expect_identical(reference.model, resumed.model);
    EXPECT_EQ(d.ctx.validation_error_count(), 0u);
}

TEST(FitCheckpoint, ATornLastRecordIsDroppedAndRefitted) {
    const TiledSynthetic& d = data();
    const FitResult reference = fit_store(d.ctx, *d.store, small_fit({}));
    const fs::path dir = d.dir / "torn.checkpoint";
    EXPECT_THROW(fit_store(d.ctx, *d.store, small_fit(dir),
                           [](const FitProgress& p) { return p.level == 0 && p.tile == 3 ? CallbackReturn::abort : CallbackReturn::proceed; }),
                 Cancelled);
    const fs::path file = dir / "level_0.tiles";
    const auto size = fs::file_size(file);
    fs::resize_file(file, size - 100);  // a crash in the middle of writing tile 2's record
    FitOptions resume = small_fit(dir);
    resume.resume = true;
    const FitCheckpoint checkpoint(dir, fit_fingerprint(d.ctx, *d.store, resume), true);
    EXPECT_EQ(checkpoint.load(0, resume.shape.param_count()).size(), 2u);  // tiles 0 and 1 survive
    const FitResult resumed = fit_store(d.ctx, *d.store, resume);
    expect_identical(reference.model, resumed.model);
}

FitRun small_run(const fs::path& checkpoint, const fs::path& model_file, const Dataset* dataset) {
    FitRun run;
    run.settings.fit = small_fit({});
    run.checkpoint = checkpoint;
    run.model_file = model_file;
    run.dataset = dataset;
    return run;
}

TEST(FitRun, WritesFitStoresModelAndOnlyThenRemovesTheCheckpoint) {
    const TiledSynthetic& d = data();
    const Dataset dataset = Dataset::open(d.dir / "data");
    const FitResult reference = fit_store(d.ctx, *d.store, small_fit({}));

    // Cancelled: the checkpoint stays, to be resumed, and no model (nor report) is written.
    const fs::path checkpoint = d.dir / "run.checkpoint", model_file = d.dir / "run.btfm";
    const auto cancel_in_level_0 = [](const FitProgress& p) { return p.level == 0 ? CallbackReturn::abort : CallbackReturn::proceed; };
    EXPECT_THROW(run_fit(d.ctx, *d.store, small_run(checkpoint, model_file, &dataset), cancel_in_level_0), Cancelled);
    EXPECT_TRUE(fs::exists(checkpoint / "level_1.tiles"));
    EXPECT_FALSE(fs::exists(model_file));
    EXPECT_FALSE(fs::exists(model_file.string() + ".report.json"));

    // Resumed to the end: the model on disk is fit_store's, bit for bit, the report beside it, and the
    // checkpoint is gone.
    FitRun resume = small_run(checkpoint, model_file, &dataset);
    resume.resume = true;
    const FinishedFit finished = run_fit(d.ctx, *d.store, resume);
    EXPECT_GT(finished.result.resumed_tiles, 0u);
    ASSERT_TRUE(finished.written.has_value());
    expect_identical(reference.model, read_model(model_file));
    EXPECT_TRUE(fs::exists(model_file.string() + ".report.json"));
    EXPECT_FALSE(fs::exists(checkpoint));

    // A sharded fit's merged levels are kept; a source name replaces the store's.
    FitRun kept = small_run(d.dir / "kept.checkpoint", d.dir / "kept.btfm", &dataset);
    kept.remove_checkpoint = false;
    kept.source_name = "uploaded as this";
    (void)run_fit(d.ctx, *d.store, kept);
    EXPECT_TRUE(fs::exists(d.dir / "kept.checkpoint"));
    EXPECT_EQ(read_model(d.dir / "kept.btfm").source_name, "uploaded as this");

    // No model asked for: nothing but the fit; a model without its dataset is refused before fitting.
    EXPECT_FALSE(run_fit(d.ctx, *d.store, small_run({}, {}, nullptr)).written.has_value());
    EXPECT_NE(test::error_of([&] { run_fit(d.ctx, *d.store, small_run({}, d.dir / "orphan.btfm", nullptr)); }).find("FitRun::dataset"),
              std::string::npos);
    EXPECT_FALSE(fs::exists(d.dir / "orphan.btfm"));
}

TEST(SampleSubset, WeightsSelectCompactAndSplitDeterministically) {
    const std::vector<Vec3> lights = {{0, 0, 1}, {0.6, 0, 0.8}, {0, 0.6, 0.8}, {-0.6, 0, 0.8}, {0, -0.6, 0.8}};
    const std::vector<Vec3> views = lights;
    const std::vector<float> weights = {1, 0, 2, 1, 0};
    const SampleSubset w = weighted_samples(lights, views, weights);
    EXPECT_EQ(w.index, (std::vector<uint32_t>{0, 2, 3}));
    EXPECT_DOUBLE_EQ(w.weight_sum, 4.0);
    EXPECT_FALSE(w.all);
    EXPECT_EQ(w.weights, (std::vector<float>{1, 2, 1}));
    EXPECT_TRUE(weighted_samples(lights, views, {}).all);
    EXPECT_TRUE(weighted_samples(lights, views, {}).weights.empty());

    // Compaction keeps each texel's chosen samples' RGB in order.
    std::vector<float> data(2 * 5 * 3);
    for (std::size_t i = 0; i < data.size(); ++i) data[i] = float(i);
    const auto bytes = w.compact(std::as_bytes(std::span(data)), 2, 5, sizeof(float));
    std::vector<float> out(bytes.size() / sizeof(float));
    std::memcpy(out.data(), bytes.data(), bytes.size());
    EXPECT_EQ(out, (std::vector<float>{0, 1, 2, 6, 7, 8, 9, 10, 11, 15, 16, 17, 21, 22, 23, 24, 25, 26}));

    const SampleSubset all = weighted_samples(DirectionSet::bonn81().vectors(), DirectionSet::bonn81().vectors(), {});
    const auto a = random_samples(all, 0.25, 7), b = random_samples(all, 0.25, 7), c = random_samples(all, 0.25, 8);
    EXPECT_EQ(a, b);
    EXPECT_NE(a, c);
    EXPECT_EQ(a.size(), 20u);
    EXPECT_TRUE(std::is_sorted(a.begin(), a.end()));
    EXPECT_EQ(std::adjacent_find(a.begin(), a.end()), a.end());
    EXPECT_EQ(random_samples(all, 1.0, 7).size(), 81u);

    const auto [train, held] = split_holdout(lights, views, weights, 0.34, 3);
    EXPECT_EQ(train.size() + held.size(), 3u);
    EXPECT_EQ(held.size(), 1u);
    for (uint32_t i : held.index) EXPECT_EQ(std::count(train.index.begin(), train.index.end(), i), 0);
    EXPECT_THROW(split_holdout(lights, views, weights, 1.0, 3), Error);
}

TEST(FitCheckpoint, HoldoutIsMeasuredOnUnseenPairs) {
    const TiledSynthetic& d = data();
    FitOptions o = small_fit({});
    o.holdout = 0.2;
    const FitResult r = fit_store(d.ctx, *d.store, o);
    for (const LevelReport& l : r.levels) {
        EXPECT_GT(l.holdout_rms, 0.0);
        EXPECT_LT(l.holdout_rms, 4 * l.rms + 0.02) << "level " << l.level;  // same material, unseen pairs
        EXPECT_FALSE(l.curve.empty());
    }
    EXPECT_EQ(r.model.fit["training_samples"].get<std::size_t>(), d.store->sample_count() - std::size_t(std::lround(0.2 * double(d.store->sample_count()))));
}

// A tile-sharded fit (FitOptions::shard, merge_shard_records): each level split over 3 shards,
// merged, the next level fitted from the merged ones; finished from the checkpoint it is the
// unsharded fit bit for bit, also when a shard died mid-level and was run again. Twice: with the
// angle warm-up given, so that level 0 is fitted tile by tile in its shards (one dies in a tile),
// and chosen (the default), where every level of this 8x8 set is a probe level: each shard runs
// the probes again and records its tiles of their choice.
void expect_sharded_fit_equals_unsharded(int angle_warmup, const std::string& name) {
    const TiledSynthetic& d = data();
    const LevelStore& store = *d.store;
    const auto options_for = [&](const fs::path& checkpoint) {
        FitOptions o = small_fit(checkpoint);
        o.angle_warmup = angle_warmup;
        return o;
    };
    const FitResult reference = fit_store(d.ctx, store, options_for({}));
    const fs::path work = d.dir / name;
    const fs::path checkpoint = work / "checkpoint";
    const std::size_t P = options_for({}).shape.param_count();
    const bool dies = angle_warmup >= 0;
    auto shard_dir = [&](std::size_t level, uint32_t s) { return work / cat("level_", level, "_shard_", s); };
    auto shard_fit = [&](std::size_t level, uint32_t s, uint32_t count) {
        FitOptions o = options_for(checkpoint);
        o.shard = FitOptions::ShardTask{uint32_t(level), s, count, shard_dir(level, s)};
        return o;
    };
    std::size_t tiles_fitted = 0;
    for (std::size_t level = store.level_count(); level-- > 0;) {
        const uint32_t tiles = store.tiles_x(level) * store.tiles_y(level);
        const uint32_t shards = std::min(3u, tiles);
        std::vector<fs::path> dirs;
        for (uint32_t s = 0; s < shards; ++s) dirs.push_back(shard_dir(level, s));
        if (level == 1) {  // a finer level cannot start before the coarser one is merged
            FitOptions early = shard_fit(0, 1, 3);
            early.shard->records = work / "early";
            const std::string too_early = test::error_of([&] { fit_store(d.ctx, store, early); });
            EXPECT_NE(too_early.find("merge its shards"), std::string::npos) << too_early;
        }
        if (level == 0) {
            ASSERT_EQ(tiles, 4u);  // shard 0 owns tiles 0 and 3, shards 1 and 2 one each
        }
        for (uint32_t k = 0; k < shards; ++k) {
            const uint32_t s = shards - 1 - k;  // shard 0 last
            if (dies && level == 0 && s == 0) {
                // Shard 0 dies in its second tile (tile 3) and is run again: it continues.
                EXPECT_THROW(fit_store(d.ctx, store, shard_fit(level, s, shards),
                                       [](const FitProgress& p) { return p.tile == 3 ? CallbackReturn::abort : CallbackReturn::proceed; }),
                             Cancelled);
                // Merging now names the tile and the shard that owes it.
                const std::string unfinished = test::error_of([&] { merge_shard_records(checkpoint, uint32_t(level), tiles, dirs, P); });
                EXPECT_NE(unfinished.find("tile 3 is not finished: shard 0"), std::string::npos) << unfinished;
                const FitResult again = fit_store(d.ctx, store, shard_fit(level, s, shards));
                EXPECT_GE(again.resumed_tiles, 1u + 1u + 1u + 1u) << "the coarser levels and its own tile 0";
                EXPECT_TRUE(again.model.levels.empty());
            } else {
                fit_store(d.ctx, store, shard_fit(level, s, shards));
            }
        }
        merge_shard_records(checkpoint, uint32_t(level), tiles, dirs, P);
        tiles_fitted += tiles;
    }
    FitOptions finish = options_for(checkpoint);
    finish.resume = true;
    const FitResult finished = fit_store(d.ctx, store, finish);
    EXPECT_EQ(finished.resumed_tiles, tiles_fitted);
    expect_identical(reference.model, finished.model);
    ASSERT_EQ(finished.levels.size(), reference.levels.size());
    for (std::size_t l = 0; l < reference.levels.size(); ++l) {
        EXPECT_EQ(finished.levels[l].rms, reference.levels[l].rms);
        EXPECT_EQ(finished.levels[l].curve, reference.levels[l].curve);
    }
    EXPECT_EQ(finished.pruned_lobes, reference.pruned_lobes);
    // Shards of other settings do not merge.
    FitOptions other = options_for(work / "other.checkpoint");
    other.c_smooth = 1e-3;
    other.shard = FitOptions::ShardTask{uint32_t(store.level_count() - 1), 0, 1, work / "other_shard"};
    fit_store(d.ctx, store, other);
    const std::string mixed = test::error_of([&] {
        merge_shard_records(checkpoint, uint32_t(store.level_count() - 1), 1, {work / "other_shard"}, P);
    });
    EXPECT_NE(mixed.find("c_smooth"), std::string::npos) << mixed;
}

// The default's probes (FitOptions::angle_warmup = -1) record nothing until they have chosen (here
// they cover every level): a fit cancelled early or late in them resumes to the uninterrupted model.
TEST(FitCheckpoint, AFitCancelledInItsProbesResumesToTheUninterruptedModel) {
    const TiledSynthetic& d = data();
    FitOptions o = small_fit({});
    o.angle_warmup = -1;
    const FitResult reference = fit_store(d.ctx, *d.store, o);
    EXPECT_GE(reference.chosen_angle_warmup, 0);
    for (const int calls : {3, 40}) {
        const fs::path dir = d.dir / cat("probes_", calls, ".checkpoint");
        o.checkpoint = dir;
        o.resume = false;
        int seen = 0;
        EXPECT_THROW(fit_store(d.ctx, *d.store, o, [&](const FitProgress&) { return ++seen == calls ? CallbackReturn::abort : CallbackReturn::proceed; }),
                     Cancelled);
        o.resume = true;
        const FitResult resumed = fit_store(d.ctx, *d.store, o);
        expect_identical(reference.model, resumed.model);
        EXPECT_EQ(resumed.chosen_angle_warmup, reference.chosen_angle_warmup);
    }
}

TEST(ShardedFit, ShardsMergedLevelByLevelGiveTheUnshardedModel) { expect_sharded_fit_equals_unsharded(0, "sharded"); }
TEST(ShardedFit, ShardsOfProbeLevelsGiveTheUnshardedModel) { expect_sharded_fit_equals_unsharded(-1, "sharded_probes"); }

}  // namespace
}  // namespace btf
