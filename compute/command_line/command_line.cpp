#include "command_line/command_line.h"

#include <cmath>
#include <cstdio>
#include <exception>
#include <sstream>
#include <variant>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "base/version.h"
#include "options/fit_option_table.h"

namespace btf {
namespace {

constexpr std::size_t kHelpIndent = 28, kHelpWidth = 110;

// "  NAME", then `help` wrapped at kHelpWidth with every line under the first indented to kHelpIndent
// (NAME longer than that: the help starts on the next line).
std::string help_entry(const std::string& name, const std::string& help) {
    std::string out = "  " + name;
    if (help.empty()) return out + "\n";
    if (out.size() + 1 > kHelpIndent) out += "\n";
    std::size_t column = out.size() - (out.rfind('\n') == std::string::npos ? 0 : out.rfind('\n') + 1);
    out.append(kHelpIndent - std::min(column, kHelpIndent), ' ');
    column = std::max(column, kHelpIndent);
    bool line_start = true;
    for (std::size_t at = 0; at < help.size();) {
        std::size_t end = help.find_first_of(" \n", at);
        if (end == std::string::npos) end = help.size();
        const std::string word = help.substr(at, end - at);
        if (!line_start && column + 1 + word.size() > kHelpWidth) {
            out += "\n" + std::string(kHelpIndent, ' ');
            column = kHelpIndent;
            line_start = true;
        }
        if (!line_start) {
            out += ' ';
            ++column;
        }
        out += word;
        column += word.size();
        line_start = false;
        if (end < help.size() && help[end] == '\n') {  // the help's own line breaks are kept
            out += "\n" + std::string(kHelpIndent, ' ');
            column = kHelpIndent;
            line_start = true;
        }
        at = end + 1;
    }
    return out + "\n";
}

// --help in the project's layout: the usage line first, then the description, the arguments and
// each group of options.
class HelpFormatter : public CLI::Formatter {
public:
    HelpFormatter(std::string command, std::string usage) : command_(std::move(command)), usage_(std::move(usage)) {}

    std::string make_help(const CLI::App* app, std::string, CLI::AppFormatMode) const override {
        std::ostringstream out;
        out << "usage: " << command_ << (usage_.empty() ? "" : " " + usage_) << "\n";
        if (!app->get_description().empty()) out << "\n" << app->get_description() << "\n";
        const auto positionals = app->get_options([](const CLI::Option* o) { return o->get_positional() && !o->get_group().empty(); });
        if (!positionals.empty()) {
            out << "\narguments:\n";
            for (const CLI::Option* o : positionals) out << make_option(o, true);
        }
        for (const std::string& group : app->get_groups()) {
            const auto options = app->get_options([&](const CLI::Option* o) { return o->nonpositional() && o->get_group() == group; });
            if (group.empty() || options.empty()) continue;
            out << "\n" << group << ":\n";
            for (const CLI::Option* o : options) out << make_option(o, false);
        }
        if (!app->get_footer().empty()) out << "\n" << app->get_footer() << "\n";
        return out.str();
    }

    std::string make_option(const CLI::Option* o, bool positional) const override {
        std::string name;
        if (positional) {
            name = o->get_type_name();
        } else {
            for (const std::string& s : o->get_snames()) name += (name.empty() ? "-" : ", -") + s;
            for (const std::string& l : o->get_lnames()) name += (name.empty() ? "--" : ", --") + l;
            if (o->get_type_size_max() > 0 && !o->get_type_name().empty()) name += " " + o->get_type_name();
        }
        return help_entry(name, o->get_description());
    }

private:
    std::string command_, usage_;
};

// A CLI11 refusal in the project's words: CLI11's own ("The following argument was not expected")
// read like another program's. Matched on the messages CLI11 2.1 builds (Error.hpp); tests pin each.
std::string usage_message(const CLI::ParseError& e) {
    const std::string what = e.what();
    if (dynamic_cast<const CLI::ArgumentMismatch*>(&e)) {
        constexpr std::string_view override_tail = " was given a disallowed flag override";
        if (what.ends_with(override_tail)) return "--" + what.substr(0, what.size() - override_tail.size()) + " takes no value";
        if (what.ends_with(" missing") && what.find(':') != std::string::npos) return what.substr(0, what.find(':')) + " needs a value";
    }
    return what;
}

}  // namespace

struct CommandLine::Parser {
    CLI::App app;
    std::string group = "options";
    bool version = false;  // never true after parse: print_version_if_asked answers it first
};

int run_main(std::string_view program, const std::function<int()>& body, std::string_view command) {
    const std::string name(program), hint(command.empty() ? program : command);
    try {
        return body();
    } catch (const UsageError& e) {
        std::fflush(stdout);
        std::fprintf(stderr, "%s: error: %s (see %s --help)\n", name.c_str(), e.what(), hint.c_str());
        return 2;
    } catch (const Cancelled&) {
        std::fflush(stdout);
        std::fprintf(stderr, "\n%s: interrupted; nothing partial was kept\n", name.c_str());
        return 130;
    } catch (const std::exception& e) {
        std::fflush(stdout);
        std::fprintf(stderr, "%s: error: %s\n", name.c_str(), e.what());
        return 1;
    }
}

CommandLine::CommandLine(std::string command, std::string usage, std::string description)
    : command_(std::move(command)), program_(command_.substr(0, command_.find(' '))), parser_(std::make_unique<Parser>()) {
    CLI::App& app = parser_->app;
    app.description(std::move(description));
    app.name(command_);
    app.formatter(std::make_shared<HelpFormatter>(command_, std::move(usage)));
    app.allow_extras();  // unknown options come back in remaining(), to be named in our words
    app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast)->group("options");
    app.set_help_flag("-h,--help", "Print this help and exit");
    // Answered by parse() before CLI11 reads anything (base/version.h); listed here for --help.
    app.add_flag("--version", parser_->version, "Print the version and the commit it was built from, and exit");
}

CommandLine::~CommandLine() = default;

void CommandLine::group(std::string heading) { parser_->group = std::move(heading); }

void CommandLine::text(const std::string& flags, std::string& value, const std::string& metavar, const std::string& help) {
    CLI::Option* o = parser_->app.add_option(flags, value, help)->type_name(metavar);
    o->group(help.empty() ? std::string() : parser_->group);
}

void CommandLine::flag(const std::string& flags, bool& value, const std::string& help) {
    CLI::Option* o = parser_->app.add_flag(flags, value, help)->disable_flag_override();
    o->group(help.empty() ? std::string() : parser_->group);
}

void CommandLine::positionals(const std::string& metavar, std::vector<std::string>& values, const std::string& help) {
    parser_->app.add_option(metavar, values, help)->type_name(metavar)->group("arguments")->multi_option_policy(CLI::MultiOptionPolicy::Throw);
}

void CommandLine::footer(std::string text) { parser_->app.footer(std::move(text)); }

std::string& CommandLine::scratch() { return scratch_.emplace_back(); }

void CommandLine::check_after_parse(std::function<void()> check) { checks_.push_back(std::move(check)); }

std::string CommandLine::long_name(const std::string& flags) {
    const std::size_t start = flags.rfind(',') == std::string::npos ? 0 : flags.rfind(',') + 1;
    return flags.substr(start);
}

bool CommandLine::parse(int argc, const char* const* argv) {
    if (print_version_if_asked(program_, argc, argv)) return false;
    CLI::App& app = parser_->app;
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp&) {
        std::fputs(help().c_str(), stdout);
        return false;
    } catch (const CLI::ParseError& e) {
        throw UsageError(usage_message(e));
    }
    if (const std::vector<std::string> extra = app.remaining(); !extra.empty()) {
        const std::string& arg = extra.front();
        if (arg.starts_with("-") && arg != "-") throw UsageError("unknown option " + arg.substr(0, arg.find('=')));
        throw UsageError("unexpected argument \"" + arg + "\"");
    }
    for (const auto& check : checks_) check();
    return true;
}

bool CommandLine::given(const std::string& flags) const {
    const CLI::Option* o = parser_->app.get_option_no_throw(long_name(flags));
    return o && o->count() > 0;
}

std::string CommandLine::help() const { return parser_->app.help(); }

std::string number_requirement(bool integer, double min, double max) {
    auto text = [&](double x) { return integer ? cat(std::llround(x)) : cat(x); };
    const bool unbounded = max >= 9.2e18;  // the largest int64_t or more: "at least"
    if (!integer && unbounded && min <= -1e300) return "a number";
    if (integer) return unbounded ? cat("an integer of at least ", text(min)) : cat("an integer in ", text(min), "..", text(max));
    return unbounded ? cat("a number of at least ", text(min)) : cat("a number in [", text(min), ", ", text(max), "]");
}

FitOptionFlags::FitOptionFlags(CommandLine& command_line, std::string heading) : command_line_(command_line) {
    command_line.group(std::move(heading));
    for (const FitOption& o : fit_options()) {
        Entry& entry = entries_.emplace_back(Entry{&o, {}, false});
        if (o.kind == FitOptionKind::boolean) command_line.flag(std::string(o.flag), entry.set, o.help_text());
        else command_line.text(std::string(o.flag), entry.text, std::string(o.metavar), o.help_text());
    }
    command_line.group("options");
}

nlohmann::json FitOptionFlags::values() const {
    nlohmann::json settings = nlohmann::json::object();
    for (const Entry& e : entries_) {
        const FitOption& o = *e.option;
        if (o.kind == FitOptionKind::boolean) {
            if (e.set) settings[std::string(o.key)] = o.flag_sets;
            continue;
        }
        if (!command_line_.given(std::string(o.flag))) continue;
        const auto value = parse_fit_option_text(o, e.text);
        if (!value) throw UsageError(cat(o.flag, " must be ", o.requirement(), ", got \"", e.text, "\""));
        // Real numbers travel as doubles: JSON's text of one reads back as the same double (the
        // server's parser, like from_chars here, rounds correctly).
        settings[std::string(o.key)] = std::visit([](const auto& v) { return nlohmann::json(v); }, *value);
    }
    return settings;
}

}  // namespace btf
