#include "fit/fit_settings.h"

#include <algorithm>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "data/pyramid.h"
#include "model/srbf_model.h"
#include "options/fit_option_table.h"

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

// One option of the table bound to its field of FitSettings: read (the field's value is the default)
// and written back. Every option is spelt once, in setting_fields(), for both directions.
struct SettingField {
    std::string_view key;
    std::function<void(const Fields&, FitSettings&)> read;
    std::function<json(const FitSettings&)> write;
};

// Fields of each kind, reached by `access(settings)` (a reference to the field, const or not).
template <class Access>
SettingField integer_field(std::string_view key, Access access) {
    return {key,
            [key, access](const Fields& f, FitSettings& s) {
                auto& field = access(s);
                field = static_cast<std::remove_reference_t<decltype(field)>>(f.integer(key, int64_t(field)));
            },
            [access](const FitSettings& s) { return json(access(s)); }};
}
template <class Access>
SettingField number_field(std::string_view key, Access access) {
    return {key, [key, access](const Fields& f, FitSettings& s) { access(s) = f.number(key, access(s)); },
            [access](const FitSettings& s) { return json(access(s)); }};
}
template <class Access>
SettingField boolean_field(std::string_view key, Access access) {
    return {key, [key, access](const Fields& f, FitSettings& s) { access(s) = f.boolean(key, access(s)); },
            [access](const FitSettings& s) { return json(access(s)); }};
}
// A word option: its field an enum with a name (name_of) and a reader (parse).
template <class Access, class Name, class Parse>
SettingField word_field(std::string_view key, Access access, Name name_of, Parse parse) {
    return {key, [=](const Fields& f, FitSettings& s) { access(s) = chosen(parse(f.word(key, name_of(access(s)))), key); },
            [=](const FitSettings& s) { return json(std::string(name_of(access(s)))); }};
}

const std::vector<SettingField>& setting_fields() {
    static const std::vector<SettingField> fields = [] {
        std::vector<SettingField> f = {
            integer_field("lobes", [](auto& s) -> auto& { return s.fit.shape.lobes; }),
            integer_field("modes", [](auto& s) -> auto& { return s.fit.shape.modes; }),
            word_field("reparam", [](auto& s) -> auto& { return s.fit.shape.reparam; }, reparam_name, parse_reparam),
            integer_field("finest_level", [](auto& s) -> auto& { return s.fit.finest_level; }),
            integer_field("coarsest_level", [](auto& s) -> auto& { return s.fit.coarsest_level; }),
            integer_field("iterations", [](auto& s) -> auto& { return s.fit.iterations; }),
            integer_field("coarsest_iterations", [](auto& s) -> auto& { return s.fit.coarsest_iterations; }),
            integer_field("angle_warmup", [](auto& s) -> auto& { return s.fit.angle_warmup; }),
            integer_field("subsample_iterations", [](auto& s) -> auto& { return s.fit.subsample_iterations; }),
            number_field("subsample_fraction", [](auto& s) -> auto& { return s.fit.subsample_fraction; }),
            integer_field("em_iterations", [](auto& s) -> auto& { return s.fit.em_iterations; }),
            boolean_field("variable_projection", [](auto& s) -> auto& { return s.fit.variable_projection; }),
            boolean_field("halfway_guard", [](auto& s) -> auto& { return s.fit.halfway_guard; }),
            number_field("c_mip", [](auto& s) -> auto& { return s.fit.c_mip; }),
            number_field("c_smooth", [](auto& s) -> auto& { return s.fit.c_smooth; }),
            number_field("holdout", [](auto& s) -> auto& { return s.fit.holdout; }),
            number_field("target_rms", [](auto& s) -> auto& { return s.fit.target_rms; }),
            number_field("prune_rms", [](auto& s) -> auto& { return s.fit.prune_rms; }),
            number_field("max_light_angle", [](auto& s) -> auto& { return s.max_light_angle; }),
            number_field("max_view_angle", [](auto& s) -> auto& { return s.max_view_angle; }),
            word_field("precision", [](auto& s) -> auto& { return s.store.precision; }, precision_name, parse_precision),
            word_field("model_precision", [](auto& s) -> auto& { return s.model_precision; }, precision_name, parse_precision),
            integer_field("tile", [](auto& s) -> auto& { return s.store.tile_size; }),
            {"srgb",
             [](const Fields& read, FitSettings& s) {
                 s.decode = read.boolean("srgb", s.decode == Decode::srgb) ? Decode::srgb : Decode::stored;
             },
             [](const FitSettings& s) { return json(s.decode == Decode::srgb); }},
            word_field("color_space", [](auto& s) -> auto& { return s.colours; }, colours_name, parse_colours),
        };
        // The table's options and these are the same set: an option added to one and not the other
        // fails every read at once, not silently.
        for (const FitOption& option : fit_options())
            if (std::none_of(f.begin(), f.end(), [&](const SettingField& field) { return field.key == option.key; }))
                throw std::logic_error(cat("fit_settings.cpp binds no field to the fit option '", option.key, "'"));
        if (f.size() != fit_options().size()) throw std::logic_error("fit_settings.cpp binds an option the fit option table does not have");
        return f;
    }();
    return fields;
}

}  // namespace

DatasetOptions dataset_options(const FitSettings& settings) {
    DatasetOptions options;
    options.decode = settings.decode;
    options.colours = settings.colours;
    return options;
}

FitSettings fit_settings_from_json(const json& options) {
    FitSettings spec;  // the library's defaults
    const Fields fields(options);
    for (const SettingField& field : setting_fields()) field.read(fields, spec);
    return spec;
}

json fit_settings_json(const FitSettings& spec) {
    json out = json::object();
    for (const SettingField& field : setting_fields()) out[std::string(field.key)] = field.write(spec);
    return out;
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
