// The fit options, defined once: btf-fit's flags, the JSON keys of a job's options on the server
// (POST /v1/jobs, "options"; proto/openapi.yaml's FitOptions) and btf-client submit's flags are all
// read through this table. For each option: its JSON key, its flag, its kind (integer, real number,
// boolean switch or a word from a list), the values it accepts, its default as text and its help.
//
// The table states what a value may be; what it means stays with its readers (compute/fit/fit_settings.cpp
// maps keys onto btf::FitOptions, whose defaults are the authority; the tests check that the defaults
// here equal them). Options that only make sense for a local fit (btf-fit's -o, --checkpoint,
// --resume, --device, --cache) are not here.
//
// Dependency-free (the standard library and shaders/srbf_layout.h), so that the thin client links it
// without the fitter.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>

namespace btf {

enum class FitOptionKind {
    integer,  // a whole number in [min, max]
    number,   // a finite real number in the interval from min to max, open at either end as marked
    boolean,  // a switch: on the command line the flag alone, which sets the value flag_sets
    word,     // one of `choices`
};

struct FitOption {
    std::string_view key;      // the JSON key: "finest_level"
    std::string_view flag;     // the command-line flag: "--finest-level"
    std::string_view metavar;  // the flag's argument in help: "L" ("" for switches)
    FitOptionKind kind = FitOptionKind::integer;
    double min = 0, max = 0;                 // integer and number: the bounds (max may be infinity)
    bool min_open = false, max_open = false; // number: whether a bound itself is excluded
    std::span<const std::string_view> choices;  // word: the values accepted
    bool flag_sets = true;                   // boolean: the value the flag's presence gives
    std::string_view default_text;           // the default, as text: "20", "1e-5", "optimal", "true"
    std::string_view help;                   // one sentence; help_text() adds the range and the default

    // What a value must be, for messages that read "<name> must be <requirement>, got <value>":
    // "an integer in 1..64", "a number in [0, 1)", "true or false", "fp16 or fp32",
    // "one of optimal, halfway, mirror".
    std::string requirement() const;
    // The help sentence with what the value may be and its default: "SRBF lobes per texel (1..64; default 20)".
    std::string help_text() const;
    bool accepts_integer(int64_t value) const;        // integer options
    bool accepts_number(double value) const;          // number options: finite and within the bounds
    bool accepts_word(std::string_view value) const;  // word options
};

// Every option, in the order help lists them.
std::span<const FitOption> fit_options();
// The option with this JSON key or flag ("--lobes"); nullptr when there is none.
const FitOption* find_fit_option(std::string_view key);
const FitOption* find_fit_option_by_flag(std::string_view flag);
// Every key, comma-separated, for the message about an unknown one.
std::string fit_option_keys();

// An option's value: integer options hold int64_t, number options double, switches bool, words std::string.
using FitOptionValue = std::variant<int64_t, double, bool, std::string>;

// Reads a flag's argument as btf-fit reads it: integers and real numbers as a whole token with
// std::from_chars (correctly rounded, so the same decimal text gives the same double as the server's
// JSON parser), words as they are, switches as "true" or "false". nullopt when the text is not a
// value of the option's kind or is outside its range (option.requirement() says what it must be).
std::optional<FitOptionValue> parse_fit_option_text(const FitOption& option, std::string_view text);

}  // namespace btf
