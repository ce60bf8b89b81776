// Every program's command line: btf-fit, btf-ingest, btf-synth, btf-shard, btf-devices, btf-server
// and each btf-client command read their arguments through CommandLine (CLI11 underneath), so that
// every program takes its options alike and every --help and every refusal looks alike:
//   - "--flag VALUE" and "--flag=VALUE"; a switch takes no value ("--watch=yes" is refused); the last
//     of an option given twice counts;
//   - -h/--help prints "usage: COMMAND ...", the description, the arguments and the options (each
//     help wrapped under its flag) on stdout, and the program exits 0; --version anywhere prints
//     "PROGRAM VERSION (commit ...)" (base/version.h) and exits 0, before anything else is read;
//   - a bad command line throws UsageError in the project's words ("unknown option --lobez",
//     "--server needs a value", "--tile must be an integer in 1..4096, got \"x\""), which run_main
//     prints as "PROGRAM: error: WHAT (see COMMAND --help)" with exit status 2.
// CLI11 stays behind this header (it is a large header-only library, compiled once here).
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "base/error.h"
#include "base/parse.h"

namespace btf {

struct FitOption;

// A command line that is wrong: exit status 2, pointing at the command's --help.
class UsageError : public Error {
public:
    using Error::Error;
};

// Runs a program's body: its return value is the exit status; a UsageError is printed as
// "PROGRAM: error: WHAT (see COMMAND --help)" and exits 2, a Cancelled (Ctrl-C, SIGTERM) as
// "interrupted" with 130 (128 + SIGINT, as a shell reports it), any other exception as
// "PROGRAM: error: WHAT" with 1. `command` is what the user typed before the options
// ("btf-client submit"); empty: the program itself.
int run_main(std::string_view program, const std::function<int()>& body, std::string_view command = {});

class CommandLine {
public:
    // `command` as the user types it ("btf-fit", "btf-shard plan", "btf-client submit"): its first
    // word is the program (for --version). `usage` follows it on the usage line ("[options]
    // DATASET -o MODEL.btfm"); `description` is a paragraph (its own line breaks kept).
    CommandLine(std::string command, std::string usage, std::string description);
    ~CommandLine();
    CommandLine(const CommandLine&) = delete;
    CommandLine& operator=(const CommandLine&) = delete;

    // The heading of the options added next in --help ("options" until called).
    void group(std::string heading);

    // "--flag METAVAR": `value` is set when given (keep its default otherwise). `flags` names the
    // option's spellings, short before long: "-o,--output". An empty `help` hides the option.
    void text(const std::string& flags, std::string& value, const std::string& metavar, const std::string& help);
    // A switch: `value` becomes true when given.
    void flag(const std::string& flags, bool& value, const std::string& help);
    // An integer or real option, checked against [min, max] once parsing is done: "--tile must be
    // an integer in 1..4096, got \"0\"".
    template <class T>
    void number(const std::string& flags, T& value, const std::string& metavar, T min, T max, const std::string& help);
    // The positional arguments, in order (their count is the caller's to check, with its own message).
    void positionals(const std::string& metavar, std::vector<std::string>& values, const std::string& help);
    // Text printed after the options.
    void footer(std::string text);

    // Reads argv[1..]. false: --help or --version was answered (exit 0); true: go on with the values.
    // Throws UsageError for a bad command line, after which none of the values is to be used.
    bool parse(int argc, const char* const* argv);
    // After parse: whether the option was on the command line (any spelling of `flags`).
    bool given(const std::string& flags) const;

    const std::string& command() const { return command_; }
    // The usage line and everything --help prints.
    std::string help() const;

private:
    std::string& scratch();  // a string that lives as long as this command line
    void check_after_parse(std::function<void()> check);
    static std::string long_name(const std::string& flags);

    struct Parser;
    std::string command_, program_;
    std::unique_ptr<Parser> parser_;
    std::deque<std::string> scratch_;
    std::vector<std::function<void()>> checks_;
};

// The words of a number's range in messages: "an integer in 1..64", "an integer of at least 2",
// "a number in [0, 1]".
std::string number_requirement(bool integer, double min, double max);

template <class T>
void CommandLine::number(const std::string& flags, T& value, const std::string& metavar, T min, T max, const std::string& help) {
    static_assert(std::is_arithmetic_v<T>);
    std::string& given_text = scratch();
    text(flags, given_text, metavar, help);
    check_after_parse([this, flags, &given_text, &value, min, max, name = long_name(flags)] {
        if (!given(flags)) return;
        const std::optional<T> parsed = parse_number<T>(given_text);
        if (!parsed || !(*parsed >= min && *parsed <= max))  // NaN too
            throw UsageError(cat(name, " must be ", number_requirement(std::is_integral_v<T>, double(min), double(max)), ", got \"",
                                 given_text, "\""));
        value = *parsed;
    });
}

// The fit options of the table (options/fit_option_table.h) as flags of a command line, under
// their own heading: btf-fit's, btf-shard plan's and btf-client submit's. Values are kept as text
// and read as the table reads text, so that "--c-mip 1e-5" is exactly FitOptions' 1e-5.
class FitOptionFlags {
public:
    FitOptionFlags(CommandLine& command_line, std::string heading);
    // After parse: the options given on the command line as settings JSON under their keys (those
    // not given are left to the reader's defaults, which the table's equal); a value the table
    // refuses is a UsageError naming the flag ("--lobes must be an integer in 1..64, got \"0\"").
    nlohmann::json values() const;

private:
    struct Entry {
        const FitOption* option;
        std::string text;
        bool set = false;
    };
    const CommandLine& command_line_;
    std::deque<Entry> entries_;
};

}  // namespace btf
