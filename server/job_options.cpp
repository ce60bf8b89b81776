#include "job_options.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <string>

#include "http.h"
#include "pyramid.h"
#include "srbf_model.h"

namespace btf::server {
namespace {

using nlohmann::json;

[[noreturn]] void invalid(const std::string& field, const std::string& message) {
    throw HttpError(400, "invalid_option", "options." + field + " " + message, {{"field", "options." + field}});
}

// Reads the fields of one options object, remembering which it knew.
class Fields {
public:
    explicit Fields(const json& object) : object_(object) {
        if (!object_.is_object()) throw HttpError(400, "invalid_option", "options must be a JSON object", {{"field", "options"}});
    }

    int64_t integer(const std::string& name, int64_t fallback, int64_t lo, int64_t hi) {
        const json* v = find(name);
        if (!v) return fallback;
        const std::string message = cat("must be an integer in ", lo, "..", hi, ", got ", v->dump());
        if (!v->is_number_integer()) invalid(name, message);
        // nlohmann keeps non-negative literals as unsigned: compare without converting them first.
        const bool in_range = v->is_number_unsigned()
                                  ? v->get<uint64_t>() <= uint64_t(std::max<int64_t>(hi, 0)) && int64_t(v->get<uint64_t>()) >= lo
                                  : v->get<int64_t>() >= lo && v->get<int64_t>() <= hi;
        if (!in_range) invalid(name, message);
        return v->get<int64_t>();
    }

    // A finite number in the interval (lo or [lo, hi] or hi), open at either end as asked.
    double number(const std::string& name, double fallback, double lo, bool lo_open, double hi, bool hi_open) {
        const json* v = find(name);
        if (!v) return fallback;
        const std::string range = cat(lo_open ? "(" : "[", lo, ", ", std::isinf(hi) ? std::string("inf") : cat(hi),
                                      hi_open ? ")" : "]");
        if (!v->is_number()) invalid(name, cat("must be a number in ", range, ", got ", v->dump()));
        const double x = v->get<double>();
        const bool ok = std::isfinite(x) && (lo_open ? x > lo : x >= lo) && (hi_open ? x < hi : x <= hi);
        if (!ok) invalid(name, cat("must be a number in ", range, ", got ", v->dump()));
        return x;
    }

    bool boolean(const std::string& name, bool fallback) {
        const json* v = find(name);
        if (!v) return fallback;
        if (!v->is_boolean()) invalid(name, cat("must be true or false, got ", v->dump()));
        return v->get<bool>();
    }

    std::string word(const std::string& name, const std::string& fallback, const std::string& choices) {
        const json* v = find(name);
        if (!v) return fallback;
        if (!v->is_string()) invalid(name, cat("must be one of ", choices, ", got ", v->dump()));
        return v->get<std::string>();
    }

    // Every field of the object must have been asked for.
    void reject_unknown() const {
        for (const auto& [key, value] : object_.items())
            if (!known_.count(key)) {
                std::string list;
                for (const std::string& k : known_) list += (list.empty() ? "" : ", ") + k;
                throw HttpError(400, "invalid_option", cat("options.", key, " is not an option (the options are: ", list, ")"),
                                {{"field", "options." + key}});
            }
    }

private:
    const json* find(const std::string& name) {
        known_.insert(name);
        const auto it = object_.find(name);
        return it == object_.end() ? nullptr : &*it;
    }
    const json& object_;
    std::set<std::string> known_;
};

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int64_t kMaxIterations = 1'000'000, kMaxLevel = 31;

}  // namespace

JobSpec parse_job_options(const json& options) {
    JobSpec spec;  // the library's defaults
    FitOptions& fit = spec.fit;
    Fields f(options);
    fit.shape.lobes = uint32_t(f.integer("lobes", fit.shape.lobes, 1, SRBF_MAX_LOBES));
    fit.shape.modes = uint32_t(f.integer("modes", fit.shape.modes, 1, SRBF_MAX_MODES));
    const std::string reparam = f.word("reparam", std::string(reparam_name(fit.shape.reparam)), "optimal, halfway, mirror");
    if (const auto r = parse_reparam(reparam)) fit.shape.reparam = *r;
    else invalid("reparam", cat("must be one of optimal, halfway, mirror, got \"", reparam, "\""));
    fit.finest_level = uint32_t(f.integer("finest_level", fit.finest_level, 0, kMaxLevel));
    fit.coarsest_level = int(f.integer("coarsest_level", fit.coarsest_level, -1, kMaxLevel));
    fit.iterations = int(f.integer("iterations", fit.iterations, 1, kMaxIterations));
    fit.subsample_iterations = int(f.integer("subsample_iterations", fit.subsample_iterations, 0, kMaxIterations));
    fit.subsample_fraction = f.number("subsample_fraction", fit.subsample_fraction, 0, true, 1, false);
    fit.em_iterations = int(f.integer("em_iterations", fit.em_iterations, 0, kMaxIterations));
    fit.variable_projection = f.boolean("variable_projection", fit.variable_projection);
    fit.c_mip = f.number("c_mip", fit.c_mip, 0, false, kInf, true);
    fit.c_smooth = f.number("c_smooth", fit.c_smooth, 0, false, kInf, true);
    fit.holdout = f.number("holdout", fit.holdout, 0, false, 1, true);
    fit.target_rms = f.number("target_rms", fit.target_rms, 0, false, kInf, true);
    fit.prune_rms = f.number("prune_rms", fit.prune_rms, 0, false, kInf, true);
    spec.max_light_angle = f.number("max_light_angle", spec.max_light_angle, 0, true, 90, false);
    spec.max_view_angle = f.number("max_view_angle", spec.max_view_angle, 0, true, 90, false);
    const std::string precision = f.word("precision", std::string(precision_name(spec.store.precision)), "fp16, fp32");
    if (const auto p = parse_precision(precision)) spec.store.precision = *p;
    else invalid("precision", cat("must be fp16 or fp32, got \"", precision, "\""));
    const std::string model_precision = f.word("model_precision", std::string(precision_name(spec.model_precision)), "fp16, fp32");
    if (const auto p = parse_precision(model_precision)) spec.model_precision = *p;
    else invalid("model_precision", cat("must be fp16 or fp32, got \"", model_precision, "\""));
    spec.store.tile_size = uint32_t(f.integer("tile", spec.store.tile_size, 1, 4096));
    spec.decode = f.boolean("srgb", spec.decode == Decode::srgb) ? Decode::srgb : Decode::stored;
    f.reject_unknown();
    return spec;
}

json job_options_json(const JobSpec& spec) {
    const FitOptions& fit = spec.fit;
    return {{"lobes", fit.shape.lobes},
            {"modes", fit.shape.modes},
            {"reparam", std::string(reparam_name(fit.shape.reparam))},
            {"finest_level", fit.finest_level},
            {"coarsest_level", fit.coarsest_level},
            {"iterations", fit.iterations},
            {"subsample_iterations", fit.subsample_iterations},
            {"subsample_fraction", fit.subsample_fraction},
            {"em_iterations", fit.em_iterations},
            {"variable_projection", fit.variable_projection},
            {"c_mip", fit.c_mip},
            {"c_smooth", fit.c_smooth},
            {"holdout", fit.holdout},
            {"target_rms", fit.target_rms},
            {"prune_rms", fit.prune_rms},
            {"max_light_angle", spec.max_light_angle},
            {"max_view_angle", spec.max_view_angle},
            {"precision", std::string(precision_name(spec.store.precision))},
            {"model_precision", std::string(precision_name(spec.model_precision))},
            {"tile", spec.store.tile_size},
            {"srgb", spec.decode == Decode::srgb}};
}

void check_job_levels(const JobSpec& spec, uint32_t width, uint32_t height) {
    const auto levels = int64_t(pyramid_level_sizes(width, height).size());
    const std::string range = cat("the dataset of ", width, "x", height, " texels has levels 0..", levels - 1);
    if (int64_t(spec.fit.finest_level) >= levels) invalid("finest_level", cat("is ", spec.fit.finest_level, ", but ", range));
    const int64_t coarsest = spec.fit.coarsest_level;
    if (coarsest >= levels || (coarsest >= 0 && coarsest < int64_t(spec.fit.finest_level)))
        invalid("coarsest_level", cat("is ", coarsest, ", but must be -1 (the 1x1 level) or lie between finest_level ",
                                      spec.fit.finest_level, " and ", levels - 1, "; ", range));
}

}  // namespace btf::server
