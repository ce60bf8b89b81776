// CommandLine (compute/command_line/command_line.h): every program's options are taken, refused and
// explained alike. The programs' own tests check their messages end to end; these pin the shared
// rules, including the CLI11 messages that are put in the project's words.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "command_line/command_line.h"
#include "options/fit_option_table.h"

namespace btf {
namespace {

using ::testing::HasSubstr;

struct Parsed {
    bool go_on = false;
    std::string refusal;  // the UsageError's message, empty when none
};

// A small command with one option of each kind, parsed from `args`.
struct Example {
    std::string name = "default", output;
    bool watch = false;
    int tile = 32;
    double fraction = 0.5;
    std::vector<std::string> positional;
    CommandLine line{"btf-example run", "[options] DATASET", "Does something with DATASET."};

    Example() {
        line.positionals("DATASET", positional, "the dataset");
        line.text("--name", name, "NAME", "a name");
        line.text("-o,--output", output, "FILE", "where it goes");
        line.flag("--watch", watch, "follow it");
        line.number("--tile", tile, "N", 1, 4096, "tile edge");
        line.number("--fraction", fraction, "F", 0.0, 1.0, "a share");
    }

    Parsed parse(std::vector<std::string> args) {
        std::vector<const char*> argv{"btf-example"};
        for (const std::string& a : args) argv.push_back(a.c_str());
        try {
            return {line.parse(int(argv.size()), argv.data()), ""};
        } catch (const UsageError& e) {
            return {false, e.what()};
        }
    }
};

TEST(CommandLine, ReadsEveryKindOfOptionInBothSpellings) {
    Example e;
    const Parsed p = e.parse({"data", "--name=x", "-o", "out.btfm", "--watch", "--tile", "8", "--fraction=0.25"});
    ASSERT_TRUE(p.go_on) << p.refusal;
    EXPECT_EQ(e.positional, std::vector<std::string>{"data"});
    EXPECT_EQ(e.name, "x");
    EXPECT_EQ(e.output, "out.btfm");
    EXPECT_TRUE(e.watch);
    EXPECT_EQ(e.tile, 8);
    EXPECT_EQ(e.fraction, 0.25);
    EXPECT_TRUE(e.line.given("--tile"));
    EXPECT_TRUE(e.line.given("-o,--output"));

    Example defaults;
    ASSERT_TRUE(defaults.parse({"a", "b", "--tile", "2", "--tile", "3", "--output", "y"}).go_on);
    EXPECT_EQ(defaults.positional, (std::vector<std::string>{"a", "b"}));  // the caller checks the count
    EXPECT_EQ(defaults.tile, 3);  // the last one given counts
    EXPECT_EQ(defaults.name, "default");
    EXPECT_FALSE(defaults.watch);
    EXPECT_FALSE(defaults.line.given("--name"));
    EXPECT_EQ(defaults.output, "y");
}

TEST(CommandLine, RefusalsNameTheArgumentInTheProjectsWords) {
    const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
        {{"--lobez", "3"}, "unknown option --lobez"},
        {{"--lobez=3"}, "unknown option --lobez"},
        {{"--name"}, "--name needs a value"},
        {{"--watch=yes"}, "--watch takes no value"},
        {{"--tile", "0"}, "--tile must be an integer in 1..4096, got \"0\""},
        {{"--tile", "8x"}, "--tile must be an integer in 1..4096, got \"8x\""},
        {{"--tile="}, "--tile needs a value"},
        {{"--fraction", "1.5"}, "--fraction must be a number in [0, 1], got \"1.5\""},
        {{"--fraction", "nan"}, "--fraction must be a number in [0, 1], got \"nan\""},
    };
    for (const auto& [args, message] : cases) {
        Example e;
        const Parsed p = e.parse(args);
        EXPECT_FALSE(p.go_on) << args.front();
        EXPECT_EQ(p.refusal, message) << args.front();
    }
    EXPECT_EQ(number_requirement(true, 2, 9.3e18), "an integer of at least 2");
}

TEST(CommandLine, HelpListsUsageDescriptionArgumentsAndOptionsWrapped) {
    Example e;
    const std::string long_help(300, 'w');
    std::string hidden;
    e.line.text("--old-name", hidden, "X", "");  // hidden: still read
    e.line.group("more options");
    std::string more;
    e.line.text("--a-very-long-option-name-indeed", more, "VALUE", "words " + std::string("and more words ") + "to wrap " + "x");
    const std::string help = e.line.help();
    EXPECT_TRUE(help.starts_with("usage: btf-example run [options] DATASET\n\nDoes something with DATASET.\n")) << help;
    EXPECT_THAT(help, HasSubstr("\narguments:\n  DATASET"));
    EXPECT_THAT(help, HasSubstr("\noptions:\n"));
    EXPECT_THAT(help, HasSubstr("  -o, --output FILE         where it goes\n"));
    EXPECT_THAT(help, HasSubstr("  --watch                   follow it\n"));
    EXPECT_THAT(help, HasSubstr("  --version"));
    EXPECT_THAT(help, HasSubstr("  -h, --help"));
    EXPECT_THAT(help, HasSubstr("\nmore options:\n  --a-very-long-option-name-indeed VALUE\n                            words"));
    EXPECT_THAT(help, ::testing::Not(HasSubstr("--old-name")));
    for (std::size_t start = 0, end; start < help.size(); start = end + 1) {
        end = help.find('\n', start);
        EXPECT_LE(end - start, 110u) << help.substr(start, end - start);
    }
    ASSERT_TRUE(e.parse({"--old-name", "y"}).go_on);
    EXPECT_EQ(hidden, "y");
    testing::internal::CaptureStdout();
    const Parsed asked = e.parse({"x", "--help"});
    EXPECT_EQ(testing::internal::GetCapturedStdout(), help);
    EXPECT_FALSE(asked.go_on);
    EXPECT_TRUE(asked.refusal.empty());
}

TEST(CommandLine, FitOptionsComeFromTheTableAndOnlyThoseGivenAreSent) {
    std::vector<std::string> positional;
    CommandLine line("btf-example", "DATASET", "");
    line.positionals("DATASET", positional, "the dataset");
    const FitOptionFlags fit(line, "fit options");
    const std::vector<const char*> argv{"btf-example", "d", "--lobes", "7", "--c-mip=1e-5", "--no-varpro", "--reparam", "halfway"};
    ASSERT_TRUE(line.parse(int(argv.size()), argv.data()));
    const nlohmann::json values = fit.values();
    EXPECT_EQ(values, nlohmann::json::parse(R"({"lobes": 7, "c_mip": 1e-5, "variable_projection": false, "reparam": "halfway"})")) << values.dump();
    EXPECT_EQ(values.at("c_mip").get<double>(), 1e-5);  // the same double as the table's default text gives
    const std::string help = line.help();
    for (const FitOption& o : fit_options()) EXPECT_THAT(help, HasSubstr(std::string(o.flag))) << o.flag;
    EXPECT_THAT(help, HasSubstr("\nfit options:\n"));

    CommandLine bad("btf-example", "", "");
    const FitOptionFlags bad_fit(bad, "fit options");
    const std::vector<const char*> bad_argv{"btf-example", "--lobes", "0"};
    ASSERT_TRUE(bad.parse(int(bad_argv.size()), bad_argv.data()));
    try {
        (void)bad_fit.values();
        ADD_FAILURE() << "--lobes 0 was taken";
    } catch (const UsageError& e) {
        EXPECT_STREQ(e.what(), "--lobes must be an integer in 1..64, got \"0\"");
    }
}

TEST(CommandLine, RunMainGivesEachKindOfEndItsStatus) {
    testing::internal::CaptureStderr();
    EXPECT_EQ(run_main("btf-example", [] { return 0; }), 0);
    EXPECT_EQ(run_main("btf-example", [] { return 3; }), 3);
    EXPECT_EQ(run_main("btf-example", []() -> int { throw UsageError("which job?"); }, "btf-example status"), 2);
    EXPECT_EQ(run_main("btf-example", []() -> int { throw Error("no such file"); }), 1);
    EXPECT_EQ(run_main("btf-example", []() -> int { throw Cancelled(); }), 130);
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_THAT(err, HasSubstr("btf-example: error: which job? (see btf-example status --help)\n"));
    EXPECT_THAT(err, HasSubstr("btf-example: error: no such file\n"));
    EXPECT_THAT(err, HasSubstr("btf-example: interrupted; nothing partial was kept\n"));
}

}  // namespace
}  // namespace btf
