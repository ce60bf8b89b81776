#include "fit/fit_settings.h"

#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

#include "options/fit_option_table.h"
#include "data/pyramid.h"
#include "model/srbf_model.h"

namespace btf {
namespace {

using nlohmann::json;

[[noreturn]] void invalid(const std::string& key, const std::string& message) { throw OptionError(key, key + " " + message); }

// Reads the fields of one options object, each checked against its row in the fit option table
// (compute/options/fit_option_table.h): "options.<key> must be <requirement>, got <value>".
class Fields {
public:
    explicit Fields(const json& object) : object_(object) {
        if (!object_.is_object()) throw OptionError("", "the fit settings must be a JSON object");
        for (const auto& [key, value] : object_.items())
            if (!find_fit_option(key)) throw OptionError(key, cat(key, " is not an option (the options are: ", fit_option_keys(), ")"));
    }

    int64_t integer(std::string_view key, int64_t fallback) const {
        const auto [option, v] = find(key, FitOptionKind::integer);
        if (!v) return fallback;
        if (!v->is_number_integer()) refuse(*option, *v);
        // nlohmann keeps non-negative literals as unsigned: one beyond int64_t is out of every range.
        if (v->is_number_unsigned() && v->get<uint64_t>() > uint64_t(std::numeric_limits<int64_t>::max())) refuse(*option, *v);
        if (!option->accepts_integer(v->get<int64_t>())) refuse(*option, *v);
        return v->get<int64_t>();
    }

    double number(std::string_view key, double fallback) const {
        const auto [option, v] = find(key, FitOptionKind::number);
        if (!v) return fallback;
        if (!v->is_number() || !option->accepts_number(v->get<double>())) refuse(*option, *v);
        return v->get<double>();
    }

    bool boolean(std::string_view key, bool fallback) const {
        const auto [option, v] = find(key, FitOptionKind::boolean);
        if (!v) return fallback;
        if (!v->is_boolean()) refuse(*option, *v);
        return v->get<bool>();
    }

    // One of the option's choices (its readers, parse_reparam and parse_precision, take each of them).
    std::string word(std::string_view key, std::string_view fallback) const {
        const auto [option, v] = find(key, FitOptionKind::word);
        if (!v) return std::string(fallback);
        if (!v->is_string() || !option->accepts_word(v->get<std::string>())) refuse(*option, *v);
        return v->get<std::string>();
    }

private:
    std::pair<const FitOption*, const json*> find(std::string_view key, FitOptionKind kind) const {
        const FitOption* option = find_fit_option(key);
        if (!option || option->kind != kind) throw std::logic_error(cat("fit_settings.cpp reads '", key, "' unlike the fit option table"));
        const auto it = object_.find(std::string(key));
        return {option, it == object_.end() ? nullptr : &*it};
    }
    [[noreturn]] static void refuse(const FitOption& option, const json& value) {
        invalid(std::string(option.key), cat("must be ", option.requirement(), ", got ", value.dump()));
    }
    const json& object_;
};

template <class T>
T chosen(const std::optional<T>& parsed, std::string_view key) {
    if (!parsed) throw std::logic_error(cat("the fit option table offers a value of '", key, "' that its reader refuses"));
    return *parsed;
}

}  // namespace

FitSettings fit_settings_from_json(const json& options) {
    FitSettings spec;  // the library's defaults
    FitOptions& fit = spec.fit;
    const Fields f(options);
    fit.shape.lobes = uint32_t(f.integer("lobes", fit.shape.lobes));
    fit.shape.modes = uint32_t(f.integer("modes", fit.shape.modes));
    fit.shape.reparam = chosen(parse_reparam(f.word("reparam", reparam_name(fit.shape.reparam))), "reparam");
    fit.finest_level = uint32_t(f.integer("finest_level", fit.finest_level));
    fit.coarsest_level = int(f.integer("coarsest_level", fit.coarsest_level));
    fit.iterations = int(f.integer("iterations", fit.iterations));
    fit.coarsest_iterations = int(f.integer("coarsest_iterations", fit.coarsest_iterations));
    fit.angle_warmup = int(f.integer("angle_warmup", fit.angle_warmup));
    fit.subsample_iterations = int(f.integer("subsample_iterations", fit.subsample_iterations));
    fit.subsample_fraction = f.number("subsample_fraction", fit.subsample_fraction);
    fit.em_iterations = int(f.integer("em_iterations", fit.em_iterations));
    fit.variable_projection = f.boolean("variable_projection", fit.variable_projection);
    fit.halfway_guard = f.boolean("halfway_guard", fit.halfway_guard);
    fit.c_mip = f.number("c_mip", fit.c_mip);
    fit.c_smooth = f.number("c_smooth", fit.c_smooth);
    fit.holdout = f.number("holdout", fit.holdout);
    fit.target_rms = f.number("target_rms", fit.target_rms);
    fit.prune_rms = f.number("prune_rms", fit.prune_rms);
    spec.max_light_angle = f.number("max_light_angle", spec.max_light_angle);
    spec.max_view_angle = f.number("max_view_angle", spec.max_view_angle);
    spec.store.precision = chosen(parse_precision(f.word("precision", precision_name(spec.store.precision))), "precision");
    spec.model_precision = chosen(parse_precision(f.word("model_precision", precision_name(spec.model_precision))), "model_precision");
    spec.store.tile_size = uint32_t(f.integer("tile", spec.store.tile_size));
    spec.decode = f.boolean("srgb", spec.decode == Decode::srgb) ? Decode::srgb : Decode::stored;
    return spec;
}

json fit_settings_json(const FitSettings& spec) {
    const FitOptions& fit = spec.fit;
    return {{"lobes", fit.shape.lobes},
            {"modes", fit.shape.modes},
            {"reparam", std::string(reparam_name(fit.shape.reparam))},
            {"finest_level", fit.finest_level},
            {"coarsest_level", fit.coarsest_level},
            {"iterations", fit.iterations},
            {"coarsest_iterations", fit.coarsest_iterations},
            {"angle_warmup", fit.angle_warmup},
            {"subsample_iterations", fit.subsample_iterations},
            {"subsample_fraction", fit.subsample_fraction},
            {"em_iterations", fit.em_iterations},
            {"variable_projection", fit.variable_projection},
            {"halfway_guard", fit.halfway_guard},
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

void check_fit_levels(const FitSettings& spec, uint32_t width, uint32_t height) {
    const auto levels = int64_t(pyramid_level_sizes(width, height).size());
    const std::string range = cat("the dataset of ", width, "x", height, " texels has levels 0..", levels - 1);
    if (int64_t(spec.fit.finest_level) >= levels) invalid("finest_level", cat("is ", spec.fit.finest_level, ", but ", range));
    const int64_t coarsest = spec.fit.coarsest_level;
    if (coarsest >= levels || (coarsest >= 0 && coarsest < int64_t(spec.fit.finest_level)))
        invalid("coarsest_level", cat("is ", coarsest, ", but must be -1 (the 1x1 level) or lie between finest_level ",
                                      spec.fit.finest_level, " and ", levels - 1, "; ", range));
}

}  // namespace btf
