// btf-client's job commands end to end: the real btf-client binary, run as a user runs it, against the
// real btf-server on a free loopback port. A dataset folder submitted with btf-fit's options and
// watched to the end gives, downloaded, btf-fit's model bit for bit; an interrupted download resumes
// and a corrupt one is caught; the token comes from each of its places; failures say what is wrong.
// Also the pieces that need no server: the fit option table against its readers and the OpenAPI
// document, and the event-stream parser.
#include <atomic>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <regex>
#include <sstream>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "options/fit_option_table.h"
#include "jobs/event_stream.h"
#include "base/job_state.h"
#include "fit/fit_settings.h"
#include "model/precision.h"
#include "server_process.h"
#include "model/srbf_model.h"
#include "test_support.h"
#include "ubo2014_writer.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;
using ::testing::Not;
using test::read_file;
using test::ServerProcess;
using test::sha256_hex;

const std::vector<Angles> kLights = {{0, 0}, {30, 0}, {30, 120}, {45, 240}, {60, 60}};
const std::vector<Angles> kViews = {{0, 0}, {30, 180}, {60, 90}};
// As in server_test: values that are not exact in binary, which btf-fit and the server must read as
// the same doubles (here through btf-client's flags and JSON).
const std::string kFitArgs = " --lobes 3 --modes 2 --iterations 20 --subsample-iterations 10 --c-mip 2e-5 --c-smooth 3e-6 --prune-rms 1e-4";

struct ClientRun {
    int exit_code = -1;
    std::string out, err;
    std::string all() const { return out + err; }
};

// Runs btf-client with `args` (shell words) and the environment a test gives it: no BTF_SERVER or
// BTF_TOKEN and an empty config folder unless `env` sets them ("NAME=value ..."). stdout and stderr apart.
ClientRun run_client(const test::TempDir& dir, const std::string& args, const std::string& env = "") {
    static std::atomic<int> runs{0};
    const fs::path err = dir / ("client-stderr-" + std::to_string(runs++));
    const auto r = test::run_command("(env -u BTF_SERVER -u BTF_TOKEN XDG_CONFIG_HOME='" + (dir / "no-config").string() + "' " + env +
                                     " timeout 300 '" BTF_CLIENT_BINARY "' " + args + " 2>'" + err.string() + "')");
    return {r.exit_code, r.output, read_file(err)};
}

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

// The first line of stdout: what submit prints, the job's id.
std::string first_line(const std::string& text) { return text.substr(0, text.find('\n')); }

TEST(ClientJobs, SubmitWatchDownloadEqualsBtfFit) {
    test::TempDir dir;
    test::write_bonn_dataset(dir / "small", kLights, kViews, 4, 4, PixelFormat::uint16, test::test_pattern);
    ServerProcess server(dir / "data");
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    const std::string at = " --server " + server.url() + " --token-file " + quoted(dir / "data" / "token");

    // A folder: packed, uploaded with its digest, fitted, followed to the end on the event stream.
    const ClientRun submitted = run_client(dir, "submit " + quoted(dir / "small") + kFitArgs + " --watch" + at);
    ASSERT_EQ(submitted.exit_code, 0) << submitted.all() << server.log();
    const std::string id = first_line(submitted.out);
    EXPECT_TRUE(std::regex_match(id, std::regex("[0-9a-f]{32}"))) << submitted.out;
    EXPECT_EQ(submitted.out, id + "\n");  // stdout is the id alone, for scripts
    EXPECT_THAT(submitted.err, HasSubstr("job " + id + " succeeded"));
    EXPECT_THAT(submitted.err, HasSubstr("upload"));

    // The same folder again: the same bytes (the packing is deterministic), not uploaded twice.
    const ClientRun again = run_client(dir, "submit " + quoted(dir / "small") + " --lobes 2 --iterations 2" + at);
    ASSERT_EQ(again.exit_code, 0) << again.all();
    EXPECT_THAT(again.err, HasSubstr("on the server already"));
    EXPECT_THAT(again.err, Not(HasSubstr("upload")));
    const std::string second_id = first_line(again.out);

    // status and list, for people and as JSON.
    const ClientRun status = run_client(dir, "status " + id + at);
    ASSERT_EQ(status.exit_code, 0) << status.all();
    EXPECT_THAT(status.out, HasSubstr("succeeded"));
    EXPECT_THAT(status.out, HasSubstr("lobes 3"));
    EXPECT_THAT(status.out, HasSubstr("c_mip 2e-05"));
    EXPECT_THAT(status.out, Not(HasSubstr("tile 32")));  // defaults are not listed
    const ClientRun status_json = run_client(dir, "status --json " + id + at);
    ASSERT_EQ(status_json.exit_code, 0) << status_json.all();
    const json job = json::parse(status_json.out);
    ASSERT_EQ(job.at("state"), "succeeded");
    EXPECT_EQ(job.at("options").at("c_mip").get<double>(), 2e-5);
    EXPECT_EQ(job.at("options").at("c_smooth").get<double>(), 3e-6);
    const std::string sha = job.at("result").at("model").at("sha256");
    const std::string dataset_id = job.at("dataset");
    const ClientRun listed = run_client(dir, "list" + at);
    ASSERT_EQ(listed.exit_code, 0) << listed.all();
    EXPECT_THAT(listed.out, HasSubstr(id));
    EXPECT_THAT(listed.out, HasSubstr(second_id));
    EXPECT_THAT(listed.out, HasSubstr("succeeded"));
    EXPECT_THAT(listed.out, HasSubstr("small (" + dataset_id.substr(0, 8) + ")")) << "datasets are listed by their names";
    const ClientRun listed_json = run_client(dir, "list --json" + at);
    ASSERT_EQ(listed_json.exit_code, 0) << listed_json.all();
    EXPECT_EQ(json::parse(listed_json.out).at("jobs").size(), 2u);

    // The download: the server's model (its SHA-256), and btf-fit's for the same options on the same
    // bytes (under the dataset's name on the server: the model records it).
    const ClientRun downloaded = run_client(dir, "download " + id + " -o " + quoted(dir / "model.btfm") + at);
    ASSERT_EQ(downloaded.exit_code, 0) << downloaded.all();
    const std::string model = read_file(dir / "model.btfm");
    EXPECT_EQ(sha256_hex(model), sha);
    EXPECT_FALSE(fs::exists(dir / "model.btfm.part"));
    // The upload kept the folder's name, and the model records it: btf-fit on the folder itself gives
    // the same file.
    const auto fit = test::run_command("'" + (test::cli_dir() / "btf-fit").string() + "' " + quoted(dir / "small") + " -o " +
                                       quoted(dir / "cli.btfm") + " --cache " + quoted(dir / "cache") + kFitArgs);
    ASSERT_EQ(fit.exit_code, 0) << fit.output;
    EXPECT_TRUE(read_file(dir / "cli.btfm") == model) << "the model through btf-client differs from btf-fit's";

    // An interrupted download resumes from its .part with a Range request.
    test::write_file(dir / "resumed.btfm.part", model.substr(0, model.size() / 2));
    const ClientRun resumed = run_client(dir, "download " + id + " --output=" + quoted(dir / "resumed.btfm") + at);
    ASSERT_EQ(resumed.exit_code, 0) << resumed.all();
    EXPECT_THAT(resumed.err, HasSubstr("resuming"));
    EXPECT_TRUE(read_file(dir / "resumed.btfm") == model);
    EXPECT_FALSE(fs::exists(dir / "resumed.btfm.part"));
    // A .part that is not the model's beginning: caught by the SHA-256, removed, nothing put in place.
    std::string corrupt = model.substr(0, model.size() / 2);
    corrupt[corrupt.size() / 2] = char(corrupt[corrupt.size() / 2] ^ 0x55);
    test::write_file(dir / "bad.btfm.part", corrupt);
    const ClientRun bad = run_client(dir, "download " + id + " -o " + quoted(dir / "bad.btfm") + at);
    EXPECT_EQ(bad.exit_code, 1) << bad.all();
    EXPECT_THAT(bad.err, HasSubstr("btf-client: error: the downloaded model's SHA-256 is"));
    EXPECT_THAT(bad.err, HasSubstr(sha));
    EXPECT_FALSE(fs::exists(dir / "bad.btfm"));
    EXPECT_FALSE(fs::exists(dir / "bad.btfm.part"));
    const ClientRun retried = run_client(dir, "download " + id + " -o " + quoted(dir / "bad.btfm") + at);
    ASSERT_EQ(retried.exit_code, 0) << retried.all();
    EXPECT_TRUE(read_file(dir / "bad.btfm") == model);

    // The token from each of its places, flags before the environment before the config file.
    const std::string token = server.token();
    test::write_file(dir / "wrong-token", std::string(64, '0') + "\n");
    const std::string url = " --server " + server.url();
    const ClientRun from_env = run_client(dir, "status " + id + url, "BTF_TOKEN=" + token);
    EXPECT_EQ(from_env.exit_code, 0) << from_env.all();
    fs::create_directories(dir / "config" / "btf");
    test::write_file(dir / "config" / "btf" / "token", token + "\n");
    test::write_file(dir / "config" / "btf" / "client.json", json{{"server", server.url()}, {"token_file", "token"}}.dump());
    const std::string config = "XDG_CONFIG_HOME=" + quoted(dir / "config");
    const ClientRun from_config = run_client(dir, "list", config);
    EXPECT_EQ(from_config.exit_code, 0) << from_config.all();
    EXPECT_THAT(from_config.out, HasSubstr(id));
    const ClientRun env_beats_config = run_client(dir, "list", config + " BTF_TOKEN=" + std::string(64, '1'));
    EXPECT_EQ(env_beats_config.exit_code, 1);
    EXPECT_THAT(env_beats_config.err, HasSubstr("btf-client: error: the bearer token is wrong (the token came from $BTF_TOKEN)"));
    const ClientRun flag_beats_env =
        run_client(dir, "list --token-file " + quoted(dir / "wrong-token"), config + " BTF_TOKEN=" + token);
    EXPECT_EQ(flag_beats_env.exit_code, 1);
    EXPECT_THAT(flag_beats_env.err, HasSubstr("btf-client: error: the bearer token is wrong (the token came from --token-file"));
    const ClientRun no_token = run_client(dir, "list" + url);
    EXPECT_EQ(no_token.exit_code, 1);
    EXPECT_THAT(no_token.err, HasSubstr("Authorization: Bearer"));
    EXPECT_THAT(no_token.err, HasSubstr("no token was given"));
    fs::create_directories(dir / "broken" / "btf");
    test::write_file(dir / "broken" / "btf" / "client.json", "{\"server\": ");
    const ClientRun broken_config = run_client(dir, "list", "XDG_CONFIG_HOME=" + quoted(dir / "broken"));
    EXPECT_EQ(broken_config.exit_code, 1);
    EXPECT_THAT(broken_config.err, HasSubstr((dir / "broken" / "btf" / "client.json").string() + ": not valid JSON"));

    // What the server refuses, in its words; what the client can check, before anything is sent.
    const ClientRun unknown = run_client(dir, "status " + std::string(32, 'f') + at);
    EXPECT_EQ(unknown.exit_code, 1);
    EXPECT_THAT(unknown.err, HasSubstr("btf-client: error: no job '" + std::string(32, 'f') + "'"));
    const ClientRun bad_lobes = run_client(dir, "submit " + quoted(dir / "small") + " --lobes 0" + at);
    EXPECT_EQ(bad_lobes.exit_code, 2);
    EXPECT_THAT(bad_lobes.err, HasSubstr("btf-client: error: --lobes must be an integer in 1..64, got \"0\""));
    const ClientRun bad_reparam = run_client(dir, "submit " + quoted(dir / "small") + " --reparam half" + at);
    EXPECT_EQ(bad_reparam.exit_code, 2);
    EXPECT_THAT(bad_reparam.err, HasSubstr("--reparam must be one of optimal, halfway, mirror"));
    const ClientRun bad_number = run_client(dir, "submit " + quoted(dir / "small") + " --c-mip 1e-5x" + at);
    EXPECT_EQ(bad_number.exit_code, 2);
    EXPECT_THAT(bad_number.err, HasSubstr("--c-mip must be a number in [0, inf), got \"1e-5x\""));
    const ClientRun unknown_option = run_client(dir, "submit " + quoted(dir / "small") + " --lobez 3" + at);
    EXPECT_EQ(unknown_option.exit_code, 2);
    EXPECT_THAT(unknown_option.err, HasSubstr("unknown option --lobez"));
    const ClientRun bad_level = run_client(dir, "submit " + quoted(dir / "small") + " --finest-level 5" + at);
    EXPECT_EQ(bad_level.exit_code, 1) << bad_level.all();
    EXPECT_THAT(bad_level.err, HasSubstr("btf-client: error: options.finest_level is 5, but the dataset of 4x4 texels has levels 0..2"));
    const ClientRun missing = run_client(dir, "submit " + quoted(dir / "nothing-here") + at);
    EXPECT_EQ(missing.exit_code, 1);
    EXPECT_THAT(missing.err, HasSubstr("no such file or folder"));
    const ClientRun cancel_done = run_client(dir, "cancel " + id + at);
    EXPECT_EQ(cancel_done.exit_code, 1);
    EXPECT_THAT(cancel_done.err, HasSubstr("btf-client: error: job " + id + " has already succeeded"));
    EXPECT_EQ(server.stop(), 0) << server.log();
}

// A UBO2014 .btf file goes up as it is (no packing) and fits to what btf-fit makes of it.
TEST(ClientJobs, SubmitsAUbo2014BtfFileAsItIs) {
    test::TempDir dir;
    test::Ubo2014Spec spec;
    spec.width = 6, spec.height = 6, spec.colour_model = 11;
    test::write_ubo2014(spec, dir / "felt.btf");
    ServerProcess server(dir / "data");
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    const std::string at = " --server " + server.url() + " --token-file " + quoted(dir / "data" / "token");
    const ClientRun submitted = run_client(dir, "submit " + quoted(dir / "felt.btf") + kFitArgs + " --watch" + at);
    ASSERT_EQ(submitted.exit_code, 0) << submitted.all() << server.log();
    const std::string id = first_line(submitted.out);
    EXPECT_THAT(submitted.err, HasSubstr("upload"));
    EXPECT_THAT(submitted.err, Not(HasSubstr("packing")));
    const ClientRun downloaded = run_client(dir, "download " + id + " -o " + quoted(dir / "model.btfm") + at);
    ASSERT_EQ(downloaded.exit_code, 0) << downloaded.all();
    const auto fit = test::run_command("'" + (test::cli_dir() / "btf-fit").string() + "' " + quoted(dir / "felt.btf") + " -o " +
                                       quoted(dir / "cli.btfm") + " --cache " + quoted(dir / "cache") + kFitArgs);
    ASSERT_EQ(fit.exit_code, 0) << fit.output;
    EXPECT_TRUE(read_file(dir / "cli.btfm") == read_file(dir / "model.btfm")) << "the model through btf-client differs from btf-fit's";
}

TEST(ClientJobs, CancelledJobEndsTheWatchWithExitOne) {
    test::TempDir dir;
    test::write_bonn_dataset(dir / "larger", kLights, kViews, 32, 32, PixelFormat::uint16, test::test_pattern);
    test::zip_folder(dir / "larger", dir / "larger.zip");
    ServerProcess server(dir / "data");
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    const std::string at = " --server " + server.url() + " --token-file " + quoted(dir / "data" / "token");
    // A .zip as it is, and a fit long enough to be cancelled while it runs.
    const ClientRun submitted = run_client(dir, "submit " + quoted(dir / "larger.zip") + " --tile 4 --iterations 400" + at);
    ASSERT_EQ(submitted.exit_code, 0) << submitted.all();
    const std::string id = first_line(submitted.out);

    // Two watchers, one on the event stream and one polling, both running when the job is cancelled.
    ClientRun streamed, polled;
    std::thread stream_watch([&] { streamed = run_client(dir, "watch " + id + at); });
    std::thread poll_watch([&] { polled = run_client(dir, "watch --poll " + id + at); });
    const json running = test::poll_job(server, id, [](const json& j) {
        return j.at("done").get<bool>() || (j.at("progress").is_object() && j.at("progress").value("done", 0.0) > 0);
    });
    std::this_thread::sleep_for(std::chrono::seconds(1));  // both watchers connected
    const ClientRun cancelled = run_client(dir, "cancel " + id + at);
    stream_watch.join();
    poll_watch.join();
    ASSERT_EQ(running.value("state", ""), "running") << running.dump(1);
    EXPECT_EQ(cancelled.exit_code, 0) << cancelled.all();
    EXPECT_THAT(cancelled.err, HasSubstr("asked to stop"));
    for (const ClientRun* w : {&streamed, &polled}) {
        EXPECT_EQ(w->exit_code, 1) << w->all();
        EXPECT_THAT(w->err, HasSubstr("btf-client: error: job " + id + " was cancelled at level"));
        EXPECT_THAT(w->err, HasSubstr("/6)"));  // it showed the levels' progress before
    }
    EXPECT_THAT(server.log(), HasSubstr("GET /v1/jobs/" + id + "/events -> 200"));  // the first watcher's stream
    // A job without a model: the server's reason, and no .part left behind.
    const ClientRun no_model = run_client(dir, "download " + id + " -o " + quoted(dir / "none.btfm") + at);
    EXPECT_EQ(no_model.exit_code, 1) << no_model.all();
    EXPECT_THAT(no_model.err, HasSubstr("btf-client: error: job " + id + " is cancelled: only a succeeded job has a model"));
    EXPECT_FALSE(fs::exists(dir / "none.btfm.part"));
    // The job's dataset was the zip's bytes as they are.
    const ClientRun status = run_client(dir, "status --json " + id + at);
    ASSERT_EQ(status.exit_code, 0) << status.all();
    EXPECT_EQ(json::parse(status.out).at("dataset"), sha256_hex(read_file(dir / "larger.zip")));
    EXPECT_EQ(json::parse(status.out).at("state"), "cancelled");
    // Deleted: not listed any more, its checkpoint gone from the server's folder.
    EXPECT_THAT(run_client(dir, "list" + at).out, HasSubstr(id));
    const ClientRun deleted = run_client(dir, "delete " + id + at);
    EXPECT_EQ(deleted.exit_code, 0) << deleted.all();
    EXPECT_THAT(deleted.err, HasSubstr("job " + id + " is deleted"));
    EXPECT_FALSE(fs::exists(dir / "data" / "jobs" / id));
    const ClientRun listed = run_client(dir, "list" + at);
    EXPECT_EQ(listed.exit_code, 0) << listed.all();
    EXPECT_THAT(listed.out, Not(HasSubstr(id)));
    const ClientRun again = run_client(dir, "delete " + id + at);
    EXPECT_EQ(again.exit_code, 1);
    EXPECT_THAT(again.err, HasSubstr("btf-client: error: no job '" + id + "'"));
}

TEST(ClientJobs, CommandLineAndConnectionErrorsAreClear) {
    test::TempDir dir;
    const ClientRun version = run_client(dir, "--version");
    EXPECT_EQ(version.exit_code, 0);
    EXPECT_THAT(version.out, ::testing::MatchesRegex("btf-client [0-9.]+ \\(commit [0-9a-z-]+\\)\n"));
    const int port = test::free_port();  // nothing listens there
    const std::string url = "http://127.0.0.1:" + std::to_string(port);
    const ClientRun down = run_client(dir, "list --server " + url);
    EXPECT_EQ(down.exit_code, 1);
    EXPECT_THAT(down.err, HasSubstr("btf-client: error: cannot connect to the server at " + url));
    const ClientRun down_env = run_client(dir, "status " + std::string(32, 'a'), "BTF_SERVER=127.0.0.1:" + std::to_string(port));
    EXPECT_EQ(down_env.exit_code, 1);
    EXPECT_THAT(down_env.err, HasSubstr(url));
    const ClientRun bad_url = run_client(dir, "list --server ftp://somewhere/else");
    EXPECT_EQ(bad_url.exit_code, 2);
    EXPECT_THAT(bad_url.err, HasSubstr("--server must be a URL like http://127.0.0.1:8080, got \"ftp://somewhere/else\""));
    const ClientRun bad_env = run_client(dir, "list", "BTF_SERVER=not/a/url");
    EXPECT_EQ(bad_env.exit_code, 1);
    EXPECT_THAT(bad_env.err, HasSubstr("$BTF_SERVER must be a URL"));
    const ClientRun no_id = run_client(dir, "status");
    EXPECT_EQ(no_id.exit_code, 2);
    EXPECT_THAT(no_id.err, HasSubstr("which job?"));
    EXPECT_THAT(no_id.err, HasSubstr("see btf-client status --help"));
    const ClientRun bad_id = run_client(dir, "watch ../datasets");
    EXPECT_EQ(bad_id.exit_code, 2);
    EXPECT_THAT(bad_id.err, HasSubstr("is not a job id"));
    const ClientRun no_output = run_client(dir, "download " + std::string(32, 'a'));
    EXPECT_EQ(no_output.exit_code, 2);
    EXPECT_THAT(no_output.err, HasSubstr("-o FILE"));
    const ClientRun switch_value = run_client(dir, "submit x --watch=yes");
    EXPECT_EQ(switch_value.exit_code, 2);
    EXPECT_THAT(switch_value.err, HasSubstr("--watch takes no value"));
    const ClientRun missing_token_file = run_client(dir, "list --token-file " + quoted(dir / "absent"));
    EXPECT_EQ(missing_token_file.exit_code, 1);
    EXPECT_THAT(missing_token_file.err, HasSubstr("cannot read the token file " + (dir / "absent").string()));
    for (const char* command : {"submit", "status", "watch", "cancel", "list", "download"}) {
        const ClientRun help = run_client(dir, std::string(command) + " --help");
        EXPECT_EQ(help.exit_code, 0) << command << help.all();
        EXPECT_THAT(help.out, HasSubstr(std::string("usage: btf-client ") + command)) << command;
        EXPECT_THAT(help.out, HasSubstr("--token-file FILE")) << command;
    }
    const ClientRun submit_help = run_client(dir, "submit --help");
    for (const FitOption& o : fit_options()) EXPECT_THAT(submit_help.out, HasSubstr(std::string(o.flag))) << o.flag;
    EXPECT_THAT(submit_help.out, HasSubstr("--c-smooth C"));
}

// The one table of fit options agrees with what reads it: the server's parser and the library's
// defaults, the readers of the word options, and the OpenAPI document's FitOptions.
TEST(FitOptionTable, AgreesWithTheServerTheLibraryAndTheContract) {
    const json defaults = fit_settings_json(FitSettings{});
    std::set<std::string> table_keys, server_keys;
    for (const FitOption& o : fit_options()) table_keys.insert(std::string(o.key));
    for (const auto& [key, value] : defaults.items()) server_keys.insert(key);
    EXPECT_EQ(table_keys, server_keys);
    for (const FitOption& o : fit_options()) {
        SCOPED_TRACE(std::string(o.key));
        EXPECT_TRUE(o.flag.starts_with("--"));
        EXPECT_EQ(find_fit_option(o.key), &o);
        EXPECT_EQ(find_fit_option_by_flag(o.flag), &o);
        const auto fallback = parse_fit_option_text(o, o.default_text);
        ASSERT_TRUE(fallback) << "the default " << o.default_text << " is not " << o.requirement();
        EXPECT_EQ(std::visit([](const auto& v) { return json(v); }, *fallback), defaults.at(std::string(o.key)));
        for (const std::string_view choice : o.choices) {
            const bool read = o.key == "reparam"       ? parse_reparam(choice).has_value()
                              : o.key == "color_space" ? parse_colours(choice).has_value()
                                                       : parse_precision(choice).has_value();
            EXPECT_TRUE(read) << choice;
        }
        EXPECT_FALSE(o.help.empty());
    }
    // Each bound is where the server's parser refuses: just inside accepted, just outside refused.
    for (const FitOption& o : fit_options()) {
        if (o.kind != FitOptionKind::integer && o.kind != FitOptionKind::number) continue;
        SCOPED_TRACE(std::string(o.key));
        const double step = o.kind == FitOptionKind::integer ? 1 : 1e-9;
        auto value = [&](double x) { return o.kind == FitOptionKind::integer ? json(int64_t(x)) : json(x); };
        auto accepted = [&](double x) {
            try {
                fit_settings_from_json({{std::string(o.key), value(x)}});
                return true;
            } catch (const std::exception&) {
                return false;
            }
        };
        EXPECT_EQ(accepted(o.min), !o.min_open);
        EXPECT_FALSE(accepted(o.min - step));
        if (std::isfinite(o.max)) {
            EXPECT_EQ(accepted(o.max), !o.max_open);
            EXPECT_FALSE(accepted(o.max + step));
        }
    }
    // Each option is bound to its own field, both ways: settings with every field off its default
    // are written as these values under these keys and read back the same.
    FitSettings custom;
    custom.fit.shape = {7, 2, Reparam::halfway};
    custom.fit.finest_level = 1, custom.fit.coarsest_level = 4, custom.fit.iterations = 11, custom.fit.coarsest_iterations = 12;
    custom.fit.angle_warmup = 13, custom.fit.subsample_iterations = 14, custom.fit.subsample_fraction = 0.15, custom.fit.em_iterations = 16;
    custom.fit.variable_projection = false, custom.fit.halfway_guard = false, custom.fit.c_mip = 0.17, custom.fit.c_smooth = 0.18;
    custom.fit.holdout = 0.19, custom.fit.target_rms = 0.2, custom.fit.prune_rms = 0.21, custom.max_light_angle = 22, custom.max_view_angle = 23;
    custom.store.precision = Precision::fp32, custom.model_precision = Precision::fp16, custom.store.tile_size = 24, custom.decode = Decode::srgb;
    custom.colours = Colours::xyz;
    const json expected = {{"lobes", 7}, {"modes", 2}, {"reparam", "halfway"}, {"finest_level", 1}, {"coarsest_level", 4},
                           {"iterations", 11}, {"coarsest_iterations", 12}, {"angle_warmup", 13}, {"subsample_iterations", 14},
                           {"subsample_fraction", 0.15}, {"em_iterations", 16}, {"variable_projection", false}, {"halfway_guard", false},
                           {"c_mip", 0.17}, {"c_smooth", 0.18}, {"holdout", 0.19}, {"target_rms", 0.2}, {"prune_rms", 0.21},
                           {"max_light_angle", 22.0}, {"max_view_angle", 23.0}, {"precision", "fp32"}, {"model_precision", "fp16"},
                           {"tile", 24}, {"srgb", true}, {"color_space", "xyz"}};
    EXPECT_EQ(fit_settings_json(custom), expected);
    for (const auto& [key, value] : expected.items()) EXPECT_NE(defaults.at(key), value) << key << " is its default here";
    EXPECT_EQ(fit_settings_json(fit_settings_from_json(expected)), expected);

    EXPECT_EQ(std::string(find_fit_option("lobes")->requirement()), "an integer in 1..64");
    EXPECT_EQ(std::string(find_fit_option("holdout")->requirement()), "a number in [0, 1)");
    EXPECT_EQ(std::string(find_fit_option("precision")->requirement()), "fp16 or fp32");
    EXPECT_FALSE(parse_fit_option_text(*find_fit_option("c_mip"), "1e-5x"));
    EXPECT_FALSE(parse_fit_option_text(*find_fit_option("c_mip"), "inf"));
    EXPECT_EQ(std::get<double>(*parse_fit_option_text(*find_fit_option("c_mip"), "2e-5")), 2e-5);

    // proto/openapi.yaml's FitOptions: one line per option, "        key: {type: ..., minimum: ..., ...}".
    std::ifstream in(BTF_OPENAPI_FILE);
    std::string line;
    bool in_schema = false, inside = false;
    std::map<std::string, std::map<std::string, std::string>> documented;
    while (std::getline(in, line)) {
        if (line == "    FitOptions:") in_schema = true;
        else if (in_schema && line.starts_with("    ") && !line.starts_with("     ")) break;  // the next schema
        if (in_schema && line == "      properties:") inside = true;
        if (!inside || !line.starts_with("        ") || line.starts_with("         ")) continue;
        const auto colon = line.find(':'), open = line.find('{'), close = line.rfind('}');
        ASSERT_TRUE(open != std::string::npos && close != std::string::npos) << line;
        std::map<std::string, std::string>& fields = documented[line.substr(8, colon - 8)];
        // "a: b, c: [x, y], d: "text, with commas"": split at the commas outside brackets and quotes.
        std::string body = line.substr(open + 1, close - open - 1), part;
        int depth = 0;
        bool quote = false;
        for (std::size_t i = 0; i <= body.size(); ++i) {
            const char c = i < body.size() ? body[i] : ',';
            if (c == '"') quote = !quote;
            if (!quote && c == '[') ++depth;
            if (!quote && c == ']') --depth;
            if (c == ',' && depth == 0 && !quote) {
                const auto sep = part.find(':');
                auto trim = [](std::string s) {
                    s.erase(0, s.find_first_not_of(' '));
                    s.erase(s.find_last_not_of(' ') + 1);
                    return s;
                };
                fields[trim(part.substr(0, sep))] = trim(part.substr(sep + 1));
                part.clear();
            } else {
                part += c;
            }
        }
    }
    std::set<std::string> documented_keys;
    for (const auto& [key, fields] : documented) documented_keys.insert(key);
    EXPECT_EQ(documented_keys, table_keys);
    for (const FitOption& o : fit_options()) {
        if (!documented.count(std::string(o.key))) continue;
        SCOPED_TRACE(std::string(o.key));
        const auto& f = documented.at(std::string(o.key));
        const char* type = o.kind == FitOptionKind::integer ? "integer"
                           : o.kind == FitOptionKind::number ? "number"
                           : o.kind == FitOptionKind::boolean ? "boolean"
                                                              : "string";
        EXPECT_EQ(f.count("type") ? f.at("type") : "", type);
        ASSERT_TRUE(f.count("default"));
        EXPECT_EQ(json::parse(o.kind == FitOptionKind::word ? "\"" + f.at("default") + "\"" : f.at("default")),
                  defaults.at(std::string(o.key)));
        if (o.kind == FitOptionKind::integer || o.kind == FitOptionKind::number) {
            ASSERT_TRUE(f.count("minimum"));
            EXPECT_EQ(std::stod(f.at("minimum")), o.min);
            if (f.count("maximum")) {
                EXPECT_EQ(std::stod(f.at("maximum")), o.max);
            } else {
                EXPECT_TRUE(o.kind == FitOptionKind::integer || std::isinf(o.max));
            }
            // OpenAPI 3.0: exclusiveMinimum / exclusiveMaximum are booleans beside the bound.
            EXPECT_EQ(f.count("exclusiveMinimum") && f.at("exclusiveMinimum") == "true", o.min_open);
            if (std::isfinite(o.max)) {
                EXPECT_EQ(f.count("exclusiveMaximum") && f.at("exclusiveMaximum") == "true", o.max_open);
            }
        }
        if (o.kind == FitOptionKind::word) {
            std::string choices;
            for (const std::string_view c : o.choices) choices += (choices.empty() ? "" : ", ") + std::string(c);
            EXPECT_EQ(f.count("enum") ? f.at("enum") : "", "[" + choices + "]");
        }
    }
}

// The job states the server and the client share (job_state.h) are the contract's (Job.state's enum
// in proto/openapi.yaml), names round-trip, and a name this version does not know is none.
TEST(JobState, NamesAreTheContractsAndRoundTrip) {
    std::ifstream in(BTF_OPENAPI_FILE);
    std::string line, documented;
    bool in_job = false;
    while (std::getline(in, line)) {
        if (line == "    Job:") in_job = true;
        else if (in_job && line.starts_with("    ") && !line.starts_with("     ")) break;
        if (in_job && line.find("state: {type: string, enum: [") != std::string::npos) documented = line;
    }
    std::string ours;
    for (JobState s : kJobStates) {
        ours += (ours.empty() ? "" : ", ") + std::string(job_state_name(s));
        EXPECT_EQ(parse_job_state(job_state_name(s)), s);
    }
    EXPECT_THAT(documented, HasSubstr("enum: [" + ours + "]"));
    EXPECT_EQ(parse_job_state("paused"), std::nullopt);
    EXPECT_EQ(parse_job_state(""), std::nullopt);
    EXPECT_TRUE(job_state_is_final(JobState::cancelled));
    EXPECT_FALSE(job_state_is_final(JobState::running));
}

TEST(EventStreamParser, ReadsEventsInAnyPiecesAndLineEnds) {
    std::vector<client::ServerEvent> events;
    const std::string stream =
        "\xEF\xBB\xBF: heartbeat\n\nretry: 2000\n\nid: 7\nevent: job\ndata: {\"a\": 1}\n\n"
        "id: 8\r\nevent: job\r\ndata: first\r\ndata:second\r\n\r\n"
        ": heartbeat\r\rdata\revent: other\rdata: x\r\r";
    // Every way of cutting the stream into two pieces gives the same events.
    for (std::size_t cut = 0; cut <= stream.size(); ++cut) {
        events.clear();
        client::EventStreamParser parser([&](const client::ServerEvent& e) {
            events.push_back(e);
            return true;
        });
        EXPECT_TRUE(parser.feed(stream.substr(0, cut)));
        EXPECT_TRUE(parser.feed(stream.substr(cut)));
        ASSERT_EQ(events.size(), 3u) << "cut at " << cut;
        EXPECT_EQ(events[0].id, "7");
        EXPECT_EQ(events[0].type, "job");
        EXPECT_EQ(events[0].data, "{\"a\": 1}");
        EXPECT_EQ(events[1].id, "8");
        EXPECT_EQ(events[1].data, "first\nsecond");
        EXPECT_EQ(events[2].id, "8");  // the last id holds on
        EXPECT_EQ(events[2].type, "other");
        EXPECT_EQ(events[2].data, "\nx");
    }
    // The handler stops the parser.
    int seen = 0;
    client::EventStreamParser stopping([&](const client::ServerEvent&) { return ++seen < 1; });
    EXPECT_FALSE(stopping.feed("data: a\n\ndata: b\n\n"));
    EXPECT_EQ(seen, 1);
}

}  // namespace
}  // namespace btf
