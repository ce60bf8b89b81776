// btf-server end to end: the real binary on a free loopback port, spoken to over real HTTP with
// cpp-httplib's client (and raw sockets where the point is what the server does before it reads a
// body). The round trip must give btf-fit's model bit for bit; bad inputs must be refused with the
// right status and a message; a server killed with SIGKILL mid-fit must finish the job after a
// restart, resuming its checkpoint.
#include <csignal>
#include <cstring>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>
#include <iostream>
#include <random>
#include <set>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>
#include <sqlite3.h>

#include "base/error.h"
#include "export/model_export.h"
#include "model/model_file.h"
#include "model/model_filter.h"
#include "model/texture_layout.h"
#include "server_process.h"
#include "test_support.h"
#include "ubo2014_writer.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;
using test::error_code;
using test::free_port;
using test::error_message;
using test::poll_job;
using test::raw_exchange;
using test::read_file;
using test::ServerProcess;
using test::sha256_base64;
using test::sha256_hex;

const std::vector<Angles> kLights = {{0, 0}, {30, 0}, {30, 120}, {45, 240}, {60, 60}};
const std::vector<Angles> kViews = {{0, 0}, {30, 180}, {60, 90}};

// One text value of a query on an SQLite database opened read-only ("" when there is no row).
std::string sqlite_text(const fs::path& db_file, const std::string& query) {
    sqlite3* db = nullptr;
    std::string out;
    if (sqlite3_open_v2(db_file.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
        out = std::string("cannot open: ") + sqlite3_errmsg(db);
    } else {
        sqlite3_stmt* statement = nullptr;
        if (sqlite3_prepare_v2(db, query.c_str(), -1, &statement, nullptr) != SQLITE_OK) out = std::string("bad query: ") + sqlite3_errmsg(db);
        else if (sqlite3_step(statement) == SQLITE_ROW) out = reinterpret_cast<const char*>(sqlite3_column_text(statement, 0));
        sqlite3_finalize(statement);
    }
    sqlite3_close(db);
    return out;
}
std::string sqlite_integrity_check(const fs::path& db_file) { return sqlite_text(db_file, "PRAGMA integrity_check"); }

// A zipped Bonn dataset of size x size texels under the 5 x 3 directions above.
fs::path make_zip(const test::TempDir& dir, const std::string& name, uint32_t size) {
    test::write_bonn_dataset(dir / name, kLights, kViews, size, size, PixelFormat::uint16, test::test_pattern);
    const fs::path zip = dir / (name + ".zip");
    test::zip_folder(dir / name, zip);
    return zip;
}

// Values that are not exact in binary: btf-fit and the server must both read them as the same double.
const json kOptions = {{"lobes", 3},         {"modes", 2},          {"iterations", 20},
                       {"subsample_iterations", 10}, {"c_mip", 2e-5}, {"c_smooth", 3e-6}, {"prune_rms", 1e-4}};
const std::string kFitArgs = " --lobes 3 --modes 2 --iterations 20 --subsample-iterations 10 --c-mip 2e-5 --c-smooth 3e-6 --prune-rms 1e-4";

TEST(Server, RoundTripEqualsBtfFitAndBadInputsAreRefused) {
    test::TempDir dir;
    const fs::path zip = make_zip(dir, "small", 4);
    const std::string zip_bytes = read_file(zip);
    ServerProcess server(dir / "data", {"--max-upload-bytes", "20000"});
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    auto client = server.client();
    const auto auth = server.auth();
    EXPECT_EQ(fs::status(dir / "data" / "token").permissions() & fs::perms::all, fs::perms::owner_read | fs::perms::owner_write);

    const auto health = client.Get("/health");
    ASSERT_TRUE(health);
    EXPECT_EQ(health->status, 200);
    EXPECT_FALSE(json::parse(health->body).at("device").get<std::string>().empty());

    // The token: absent or wrong is 401, also for routes that do not exist; a refused upload is
    // answered before its (never sent) 10 GB body.
    const auto no_token = client.Get("/v1/jobs");
    ASSERT_TRUE(no_token);
    EXPECT_EQ(no_token->status, 401);
    EXPECT_EQ(error_code(no_token), "unauthorized");
    EXPECT_THAT(error_message(no_token), HasSubstr("Authorization: Bearer"));
    const auto wrong_token = client.Get("/v1/jobs", {{"Authorization", "Bearer " + std::string(64, '0')}});
    ASSERT_TRUE(wrong_token);
    EXPECT_EQ(wrong_token->status, 401);
    EXPECT_THAT(error_message(wrong_token), HasSubstr("wrong"));
    const auto [raw_status, raw_text] = raw_exchange(
        server.port(), "POST /v1/datasets HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer nope-nope-nope-nope\r\n"
                       "Content-Type: application/zip\r\nContent-Length: 10000000000\r\n\r\n");
    EXPECT_EQ(raw_status, 401) << raw_text;
    const auto [big_status, big_text] = raw_exchange(server.port(), "POST /v1/datasets HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " +
                                                                        server.token() + "\r\nContent-Length: 10000000000\r\n\r\n");
    EXPECT_EQ(big_status, 413) << big_text;
    EXPECT_THAT(big_text, HasSubstr("payload_too_large"));
    // Two Content-Length headers that disagree (it was accepted, the first one read), or one with
    // Transfer-Encoding: refused before the body is read.
    const auto [two_status, two_text] = raw_exchange(server.port(), "POST /v1/datasets HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " +
                                                                        server.token() + "\r\nContent-Length: 5\r\nContent-Length: 7\r\n\r\nhello");
    EXPECT_EQ(two_status, 400) << two_text;
    EXPECT_THAT(two_text, HasSubstr("ambiguous_length"));
    const auto [both_status, both_text] =
        raw_exchange(server.port(), "POST /v1/datasets HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + server.token() +
                                        "\r\nContent-Length: 5\r\nTransfer-Encoding: chunked\r\n\r\n5\r\nhello\r\n0\r\n\r\n");
    EXPECT_EQ(both_status, 400) << both_text;
    EXPECT_THAT(both_text, HasSubstr("ambiguous_length"));

    // Uploads that are refused: not a zip, a wrong digest, too large, empty.
    const auto not_zip = client.Post("/v1/datasets", auth, "this is not a zip archive", "application/zip");
    ASSERT_TRUE(not_zip);
    EXPECT_EQ(not_zip->status, 422) << not_zip->body;
    EXPECT_EQ(error_code(not_zip), "invalid_dataset");
    EXPECT_THAT(error_message(not_zip), HasSubstr("zip"));
    EXPECT_THAT(error_message(not_zip), ::testing::Not(HasSubstr((dir / "data").string())));
    auto digest_headers = auth;
    digest_headers.emplace("Content-Digest", "sha-256=:" + sha256_base64("other bytes") + ":");
    const auto wrong_digest = client.Post("/v1/datasets", digest_headers, zip_bytes, "application/zip");
    ASSERT_TRUE(wrong_digest);
    EXPECT_EQ(wrong_digest->status, 400);
    EXPECT_EQ(error_code(wrong_digest), "digest_mismatch");
    auto bad_digest_headers = auth;
    bad_digest_headers.emplace("Content-Digest", "sha-256=not-base64");
    const auto bad_digest = client.Post("/v1/datasets", bad_digest_headers, zip_bytes, "application/zip");
    ASSERT_TRUE(bad_digest);
    EXPECT_EQ(bad_digest->status, 400);
    EXPECT_EQ(error_code(bad_digest), "bad_digest");
    ASSERT_LT(zip_bytes.size(), 20000u);
    const auto oversized = client.Post("/v1/datasets", auth, std::string(30000, 'x'), "application/zip");
    ASSERT_TRUE(oversized) << httplib::to_string(oversized.error());
    EXPECT_EQ(oversized->status, 413);
    EXPECT_THAT(error_message(oversized), HasSubstr("20000"));
    const auto empty = client.Post("/v1/datasets", auth, "", "application/zip");
    ASSERT_TRUE(empty);
    EXPECT_EQ(empty->status, 400);
    EXPECT_TRUE(fs::is_empty(dir / "data" / "uploads"));
    EXPECT_TRUE(fs::is_empty(dir / "data" / "datasets"));

    // The dataset: stored by content, once.
    auto good_digest = auth;
    good_digest.emplace("Content-Digest", "sha-256=:" + sha256_base64(zip_bytes) + ":");
    const auto uploaded = client.Post("/v1/datasets", good_digest, zip_bytes, "application/zip");
    ASSERT_TRUE(uploaded);
    ASSERT_EQ(uploaded->status, 201) << uploaded->body;
    const json dataset = json::parse(uploaded->body);
    const std::string dataset_id = dataset.at("id");
    EXPECT_EQ(dataset_id, sha256_hex(zip_bytes));
    EXPECT_EQ(dataset.at("width"), 4);
    EXPECT_EQ(dataset.at("samples"), 15);
    EXPECT_EQ(dataset.at("levels"), 3);
    const auto again = client.Post("/v1/datasets", auth, zip_bytes, "application/zip");
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 200);
    EXPECT_EQ(json::parse(again->body).at("id"), dataset_id);
    const auto listed = client.Get("/v1/datasets", auth);
    ASSERT_TRUE(listed);
    EXPECT_EQ(json::parse(listed->body).at("datasets").size(), 1u);
    const auto one = client.Get("/v1/datasets/" + dataset_id, auth);
    ASSERT_TRUE(one);
    EXPECT_EQ(one->status, 200);
    const auto unknown_dataset = client.Get("/v1/datasets/" + std::string(64, 'a'), auth);
    ASSERT_TRUE(unknown_dataset);
    EXPECT_EQ(unknown_dataset->status, 404);
    EXPECT_EQ(error_code(unknown_dataset), "not_found");

    // Jobs that are refused.
    auto post_job = [&](const std::string& body) { return client.Post("/v1/jobs", auth, body, "application/json"); };
    const auto malformed = post_job("{\"dataset\": ");
    ASSERT_TRUE(malformed);
    EXPECT_EQ(malformed->status, 400);
    EXPECT_EQ(error_code(malformed), "malformed_json");
    const auto unknown_field = post_job(json{{"dataset", dataset_id}, {"options", {{"lobez", 3}}}}.dump());
    ASSERT_TRUE(unknown_field);
    EXPECT_EQ(unknown_field->status, 400);
    EXPECT_THAT(error_message(unknown_field), HasSubstr("options.lobez is not an option"));
    const auto unknown_top = post_job(json{{"dataset", dataset_id}, {"priority", 3}}.dump());
    ASSERT_TRUE(unknown_top);
    EXPECT_EQ(unknown_top->status, 400);
    EXPECT_THAT(error_message(unknown_top), HasSubstr("priority"));
    const auto bad_lobes = post_job(json{{"dataset", dataset_id}, {"options", {{"lobes", 65}}}}.dump());
    ASSERT_TRUE(bad_lobes);
    EXPECT_EQ(bad_lobes->status, 400);
    EXPECT_THAT(error_message(bad_lobes), HasSubstr("options.lobes must be an integer in 1..64, got 65"));
    const auto bad_type = post_job(json{{"dataset", dataset_id}, {"options", {{"c_mip", "small"}}}}.dump());
    ASSERT_TRUE(bad_type);
    EXPECT_EQ(bad_type->status, 400);
    EXPECT_THAT(error_message(bad_type), HasSubstr("options.c_mip must be a number"));
    const auto bad_angle = post_job(json{{"dataset", dataset_id}, {"options", {{"max_view_angle", 0}}}}.dump());
    ASSERT_TRUE(bad_angle);
    EXPECT_EQ(bad_angle->status, 400);
    EXPECT_THAT(error_message(bad_angle), HasSubstr("options.max_view_angle"));
    const auto bad_level = post_job(json{{"dataset", dataset_id}, {"options", {{"finest_level", 3}}}}.dump());
    ASSERT_TRUE(bad_level);
    EXPECT_EQ(bad_level->status, 400);
    EXPECT_THAT(error_message(bad_level), HasSubstr("levels 0..2"));
    const auto no_dataset = post_job(json{{"dataset", std::string(64, 'b')}}.dump());
    ASSERT_TRUE(no_dataset);
    EXPECT_EQ(no_dataset->status, 404);
    EXPECT_THAT(error_message(no_dataset), HasSubstr("no dataset"));
    // More refusals, each with its status and the field or header it names.
    struct Bad {
        std::string body;
        int status;
        std::string message;
    };
    const std::vector<Bad> bad_jobs = {
        {"[1, 2]", 400, "must be a JSON object"},
        {json{{"options", json::object()}}.dump(), 400, "'dataset' must be the id"},
        {json{{"dataset", 7}}.dump(), 400, "'dataset' must be the id"},
        {json{{"dataset", dataset_id}, {"options", 3}}.dump(), 400, "options must be a JSON object"},
        {json{{"dataset", dataset_id}, {"options", {{"lobes", 3.5}}}}.dump(), 400, "options.lobes must be an integer"},
        {json{{"dataset", dataset_id}, {"options", {{"modes", 0}}}}.dump(), 400, "options.modes must be an integer in 1..4"},
        {json{{"dataset", dataset_id}, {"options", {{"iterations", -1}}}}.dump(), 400, "options.iterations"},
        {json{{"dataset", dataset_id}, {"options", {{"reparam", "half"}}}}.dump(), 400, "options.reparam must be one of"},
        {json{{"dataset", dataset_id}, {"options", {{"holdout", 1}}}}.dump(), 400, "options.holdout must be a number in [0, 1)"},
        {json{{"dataset", dataset_id}, {"options", {{"subsample_fraction", 0}}}}.dump(), 400, "options.subsample_fraction"},
        {json{{"dataset", dataset_id}, {"options", {{"srgb", "yes"}}}}.dump(), 400, "options.srgb must be true or false"},
        {json{{"dataset", dataset_id}, {"options", {{"precision", "fp64"}}}}.dump(), 400, "options.precision must be fp16 or fp32"},
        {json{{"dataset", dataset_id}, {"options", {{"coarsest_level", 7}}}}.dump(), 400, "options.coarsest_level"},
        {json{{"dataset", "../etc"}}.dump(), 404, "no dataset '../etc'"},
    };
    for (const Bad& bad : bad_jobs) {
        const auto r = post_job(bad.body);
        ASSERT_TRUE(r) << bad.body;
        EXPECT_EQ(r->status, bad.status) << bad.body << " -> " << r->body;
        EXPECT_THAT(error_message(r), HasSubstr(bad.message)) << bad.body;
    }
    auto gzip = auth;
    gzip.emplace("Content-Encoding", "gzip");
    const auto encoded = client.Post("/v1/datasets", gzip, zip_bytes, "application/zip");
    ASSERT_TRUE(encoded);
    EXPECT_EQ(encoded->status, 415);
    const auto multipart = client.Post("/v1/datasets", auth, zip_bytes, "multipart/form-data; boundary=x");
    ASSERT_TRUE(multipart);
    EXPECT_EQ(multipart->status, 415);
    const auto basic = client.Get("/v1/jobs", {{"Authorization", "Basic " + server.token()}});
    ASSERT_TRUE(basic);
    EXPECT_EQ(basic->status, 401);
    for (const std::string& path : std::vector<std::string>{"/v1/jobs/zz", "/v1/jobs/" + std::string(32, 'd') + "/model"}) {
        const auto r = client.Get(path, auth);
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 404) << path;
        EXPECT_THAT(error_message(r), HasSubstr("no job")) << path;
    }
    const auto cancel_unknown = client.Post("/v1/jobs/" + std::string(32, 'e') + ":cancel", auth, "", "application/json");
    ASSERT_TRUE(cancel_unknown);
    EXPECT_EQ(cancel_unknown->status, 404);
    const auto wrong_method = client.Post("/v1/datasets/" + dataset_id, auth, "{}", "application/json");
    ASSERT_TRUE(wrong_method);
    EXPECT_EQ(wrong_method->status, 405);
    EXPECT_EQ(error_code(wrong_method), "method_not_allowed");
    EXPECT_EQ(wrong_method->get_header_value("Allow"), "GET, DELETE");
    const auto [trace_status, trace_text] =
        raw_exchange(server.port(), "TRACE /v1/jobs HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + server.token() + "\r\n\r\n");
    EXPECT_EQ(trace_status, 405) << trace_text;
    // A range asked of anything but a file is ignored: the error is whole.
    auto ranged_error = auth;
    ranged_error.emplace("Range", "bytes=5-10,-3");
    const auto whole_error = client.Get("/v1/jobs/" + std::string(32, 'a'), ranged_error);
    ASSERT_TRUE(whole_error);
    EXPECT_EQ(whole_error->status, 404);
    EXPECT_EQ(error_code(whole_error), "not_found");
    const auto unknown_job = client.Get("/v1/jobs/" + std::string(32, 'c'), auth);
    ASSERT_TRUE(unknown_job);
    EXPECT_EQ(unknown_job->status, 404);
    const auto unknown_route = client.Get("/v1/nothing", auth);
    ASSERT_TRUE(unknown_route);
    EXPECT_EQ(unknown_route->status, 404);
    EXPECT_EQ(error_code(unknown_route), "not_found");

    // The fit, and a second job queued behind it: no model while queued, cancelled at once.
    const auto created = post_job(json{{"dataset", dataset_id}, {"options", kOptions}}.dump());
    ASSERT_TRUE(created);
    ASSERT_EQ(created->status, 201) << created->body;
    const std::string job_id = json::parse(created->body).at("id");
    const auto second = post_job(json{{"dataset", dataset_id}, {"options", {{"lobes", 2}}}}.dump());
    ASSERT_TRUE(second);
    ASSERT_EQ(second->status, 201);
    const std::string second_id = json::parse(second->body).at("id");
    const auto unfinished_model = client.Get("/v1/jobs/" + second_id + "/model", auth);
    ASSERT_TRUE(unfinished_model);
    EXPECT_EQ(unfinished_model->status, 409);
    EXPECT_EQ(error_code(unfinished_model), "no_model");
    const auto cancelled = client.Post("/v1/jobs/" + second_id + ":cancel", auth, "", "application/json");
    ASSERT_TRUE(cancelled);
    EXPECT_EQ(cancelled->status, 200) << cancelled->body;
    EXPECT_EQ(json::parse(cancelled->body).at("state"), "cancelled");
    const auto cancelled_model = client.Get("/v1/jobs/" + second_id + "/model", auth);
    ASSERT_TRUE(cancelled_model);
    EXPECT_EQ(cancelled_model->status, 409);

    const json done = poll_job(server, job_id, [](const json& j) { return j.at("done").get<bool>(); });
    ASSERT_EQ(done.value("state", ""), "succeeded") << done.dump(1) << server.log();
    EXPECT_EQ(done.at("result").at("levels").size(), 3u);
    const auto model = client.Get("/v1/jobs/" + job_id + "/model", auth);
    ASSERT_TRUE(model);
    ASSERT_EQ(model->status, 200);
    const std::string sha = done.at("result").at("model").at("sha256");
    EXPECT_EQ(model->get_header_value("ETag"), "\"" + sha + "\"");
    EXPECT_EQ(model->get_header_value("Content-Length"), std::to_string(model->body.size()));
    EXPECT_EQ(sha256_hex(model->body), sha);
    EXPECT_EQ(done.at("result").at("model").at("bytes").get<std::size_t>(), model->body.size());
    const auto report = client.Get("/v1/jobs/" + job_id + "/report", auth);
    ASSERT_TRUE(report);
    ASSERT_EQ(report->status, 200) << report->body;
    const json report_json = json::parse(report->body);
    EXPECT_EQ(report_json.at("levels").size(), 3u);
    EXPECT_GT(report_json.at("levels").at(2).at("rms").get<double>(), 0.0);
    EXPECT_EQ(report_json.at("model").at("file"), "/v1/jobs/" + job_id + "/model");
    EXPECT_FALSE(report_json.at("images").at("comparison").at("samples").empty());
    const auto cancelled_report = client.Get("/v1/jobs/" + second_id + "/report", auth);
    ASSERT_TRUE(cancelled_report);
    EXPECT_EQ(cancelled_report->status, 409);
    EXPECT_EQ(error_code(cancelled_report), "no_report");
    // The model's WebGL2 shader for the dashboard's preview: btf-export's text for this model and the
    // viewer's texture layers.
    const fs::path downloaded = dir / "downloaded.btfm";
    test::write_file(downloaded, model->body);
    const ModelFile fitted = read_model(downloaded);
    const auto shader = client.Get("/v1/jobs/" + job_id + "/shader?filter=texels", auth);
    ASSERT_TRUE(shader);
    ASSERT_EQ(shader->status, 200) << shader->body;
    const json shader_json = json::parse(shader->body);
    const TextureLayout layout = texture_layout(fitted);
    EXPECT_EQ(shader_json.at("text"), standalone_glsl_es(layout, ModelFilter::texels, fitted.levels.size()));
    EXPECT_THAT(shader_json.at("text").get<std::string>(), HasSubstr("point_lit_model"));
    EXPECT_EQ(shader_json.at("layers").get<std::vector<uint32_t>>(), layout.planes);
    EXPECT_EQ(shader_json.at("levels").size(), fitted.levels.size());
    EXPECT_EQ(shader_json.at("filter"), "texels");
    const auto chosen = client.Get("/v1/jobs/" + job_id + "/shader", auth);
    ASSERT_TRUE(chosen);
    EXPECT_EQ(json::parse(chosen->body).at("filter"), std::string(model_filter_name(chosen_model_filter(std::nullopt, fitted))));
    const auto bad_filter = client.Get("/v1/jobs/" + job_id + "/shader?filter=bilinear", auth);
    ASSERT_TRUE(bad_filter);
    EXPECT_EQ(bad_filter->status, 400);
    EXPECT_EQ(error_code(bad_filter), "bad_filter");
    const auto cancelled_shader = client.Get("/v1/jobs/" + second_id + "/shader", auth);
    ASSERT_TRUE(cancelled_shader);
    EXPECT_EQ(cancelled_shader->status, 409);
    // A texture map of the model, read for the preview: its texels as the page uploads them; not a map,
    // a map of another model and no body are refused by name; nothing is stored.
    const TextureMapFile map{test::scrambled_map(fitted.levels[0].width, fitted.levels[0].height, 5, 3, 2), fitted.source_name,
                             fitted.source_key, 9, 0.5, true, 1};
    write_texture_map(dir / "map.exr", map);
    const std::string decode_path = "/v1/jobs/" + job_id + "/texture-map:decode";
    const auto decoded = client.Post(decode_path, auth, read_file(dir / "map.exr"), "application/octet-stream");
    ASSERT_TRUE(decoded);
    ASSERT_EQ(decoded->status, 200) << decoded->body;
    EXPECT_EQ(decoded->get_header_value("Content-Type"), "application/octet-stream");
    ASSERT_EQ(decoded->body.size(), 8 + 8 * 15u);
    std::vector<uint32_t> words(decoded->body.size() / 4);
    std::memcpy(words.data(), decoded->body.data(), decoded->body.size());
    EXPECT_EQ(words[0], 5u);
    EXPECT_EQ(words[1], 3u);
    EXPECT_EQ(std::vector<uint32_t>(words.begin() + 2, words.end()), map.map.coords);
    const auto not_a_map = client.Post(decode_path, auth, "not an EXR file", "application/octet-stream");
    ASSERT_TRUE(not_a_map);
    EXPECT_EQ(not_a_map->status, 400);
    EXPECT_EQ(error_code(not_a_map), "bad_texture_map");
    TextureMapFile other = map;
    other.map = test::scrambled_map(fitted.levels[0].width + 1, fitted.levels[0].height, 5, 3, 2);
    write_texture_map(dir / "other.exr", other);
    const auto other_model = client.Post(decode_path, auth, read_file(dir / "other.exr"), "application/octet-stream");
    ASSERT_TRUE(other_model);
    EXPECT_EQ(other_model->status, 422);
    EXPECT_EQ(error_code(other_model), "texture_map_of_another_model");
    EXPECT_THAT(other_model->body, HasSubstr("the texture map: a map of a " + std::to_string(fitted.levels[0].width + 1) + "x"));
    const auto no_body = client.Post(decode_path, auth, "", "application/octet-stream");
    ASSERT_TRUE(no_body);
    EXPECT_EQ(no_body->status, 400);
    EXPECT_EQ(error_code(no_body), "no_texture_map");
    const auto unfinished_map = client.Post("/v1/jobs/" + second_id + "/texture-map:decode", auth, read_file(dir / "map.exr"),
                                            "application/octet-stream");
    ASSERT_TRUE(unfinished_map);
    EXPECT_EQ(unfinished_map->status, 409);
    const auto cancel_done = client.Post("/v1/jobs/" + job_id + ":cancel", auth, "", "application/json");
    ASSERT_TRUE(cancel_done);
    EXPECT_EQ(cancel_done->status, 409);

    // btf-fit on the same bytes (under the same name: the model records the dataset's name) with
    // the same options writes the same file.
    const fs::path same_name = dir / (dataset_id + ".zip");
    fs::copy_file(zip, same_name);
    const auto fit = test::run_command("'" + (test::cli_dir() / "btf-fit").string() + "' '" + same_name.string() + "' -o '" +
                                       (dir / "cli.btfm").string() + "' --cache '" + (dir / "cache").string() + "'" + kFitArgs);
    ASSERT_EQ(fit.exit_code, 0) << fit.output;
    EXPECT_TRUE(read_file(dir / "cli.btfm") == model->body) << "the server's model differs from btf-fit's";

    const auto openapi = client.Get("/v1/openapi.yaml", auth);
    ASSERT_TRUE(openapi);
    EXPECT_EQ(openapi->status, 200);
    // The document names exactly the routes served (each exercised above), and the schema the errors have.
    for (const char* path : {"/health:", "/v1/openapi.yaml:", "/v1/datasets:", "/v1/datasets/{id}:", "/v1/jobs:", "/v1/jobs/{id}:",
                             "/v1/jobs/{id}:cancel:", "/v1/jobs/{id}/events:", "/v1/jobs/{id}/model:", "/v1/jobs/{id}/report:",
                             "/v1/jobs/{id}/report/{name}:", "/v1/jobs/{id}/shader:", "/v1/jobs/{id}/texture-map:decode:",
                             "/v1/fit-options:"})
        EXPECT_THAT(openapi->body, HasSubstr(std::string("\n  ") + path + "\n")) << path;
    std::size_t paths = 0;
    for (std::size_t at = openapi->body.find("\n  /"); at != std::string::npos; at = openapi->body.find("\n  /", at + 1)) ++paths;
    EXPECT_EQ(paths, 14u);
    const auto health_after = client.Get("/health");
    ASSERT_TRUE(health_after);
    EXPECT_EQ(health_after->status, 200);
    EXPECT_EQ(server.stop(), 0) << server.log();
}

TEST(Server, KilledMidFitResumesAfterRestart) {
    test::TempDir dir;
    const fs::path zip = make_zip(dir, "larger", 32);
    json options = kOptions;
    options["tile"] = 4;  // many tiles, so that the kill falls between checkpointed tiles
    std::string dataset_id, job_id, queued_id;
    {
        ServerProcess server(dir / "data");
        ASSERT_TRUE(server.wait_healthy()) << server.log();
        auto client = server.client();
        const auto uploaded = client.Post("/v1/datasets", server.auth(), read_file(zip), "application/zip");
        ASSERT_TRUE(uploaded);
        ASSERT_EQ(uploaded->status, 201) << uploaded->body;
        dataset_id = json::parse(uploaded->body).at("id");
        const auto created = client.Post("/v1/jobs", server.auth(), json{{"dataset", dataset_id}, {"options", options}}.dump(),
                                         "application/json");
        ASSERT_TRUE(created);
        ASSERT_EQ(created->status, 201);
        job_id = json::parse(created->body).at("id");
        const json running = poll_job(server, job_id, [](const json& j) {
            return j.at("done").get<bool>() || (j.at("progress").is_object() && j.at("progress").value("done", 0.0) >= 0.1);
        });
        ASSERT_EQ(running.value("state", ""), "running") << "the fit ended before it could be killed: " << running.dump(1);
        const auto queued = client.Post("/v1/jobs", server.auth(), json{{"dataset", dataset_id}, {"options", {{"lobes", 2}}}}.dump(),
                                        "application/json");
        ASSERT_TRUE(queued);
        ASSERT_EQ(queued->status, 201);
        queued_id = json::parse(queued->body).at("id");
        server.kill9();
    }
    // The database the killed server left is sound, and its queued job is still queued.
    EXPECT_EQ(sqlite_integrity_check(dir / "data" / "server.db"), "ok");
    EXPECT_EQ(sqlite_text(dir / "data" / "server.db", "SELECT state FROM jobs WHERE id = '" + queued_id + "'"), "queued");
    ServerProcess restarted(dir / "data");
    ASSERT_TRUE(restarted.wait_healthy()) << restarted.log();
    const json done = poll_job(restarted, job_id, [](const json& j) { return j.at("done").get<bool>(); });
    ASSERT_EQ(done.value("state", ""), "succeeded") << done.dump(1) << restarted.log();
    EXPECT_EQ(done.at("attempts"), 2);
    EXPECT_GT(done.at("result").at("resumed_tiles").get<int>(), 0);
    EXPECT_FALSE(fs::exists(dir / "data" / "jobs" / job_id / "checkpoint"));
    // The resumed fit ends with the model of an uninterrupted one: btf-fit's.
    auto client = restarted.client();
    const auto model = client.Get("/v1/jobs/" + job_id + "/model", restarted.auth());
    ASSERT_TRUE(model);
    ASSERT_EQ(model->status, 200);
    const fs::path same_name = dir / (dataset_id + ".zip");
    fs::copy_file(zip, same_name);
    const auto fit = test::run_command("'" + (test::cli_dir() / "btf-fit").string() + "' '" + same_name.string() + "' -o '" +
                                       (dir / "cli.btfm").string() + "' --cache '" + (dir / "cache").string() + "' --tile 4" +
                                       kFitArgs);
    ASSERT_EQ(fit.exit_code, 0) << fit.output;
    EXPECT_TRUE(read_file(dir / "cli.btfm") == model->body) << "the resumed model differs from btf-fit's";
    const json queued_done = poll_job(restarted, queued_id, [](const json& j) { return j.at("done").get<bool>(); });
    EXPECT_EQ(queued_done.value("state", ""), "succeeded") << queued_done.dump(1);
    EXPECT_EQ(queued_done.value("attempts", 0), 1);

    // Cancelling a running job: it ends cancelled with its checkpoint kept, and has no model.
    json long_options = options;
    long_options["iterations"] = 400;  // long enough to be cancelled while it runs
    const auto created = client.Post("/v1/jobs", restarted.auth(), json{{"dataset", dataset_id}, {"options", long_options}}.dump(),
                                     "application/json");
    ASSERT_TRUE(created);
    const std::string cancel_id = json::parse(created->body).at("id");
    poll_job(restarted, cancel_id, [](const json& j) {
        return j.at("done").get<bool>() || (j.at("progress").is_object() && j.at("progress").value("done", 0.0) > 0);
    });
    const auto cancel = client.Post("/v1/jobs/" + cancel_id + ":cancel", restarted.auth(), "", "application/json");
    ASSERT_TRUE(cancel);
    EXPECT_EQ(cancel->status, 202) << cancel->body;
    const json cancelled = poll_job(restarted, cancel_id, [](const json& j) { return j.at("done").get<bool>(); });
    EXPECT_EQ(cancelled.value("state", ""), "cancelled") << cancelled.dump(1);
    EXPECT_TRUE(fs::exists(dir / "data" / "jobs" / cancel_id / "checkpoint"));
    const auto no_model = client.Get("/v1/jobs/" + cancel_id + "/model", restarted.auth());
    ASSERT_TRUE(no_model);
    EXPECT_EQ(no_model->status, 409);
    const auto health = client.Get("/health");
    ASSERT_TRUE(health);
    EXPECT_EQ(health->status, 200);
}

TEST(Server, EventsRangesReportFilesIdempotencyAndDelete) {
    test::TempDir dir;
    const fs::path zip = make_zip(dir, "events", 16);
    const std::string zip_bytes = read_file(zip);
    ServerProcess server(dir / "data", {"--heartbeat-seconds", "1"});
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    auto client = server.client();
    const auto auth = server.auth();
    const auto uploaded = client.Post("/v1/datasets", auth, zip_bytes, "application/zip");
    ASSERT_TRUE(uploaded);
    ASSERT_EQ(uploaded->status, 201) << uploaded->body;
    const std::string dataset_id = json::parse(uploaded->body).at("id");

    // A long job first, cancelled once the queue behind it has been watched: the jobs below wait
    // for it, however fast this machine is.
    json options = kOptions;
    options["tile"] = 4;  // 16 tiles at level 0
    // (64x64 texels in 4x4 tiles, J = 20, K = 3, 100 + 60 iterations: minutes of fitting on any
    // device, seconds until it is cancelled below.)
    json long_options = options;
    long_options["lobes"] = 20;
    long_options["modes"] = 3;
    long_options["iterations"] = 100;
    long_options["subsample_iterations"] = 60;
    const auto big = client.Post("/v1/datasets", auth, read_file(make_zip(dir, "blocker", 64)), "application/zip");
    ASSERT_TRUE(big);
    ASSERT_EQ(big->status, 201) << big->body;
    const std::string big_id = json::parse(big->body).at("id");
    const auto blocker = client.Post("/v1/jobs", auth, json{{"dataset", big_id}, {"options", long_options}}.dump(), "application/json");
    ASSERT_TRUE(blocker);
    ASSERT_EQ(blocker->status, 201) << blocker->body;
    const std::string blocker_id = json::parse(blocker->body).at("id");

    // Idempotency-Key: the same request again answers the same job; another request under the key is refused.
    options["iterations"] = 80;  // seconds of fitting: events while it runs
    const std::string job_body = json{{"dataset", dataset_id}, {"options", options}}.dump();
    auto keyed = auth;
    keyed.emplace("Idempotency-Key", "3f1c0a9e-job-1");
    const auto created = client.Post("/v1/jobs", keyed, job_body, "application/json");
    ASSERT_TRUE(created);
    ASSERT_EQ(created->status, 201) << created->body;
    const std::string job_id = json::parse(created->body).at("id");
    // Its event stream, read from the start while the rest goes on.
    test::EventStream stream;
    std::thread stream_reader([&] { stream = test::read_events(server, job_id); });
    // The same options spelt differently are the same request.
    json spelt = options;
    spelt["c_mip"] = 0.00002;
    const auto replayed = client.Post("/v1/jobs", keyed, json{{"options", spelt}, {"dataset", dataset_id}}.dump(), "application/json");
    ASSERT_TRUE(replayed);
    EXPECT_EQ(replayed->status, 200) << replayed->body;
    EXPECT_EQ(json::parse(replayed->body).value("id", ""), job_id);
    EXPECT_EQ(replayed->get_header_value("Idempotent-Replayed"), "true");
    const auto reused = client.Post("/v1/jobs", keyed, json{{"dataset", dataset_id}, {"options", {{"lobes", 2}}}}.dump(), "application/json");
    ASSERT_TRUE(reused);
    EXPECT_EQ(reused->status, 422);
    EXPECT_EQ(error_code(reused), "idempotency_key_reused");
    EXPECT_THAT(error_message(reused), HasSubstr(job_id));
    for (const std::string& bad_key : {std::string("has space"), std::string(256, 'k')}) {
        auto bad = auth;
        bad.emplace("Idempotency-Key", bad_key);
        const auto r = client.Post("/v1/jobs", bad, job_body, "application/json");
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 400) << bad_key;
        EXPECT_EQ(error_code(r), "bad_idempotency_key");
    }
    // An empty one too (the library's parser drops empty fields; the HTTP layer puts them back), sent
    // raw since clients drop them as well.
    const auto [empty_status, empty_answer] =
        test::raw_exchange(server.port(), "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + server.token() +
                                              "\r\nIdempotency-Key:  \r\nContent-Type: application/json\r\nContent-Length: " +
                                              std::to_string(job_body.size()) + "\r\nConnection: close\r\n\r\n" + job_body);
    EXPECT_EQ(empty_status, 400) << empty_answer;
    EXPECT_THAT(empty_answer, HasSubstr("bad_idempotency_key"));
    EXPECT_EQ(json::parse(client.Get("/v1/jobs", auth)->body).at("jobs").size(), 2u) << "a replayed or refused request made a job";

    // A dataset in use cannot be deleted.
    const auto in_use = client.Delete("/v1/datasets/" + dataset_id, auth);
    ASSERT_TRUE(in_use);
    EXPECT_EQ(in_use->status, 409);
    EXPECT_EQ(error_code(in_use), "dataset_in_use");

    // A third job, queued behind both: its quiet stream has heartbeats; cancelled, it ends.
    const auto second = client.Post("/v1/jobs", auth, json{{"dataset", dataset_id}, {"options", {{"lobes", 2}}}}.dump(), "application/json");
    ASSERT_TRUE(second);
    ASSERT_EQ(second->status, 201);
    const std::string second_id = json::parse(second->body).at("id");
    std::thread canceller;
    const test::EventStream queued_stream = test::read_events(server, second_id, {}, [&](const test::EventStream& s) {
        if (s.heartbeats >= 2 && !canceller.joinable())
            canceller = std::thread([&] { server.client().Post("/v1/jobs/" + second_id + ":cancel", auth, "", "application/json"); });
        return true;
    });
    if (canceller.joinable()) canceller.join();
    EXPECT_TRUE(queued_stream.ended) << queued_stream.body;
    EXPECT_GE(queued_stream.heartbeats, 2);
    ASSERT_FALSE(queued_stream.events.empty()) << queued_stream.body;
    EXPECT_EQ(json::parse(queued_stream.events.front().data).at("state"), "queued");
    EXPECT_EQ(json::parse(queued_stream.events.back().data).at("state"), "cancelled");
    const auto stop_blocker = client.Post("/v1/jobs/" + blocker_id + ":cancel", auth, "", "application/json");
    ASSERT_TRUE(stop_blocker);
    EXPECT_EQ(stop_blocker->status, 202) << stop_blocker->body;
    EXPECT_EQ(poll_job(server, blocker_id, [](const json& j) { return j.at("done").get<bool>(); }).value("state", ""), "cancelled");

    // The running job's stream: ids grow, every event is the job, the last one is done.
    stream_reader.join();
    ASSERT_EQ(stream.status, 200) << stream.body;
    EXPECT_TRUE(stream.ended);
    ASSERT_GE(stream.events.size(), 3u) << stream.body;
    uint64_t previous = 0;
    int running_events = 0;
    for (const auto& event : stream.events) {
        EXPECT_EQ(event.event, "job");
        const uint64_t id = std::stoull(event.id);
        EXPECT_GT(id, previous);
        previous = id;
        const json job = json::parse(event.data);
        EXPECT_EQ(job.at("id"), job_id);
        running_events += job.at("state") == "running" && job.at("progress").is_object();
    }
    EXPECT_GE(running_events, 2) << stream.body;
    const json last = json::parse(stream.events.back().data);
    EXPECT_TRUE(last.at("done").get<bool>());
    ASSERT_EQ(last.at("state"), "succeeded") << last.dump(1) << server.log();
    // Last-Event-ID: after the last event nothing is sent again; after an earlier one, the end is.
    const test::EventStream after_last = test::read_events(server, job_id, stream.events.back().id);
    EXPECT_TRUE(after_last.ended);
    EXPECT_TRUE(after_last.events.empty()) << after_last.body;
    const test::EventStream after_first = test::read_events(server, job_id, stream.events.front().id);
    ASSERT_EQ(after_first.events.size(), 1u) << after_first.body;
    EXPECT_EQ(json::parse(after_first.events[0].data).at("state"), "succeeded");
    const test::EventStream bad_last = test::read_events(server, job_id, "yesterday");
    EXPECT_EQ(bad_last.status, 400);
    EXPECT_THAT(bad_last.body, HasSubstr("Last-Event-ID"));
    EXPECT_EQ(test::read_events(server, std::string(32, 'f')).status, 404);

    // Ranges of the model, as a resumed download asks for them.
    const auto whole = client.Get("/v1/jobs/" + job_id + "/model", auth);
    ASSERT_TRUE(whole);
    ASSERT_EQ(whole->status, 200);
    const std::size_t size = whole->body.size();
    auto ranged = auth;
    ranged.emplace("Range", "bytes=100-");
    const auto tail = client.Get("/v1/jobs/" + job_id + "/model", ranged);
    ASSERT_TRUE(tail);
    EXPECT_EQ(tail->status, 206);
    EXPECT_EQ(tail->body, whole->body.substr(100));
    EXPECT_EQ(tail->get_header_value("Content-Range"), "bytes 100-" + std::to_string(size - 1) + "/" + std::to_string(size));
    EXPECT_EQ(tail->get_header_value("ETag"), whole->get_header_value("ETag"));
    auto past_end = auth;  // a range reaching past the end is cut at it
    past_end.emplace("Range", "bytes=" + std::to_string(size - 10) + "-" + std::to_string(size + 100));
    const auto cut = client.Get("/v1/jobs/" + job_id + "/model", past_end);
    ASSERT_TRUE(cut);
    EXPECT_EQ(cut->status, 206);
    EXPECT_EQ(cut->body, whole->body.substr(size - 10));
    auto suffix = auth;
    suffix.emplace("Range", "bytes=-16");
    const auto last16 = client.Get("/v1/jobs/" + job_id + "/model", suffix);
    ASSERT_TRUE(last16);
    EXPECT_EQ(last16->status, 206);
    EXPECT_EQ(last16->body, whole->body.substr(size - 16));
    auto beyond = auth;
    beyond.emplace("Range", "bytes=" + std::to_string(size + 10) + "-");
    const auto unsatisfiable = client.Get("/v1/jobs/" + job_id + "/model", beyond);
    ASSERT_TRUE(unsatisfiable);
    EXPECT_EQ(unsatisfiable->status, 416);
    auto revalidate = auth;
    revalidate.emplace("If-None-Match", whole->get_header_value("ETag"));
    const auto not_modified = client.Get("/v1/jobs/" + job_id + "/model", revalidate);
    ASSERT_TRUE(not_modified);
    EXPECT_EQ(not_modified->status, 304);
    // "*" (it was 200), a list holding the tag, a weak tag: current; another tag: the file.
    const std::string etag = whole->get_header_value("ETag");
    for (const auto& [match, status] : std::vector<std::pair<std::string, int>>{
             {"*", 304}, {"\"0000\", " + etag, 304}, {"W/" + etag, 304}, {"\"0000\"", 200}}) {
        auto headers = auth;
        headers.emplace("If-None-Match", match);
        const auto r = client.Get("/v1/jobs/" + job_id + "/model", headers);
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, status) << "If-None-Match: " << match;
    }

    // The report's files, by the names the report lists; nothing outside its folder.
    const json report = json::parse(client.Get("/v1/jobs/" + job_id + "/report", auth)->body);
    const std::string base = report.at("files").at("base");
    const json names = report.at("files").at("names");
    EXPECT_THAT(names.dump(), HasSubstr("convergence.svg"));
    EXPECT_THAT(names.dump(), HasSubstr(".png"));
    EXPECT_THAT(names.dump(), HasSubstr("_error.exr"));
    for (const auto& name : names) {
        const auto file = client.Get(base + name.get<std::string>(), auth);
        ASSERT_TRUE(file);
        EXPECT_EQ(file->status, 200) << name;
        EXPECT_FALSE(file->body.empty());
        if (name.get<std::string>().ends_with(".png")) {
            EXPECT_EQ(file->get_header_value("Content-Type"), "image/png");
            EXPECT_EQ(file->body.substr(1, 3), "PNG");
        }
        if (name.get<std::string>().ends_with(".exr")) {  // the float copies: OpenEXR's magic 76 2f 31 01
            EXPECT_EQ(file->get_header_value("Content-Type"), "image/x-exr");
            EXPECT_EQ(file->body.substr(0, 4), std::string("\x76\x2f\x31\x01"));
        }
    }
    for (const std::string& bad : {std::string(".."), std::string("%2e%2e%2fmodel.btfm"), std::string("nothing.png")}) {
        const auto r = client.Get(base + bad, auth);
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 404) << bad;
    }

    // Deleted once no job needs it: gone from the listing and the disk, its jobs kept; the same
    // bytes can come back.
    const auto deleted = client.Delete("/v1/datasets/" + dataset_id, auth);
    ASSERT_TRUE(deleted);
    EXPECT_EQ(deleted->status, 204) << deleted->body;
    EXPECT_FALSE(fs::exists(dir / "data" / "datasets" / (dataset_id + ".zip")));
    const std::string store_key = last.at("result").at("store").at("key");
    EXPECT_FALSE(fs::exists(dir / "data" / "stores" / store_key)) << "the level store only this dataset's jobs used stays";
    EXPECT_EQ(client.Get("/v1/datasets/" + dataset_id, auth)->status, 404);
    EXPECT_EQ(json::parse(client.Get("/v1/datasets", auth)->body).at("datasets").size(), 1u);  // the blocker's
    EXPECT_EQ(client.Delete("/v1/datasets/" + dataset_id, auth)->status, 404);
    EXPECT_EQ(client.Get("/v1/jobs/" + job_id, auth)->status, 200);
    EXPECT_EQ(client.Get("/v1/jobs/" + job_id + "/model", auth)->status, 200);
    const auto orphan = client.Post("/v1/jobs", auth, job_body, "application/json");
    ASSERT_TRUE(orphan);
    EXPECT_EQ(orphan->status, 404);
    const auto again = client.Post("/v1/datasets", auth, zip_bytes, "application/zip");
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 201) << again->body;
    EXPECT_EQ(json::parse(client.Get("/v1/datasets", auth)->body).at("datasets").size(), 2u);
    // The blocker's job was cancelled, yet deleting its dataset removes the level store it opened
    // (the key is recorded on the job once known, not only in a succeeded job's result).
    auto store_folders = [&] {
        std::vector<std::string> folders;
        for (const auto& entry : fs::directory_iterator(dir / "data" / "stores")) folders.push_back(entry.path().filename().string());
        return folders;
    };
    EXPECT_EQ(store_folders().size(), 1u) << "the blocker ran for seconds: its store was built";
    ASSERT_EQ(client.Delete("/v1/datasets/" + big_id, auth)->status, 204);
    EXPECT_TRUE(store_folders().empty()) << "left: " << ::testing::PrintToString(store_folders());
    EXPECT_EQ(server.stop(), 0) << server.log();

    // A build killed with SIGKILL leaves its partial folder behind: the next start removes it.
    const pid_t child = ::fork();
    if (child == 0) ::_exit(0);
    ::waitpid(child, nullptr, 0);
    const fs::path partial = dir / "data" / "stores" / cat(".", std::string(32, 'b'), ".partial-", child, "-1");
    fs::create_directories(partial);
    ServerProcess restarted(dir / "data");
    ASSERT_TRUE(restarted.wait_healthy()) << restarted.log();
    EXPECT_FALSE(fs::exists(partial));
    EXPECT_THAT(restarted.log(), HasSubstr("removed 1 unfinished level store build"));
}

TEST(Server, RunsJobsSideBySideWithJobsOption) {
    test::TempDir dir;
    const fs::path zip = make_zip(dir, "pair", 32);
    ServerProcess server(dir / "data", {"--jobs", "2"});
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    auto client = server.client();
    const auto uploaded = client.Post("/v1/datasets", server.auth(), read_file(zip), "application/zip");
    ASSERT_TRUE(uploaded);
    const std::string dataset_id = json::parse(uploaded->body).at("id");
    json options = kOptions;
    options["tile"] = 4;
    std::vector<std::string> ids;
    for (int lobes : {3, 2}) {
        options["lobes"] = lobes;
        const auto created = client.Post("/v1/jobs", server.auth(), json{{"dataset", dataset_id}, {"options", options}}.dump(),
                                         "application/json");
        ASSERT_TRUE(created);
        ASSERT_EQ(created->status, 201);
        ids.push_back(json::parse(created->body).at("id"));
    }
    // Both run at once (two workers), each to its own end.
    bool side_by_side = false;
    for (int i = 0; i < 2000 && !side_by_side; ++i) {
        const json jobs = json::parse(client.Get("/v1/jobs", server.auth())->body).at("jobs");
        int running = 0, done = 0;
        for (const json& j : jobs) running += j.at("state") == "running", done += j.at("done").get<bool>();
        side_by_side = running == 2;
        if (done > 0) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    EXPECT_TRUE(side_by_side) << "the two jobs never ran at the same time";
    for (const std::string& id : ids) {
        const json done = poll_job(server, id, [](const json& j) { return j.at("done").get<bool>(); });
        EXPECT_EQ(done.value("state", ""), "succeeded") << done.dump(1);
        EXPECT_EQ(done.value("attempts", 0), 1);
    }
}

// Uploads racing a DELETE of the same bytes (issue 21: 4 of 150 rounds answered 201 while the
// DELETE removed the zip they had just moved into place): three POSTs of one zip and a DELETE
// 0-30 ms later, 150 rounds with a fixed seed. Whenever the dataset is listed afterwards, its file
// is there; and a record whose file was lost anyway is healed by uploading the same bytes again.
TEST(Server, UploadsRacingADeleteNeverLeaveADatasetWithoutItsFile) {
    test::TempDir dir;
    const std::string zip_bytes = read_file(make_zip(dir, "race", 4));
    const std::string id = sha256_hex(zip_bytes);
    ServerProcess server(dir / "data");
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    const auto auth = server.auth();
    const fs::path file = dir / "data" / "datasets" / (id + ".zip");
    std::mt19937 rng(21);
    std::uniform_int_distribution<int> delay_ms(0, 30);
    int listed_rounds = 0;
    for (int round = 0; round < 150; ++round) {
        const int delay = delay_ms(rng);
        std::vector<int> statuses(4, 0);
        std::vector<std::thread> threads;
        for (int k = 0; k < 3; ++k)
            threads.emplace_back([&, k] {
                auto client = server.client();
                if (const auto r = client.Post("/v1/datasets", auth, zip_bytes, "application/zip")) statuses[k] = r->status;
            });
        threads.emplace_back([&] {
            std::this_thread::sleep_for(std::chrono::milliseconds(delay));
            auto client = server.client();
            if (const auto r = client.Delete("/v1/datasets/" + id, auth)) statuses[3] = r->status;
        });
        for (std::thread& t : threads) t.join();
        for (int k = 0; k < 3; ++k) ASSERT_TRUE(statuses[k] == 200 || statuses[k] == 201) << "round " << round << ": " << statuses[k];
        ASSERT_TRUE(statuses[3] == 204 || statuses[3] == 404) << "round " << round << ": " << statuses[3];
        auto client = server.client();
        const auto got = client.Get("/v1/datasets/" + id, auth);
        ASSERT_TRUE(got);
        if (got->status == 200) {
            ++listed_rounds;
            ASSERT_TRUE(fs::is_regular_file(file)) << "round " << round << " (delete after " << delay << " ms): listed without its file";
        } else {
            ASSERT_EQ(got->status, 404) << got->body;
        }
    }
    std::cout << listed_rounds << " of 150 rounds ended with the dataset listed\n";
    // A record without its file (as that race left it): the same bytes again put the file back.
    auto client = server.client();
    ASSERT_EQ(client.Post("/v1/datasets", auth, zip_bytes, "application/zip")->status / 100, 2);
    fs::remove(file);
    const auto healed = client.Post("/v1/datasets", auth, zip_bytes, "application/zip");
    ASSERT_TRUE(healed);
    EXPECT_EQ(healed->status, 200) << healed->body;
    EXPECT_TRUE(fs::is_regular_file(file));
    EXPECT_EQ(read_file(file), zip_bytes);
}

// The data folder's disk fills while a job builds its store (issue 21: the worker spun at 100% CPU
// writing millions of log lines, and the job ended failed with a stale message once space
// returned). On a small tmpfs the test mounts (root only: skipped otherwise; 16 MiB, where the dataset, its
// store, the checkpoint, the model and its report with the float image copies fit once the filler is
// gone): the job pauses with a
// back-off (a handful of log lines, still running, no attempt spent), an upload answers 507, and
// once space returns the job resumes and succeeds.
TEST(Server, AFullDiskPausesTheJobWhichResumesWhenSpaceReturns) {
    test::TempDir dir;
    const fs::path mount = dir / "small";
    fs::create_directories(mount);
    if (::geteuid() != 0 || test::run_command("mount -t tmpfs -o size=16m tmpfs '" + mount.string() + "'").exit_code != 0)
        GTEST_SKIP() << "needs root and mount(8) to create a small filesystem";
    struct Unmount {
        fs::path at;
        ~Unmount() { test::run_command("umount -l '" + at.string() + "'"); }
    } unmount{mount};
    const std::string zip_bytes = read_file(make_zip(dir, "fills", 96));
    ServerProcess server(mount / "data");
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    auto client = server.client();
    const auto uploaded = client.Post("/v1/datasets", server.auth(), zip_bytes, "application/zip");
    ASSERT_TRUE(uploaded);
    ASSERT_EQ(uploaded->status, 201) << uploaded->body;
    const std::string dataset = json::parse(uploaded->body).at("id");
    // Leave 256 KiB: room for the database, not for the level store (96x96 x 15 images, ~0.8 MB).
    struct statvfs st {};
    ASSERT_EQ(::statvfs(mount.c_str(), &st), 0);
    const uint64_t free_bytes = uint64_t(st.f_bavail) * st.f_frsize;
    ASSERT_GT(free_bytes, uint64_t{1} << 20);
    test::write_file(mount / "filler", std::string(free_bytes - (uint64_t{256} << 10), 'x'));

    const auto job = client.Post("/v1/jobs", server.auth(), json{{"dataset", dataset}, {"options", kOptions}}.dump(), "application/json");
    ASSERT_TRUE(job);
    ASSERT_EQ(job->status, 201) << job->body;
    const std::string id = json::parse(job->body).at("id");
    std::this_thread::sleep_for(std::chrono::seconds(6));
    const json paused = json::parse(client.Get("/v1/jobs/" + id, server.auth())->body);
    EXPECT_EQ(paused.value("state", ""), "running") << paused.dump();
    EXPECT_LE(paused.value("attempts", 0), 1) << "pauses spend no attempt";
    const std::string log = server.log();
    std::size_t pauses = 0;
    for (std::size_t at = 0; (at = log.find(" paused: ", at)) != std::string::npos; ++at) ++pauses;
    EXPECT_GE(pauses, 1u) << log;
    EXPECT_LE(pauses, 4u) << "a back-off of 1, 2, 4 s: no spinning\n" << log;
    EXPECT_THAT(log, HasSubstr("No space left on device"));
    // An upload while the disk is full: 507, not 500.
    const auto refused = client.Post("/v1/datasets", server.auth(), read_file(make_zip(dir, "other", 64)), "application/zip");
    ASSERT_TRUE(refused);
    EXPECT_EQ(refused->status, 507) << refused->body;
    EXPECT_EQ(error_code(refused), "insufficient_storage");

    fs::remove(mount / "filler");  // space returns: the job resumes by itself
    const json done = poll_job(server, id, [](const json& j) { return j.at("done").get<bool>(); }, std::chrono::seconds(120));
    EXPECT_EQ(done.value("state", ""), "succeeded") << done.dump() << "\n" << server.log();
    EXPECT_EQ(server.stop(), 0) << server.log();
}

// A job that fails on its data says where in the dataset, without the server's own folders.
// SQLite itself meeting a full disk, made deterministic with --max-database-mib (a tmpfs can leave
// the database free pages, so the tmpfs test above cannot tell when, or whether, SQLite fails): jobs
// are submitted until the database is full; then POST /v1/jobs answers 507 insufficient_storage,
// every job that was answered 201 is listed and none other, the database is whole, and the same
// data folder without the limit takes jobs again.
TEST(Server, AFullDatabaseRefusesWith507AndLosesNothing) {
    test::TempDir dir;
    const fs::path data = fs::absolute(dir / "data");
    std::set<std::string> accepted;
    std::string dataset;
    {
        ServerProcess server(data, {"--max-database-mib", "1"});
        ASSERT_TRUE(server.wait_healthy()) << server.log();
        auto client = server.client();
        const auto uploaded = client.Post("/v1/datasets", server.auth(), read_file(make_zip(dir, "small", 4)), "application/zip");
        ASSERT_TRUE(uploaded && uploaded->status == 201);
        dataset = json::parse(uploaded->body).at("id").get<std::string>();
        const std::string request = json{{"dataset", dataset}, {"options", kOptions}}.dump();
        int refused_status = 0;
        std::string refusal;
        for (int i = 0; i < 20000 && refused_status == 0; ++i) {
            httplib::Headers headers = server.auth();
            headers.emplace("Idempotency-Key", std::string(240, 'k') + std::to_string(i));  // large rows: full sooner
            const auto r = client.Post("/v1/jobs", headers, request, "application/json");
            ASSERT_TRUE(r) << "job " << i;
            if (r->status == 201) accepted.insert(json::parse(r->body).at("id").get<std::string>());
            else refused_status = r->status, refusal = r->body;
        }
        ASSERT_NE(refused_status, 0) << "the database never filled";
        EXPECT_EQ(refused_status, 507) << refusal;
        EXPECT_EQ(json::parse(refusal).at("error").at("code"), "insufficient_storage") << refusal;
        EXPECT_GT(accepted.size(), 100u);
        std::cout << "a 1 MiB database took " << accepted.size() << " jobs; the next: " << refused_status << "\n";
        EXPECT_EQ(client.Get("/health")->status, 200);
        std::set<std::string> listed;
        std::string token;
        do {
            const auto page = client.Get("/v1/jobs?page_size=1000" + (token.empty() ? "" : "&page_token=" + token), server.auth());
            ASSERT_TRUE(page && page->status == 200);
            const json body = json::parse(page->body);
            for (const json& job : body.at("jobs")) listed.insert(job.at("id").get<std::string>());
            token = body.value("next_page_token", "");
        } while (!token.empty());
        EXPECT_EQ(listed, accepted) << "every job answered 201 is kept, and no other";
        EXPECT_EQ(server.stop(), 0) << server.log();
    }
    EXPECT_EQ(sqlite_integrity_check(data / "server.db"), "ok");
    ServerProcess server(data);
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    const auto r = server.client().Post("/v1/jobs", server.auth(), json{{"dataset", dataset}, {"options", kOptions}}.dump(), "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 201) << r->body;
}

TEST(Server, AFailedJobNamesTheMemberNotTheServersFolders) {
    test::TempDir dir;
    const auto files = test::write_bonn_dataset(dir / "bad", kLights, kViews, 4, 4, PixelFormat::uint16, test::test_pattern);
    fs::resize_file(files.back(), fs::file_size(files.back()) / 2);  // found by the store build, not by the upload's check
    test::zip_folder(dir / "bad", dir / "bad.zip");
    ServerProcess server(fs::absolute(dir / "data"));
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    auto client = server.client();
    const auto uploaded = client.Post("/v1/datasets", server.auth(), read_file(dir / "bad.zip"), "application/zip");
    ASSERT_TRUE(uploaded);
    ASSERT_EQ(uploaded->status, 201) << uploaded->body;
    const std::string id = json::parse(uploaded->body).at("id");
    const auto job = client.Post("/v1/jobs", server.auth(), json{{"dataset", id}, {"options", kOptions}}.dump(), "application/json");
    ASSERT_TRUE(job);
    ASSERT_EQ(job->status, 201) << job->body;
    const json failed = poll_job(server, json::parse(job->body).at("id"), [](const json& j) { return j.at("done").get<bool>(); });
    ASSERT_EQ(failed.value("state", ""), "failed") << failed.dump();
    const std::string message = failed.at("error").at("message");
    EXPECT_THAT(message, HasSubstr("datasets/" + id + ".zip:" + fs::relative(files.back(), dir / "bad").generic_string()));
    EXPECT_THAT(message, ::testing::Not(HasSubstr(fs::absolute(dir / "data").string()))) << message;
}

// A UBO2014 .btf file is a dataset the server takes as it is: known by its signature, kept as
// datasets/<id>.btf, fitted like any other; a damaged one is refused with the reader's words (the
// field and its offset), without the server's folders; deleting it removes the file.
TEST(Server, TakesAUbo2014BtfFileAsItIs) {
    test::TempDir dir;
    test::Ubo2014Spec spec;
    spec.width = 8, spec.height = 8, spec.colour_model = 11;
    test::write_ubo2014(spec, dir / "wool.btf");
    const std::string bytes = read_file(dir / "wool.btf");
    ServerProcess server(fs::absolute(dir / "data"));
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    auto client = server.client();

    const auto damaged = client.Post("/v1/datasets", server.auth(), bytes.substr(0, bytes.size() - 3), "application/octet-stream");
    ASSERT_TRUE(damaged);
    EXPECT_EQ(damaged->status, 422) << damaged->body;
    EXPECT_THAT(damaged->body, HasSubstr("truncated: channel 2 SxV"));
    EXPECT_THAT(damaged->body, ::testing::Not(HasSubstr(fs::absolute(dir / "data").string())));

    const auto uploaded = client.Post("/v1/datasets?name=wool", server.auth(), bytes, "application/octet-stream");
    ASSERT_TRUE(uploaded);
    ASSERT_EQ(uploaded->status, 201) << uploaded->body;
    const json dataset = json::parse(uploaded->body);
    EXPECT_EQ(dataset.at("format"), "ubo2014");
    EXPECT_EQ(dataset.at("samples"), 9);
    const std::string id = dataset.at("id");
    EXPECT_TRUE(fs::is_regular_file(dir / "data" / "datasets" / (id + ".btf")));
    EXPECT_FALSE(fs::exists(dir / "data" / "datasets" / (id + ".zip")));

    const auto job = client.Post("/v1/jobs", server.auth(), json{{"dataset", id}, {"options", kOptions}}.dump(), "application/json");
    ASSERT_TRUE(job);
    ASSERT_EQ(job->status, 201) << job->body;
    const json done = poll_job(server, json::parse(job->body).at("id"), [](const json& j) { return j.at("done").get<bool>(); });
    ASSERT_EQ(done.value("state", ""), "succeeded") << done.dump() << server.log();
    const auto model = client.Get("/v1/jobs/" + done.at("id").get<std::string>() + "/model", server.auth());
    ASSERT_TRUE(model);
    ASSERT_EQ(model->status, 200);
    test::write_file(dir / "m.btfm", model->body);
    EXPECT_EQ(read_model(dir / "m.btfm").source_name, "wool");

    const auto job_gone = client.Delete("/v1/jobs/" + done.at("id").get<std::string>(), server.auth());
    ASSERT_TRUE(job_gone);
    const auto gone = client.Delete("/v1/datasets/" + id, server.auth());
    ASSERT_TRUE(gone);
    EXPECT_EQ(gone->status, 204) << gone->body;
    EXPECT_FALSE(fs::exists(dir / "data" / "datasets" / (id + ".btf")));
}

// A dataset keeps the name it was uploaded with (?name=): in its record, the list, and the models
// fitted from it; the same bytes again keep the first name; bad names are refused before the body.
TEST(Server, DatasetsKeepTheNameTheyWereUploadedWith) {
    test::TempDir dir;
    const std::string zip_bytes = read_file(make_zip(dir, "tiny", 4));
    ServerProcess server(fs::absolute(dir / "data"));
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    auto client = server.client();
    auto upload = [&](const std::string& query) { return client.Post("/v1/datasets" + query, server.auth(), zip_bytes, "application/zip"); };
    for (const auto& [query, why] : std::vector<std::pair<std::string, std::string>>{
             {"?name=", "empty"}, {"?name=a%01b", "holds control character 1 at position 1"},
             {"?name=" + std::string(201, 'x'), "201 bytes, over the limit of 200"}}) {
        const auto refused = upload(query);
        ASSERT_TRUE(refused);
        EXPECT_EQ(refused->status, 400) << refused->body;
        EXPECT_EQ(error_code(refused), "bad_name");
        EXPECT_THAT(refused->body, HasSubstr(why));
    }
    const auto named = upload("?name=Corduroy%20window%20%C3%A9");
    ASSERT_TRUE(named);
    ASSERT_EQ(named->status, 201) << named->body;
    const json dataset = json::parse(named->body);
    EXPECT_EQ(dataset.at("name"), "Corduroy window \u00e9");
    const auto again = upload("?name=other");
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 200);
    EXPECT_EQ(json::parse(again->body).at("name"), "Corduroy window \u00e9") << "the first name stays";
    const json listed = json::parse(client.Get("/v1/datasets", server.auth())->body);
    EXPECT_EQ(listed.at("datasets").at(0).at("name"), "Corduroy window \u00e9");

    const auto job = client.Post("/v1/jobs", server.auth(), json{{"dataset", dataset.at("id")}, {"options", kOptions}}.dump(), "application/json");
    ASSERT_TRUE(job);
    ASSERT_EQ(job->status, 201) << job->body;
    const std::string id = json::parse(job->body).at("id");
    const json done = poll_job(server, id, [](const json& j) { return j.at("done").get<bool>(); });
    ASSERT_EQ(done.value("state", ""), "succeeded") << done.dump();
    const auto model = client.Get("/v1/jobs/" + id + "/model", server.auth());
    ASSERT_TRUE(model);
    ASSERT_EQ(model->status, 200);
    test::write_file(dir / "m.btfm", model->body);
    const ModelFile fitted = read_model(dir / "m.btfm");
    EXPECT_EQ(fitted.source_name, "Corduroy window \u00e9");
    // What made it: the model, the report and /health name the same software.
    const std::string software = json::parse(client.Get("/health")->body).at("version");
    EXPECT_THAT(software, ::testing::MatchesRegex("btf [0-9.]+ \\(commit [0-9a-z-]+\\)"));
    EXPECT_EQ(fitted.software, software);
    EXPECT_EQ(json::parse(client.Get("/v1/jobs/" + id + "/report", server.auth())->body).at("software"), software);
}

// DELETE /v1/jobs/{id} for a queued, a running and a succeeded job: each is gone from the API at once
// and its folder from the disk (the running one's once its fit has stopped, the worker then going on
// to the next job); its idempotency key makes a new job. And the lists come in pages.
TEST(Server, DeletedJobsGoWithTheirFilesAndListsComeInPages) {
    test::TempDir dir;
    const fs::path data = fs::absolute(dir / "data");
    ServerProcess server(data);
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    auto client = server.client();
    auto upload = [&](const fs::path& zip) {
        const auto r = client.Post("/v1/datasets", server.auth(), read_file(zip), "application/zip");
        EXPECT_TRUE(r && r->status == 201) << (r ? r->body : "no answer");
        return json::parse(r->body).at("id").get<std::string>();
    };
    const std::string small = upload(make_zip(dir, "small", 4)), larger = upload(make_zip(dir, "larger", 32));
    auto submit = [&](const std::string& dataset, const json& options, const std::string& key = {}) {
        httplib::Headers headers = server.auth();
        if (!key.empty()) headers.emplace("Idempotency-Key", key);
        const auto r = client.Post("/v1/jobs", headers, json{{"dataset", dataset}, {"options", options}}.dump(), "application/json");
        EXPECT_TRUE(r && r->status == 201) << (r ? r->body : "no answer");
        return json::parse(r->body).at("id").get<std::string>();
    };
    auto status_of = [&](const std::string& method, const std::string& path) {
        const auto r = method == "DELETE" ? client.Delete(path, server.auth()) : client.Get(path, server.auth());
        return r ? r->status : 0;
    };

    const std::string succeeded = submit(small, kOptions);
    ASSERT_EQ(poll_job(server, succeeded, [](const json& j) { return j.at("done").get<bool>(); }).value("state", ""), "succeeded");
    ASSERT_TRUE(fs::exists(data / "jobs" / succeeded / "model.btfm"));
    json long_options = kOptions;
    long_options["tile"] = 4;  // many tiles: it runs long enough to be deleted while it runs
    const std::string running = submit(larger, long_options);
    const json seen = poll_job(server, running, [](const json& j) {
        return j.at("done").get<bool>() || (j.at("progress").is_object() && j.at("progress").value("done", 0.0) >= 0.05);
    });
    ASSERT_EQ(seen.value("state", ""), "running") << seen.dump(1);
    const std::string next = submit(small, kOptions), queued = submit(small, {{"lobes", 2}}, "retry-me");

    // Pages of two: the four jobs in submission order, a token only while more follow.
    const json first = json::parse(client.Get("/v1/jobs?page_size=2", server.auth())->body);
    ASSERT_EQ(first.at("jobs").size(), 2u);
    EXPECT_EQ(first.at("jobs").at(0).at("id"), succeeded);
    EXPECT_EQ(first.at("jobs").at(1).at("id"), running);
    const std::string token = first.at("next_page_token");
    const json second = json::parse(client.Get("/v1/jobs?page_size=2&page_token=" + token, server.auth())->body);
    ASSERT_EQ(second.at("jobs").size(), 2u);
    EXPECT_EQ(second.at("jobs").at(0).at("id"), next);
    EXPECT_EQ(second.at("jobs").at(1).at("id"), queued);
    EXPECT_FALSE(second.contains("next_page_token")) << second.dump();
    EXPECT_EQ(json::parse(client.Get("/v1/jobs", server.auth())->body).at("jobs").size(), 4u) << "the default page holds them all";
    for (const auto& [query, code] : std::vector<std::pair<std::string, std::string>>{
             {"page_size=0", "bad_page_size"}, {"page_size=1001", "bad_page_size"}, {"page_size=x", "bad_page_size"},
             {"page_token=x", "bad_page_token"}, {"page_token=-3", "bad_page_token"}}) {
        const auto r = client.Get("/v1/jobs?" + query, server.auth());
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 400) << query;
        EXPECT_EQ(error_code(r), code) << query;
    }
    const json datasets = json::parse(client.Get("/v1/datasets?page_size=1", server.auth())->body);
    ASSERT_EQ(datasets.at("datasets").size(), 1u);
    const json rest = json::parse(
        client.Get("/v1/datasets?page_size=1&page_token=" + datasets.at("next_page_token").get<std::string>(), server.auth())->body);
    ASSERT_EQ(rest.at("datasets").size(), 1u);
    EXPECT_NE(rest.at("datasets").at(0).at("id"), datasets.at("datasets").at(0).at("id"));
    EXPECT_FALSE(rest.contains("next_page_token"));
    EXPECT_EQ(error_code(client.Get("/v1/datasets?page_token=abc", server.auth())), "bad_page_token");

    // Queued: gone at once, never started; its key makes a new job.
    EXPECT_EQ(status_of("DELETE", "/v1/jobs/" + queued), 204);
    EXPECT_EQ(status_of("GET", "/v1/jobs/" + queued), 404);
    EXPECT_EQ(status_of("DELETE", "/v1/jobs/" + queued), 404) << "deleted once";
    EXPECT_EQ(sqlite_text(data / "server.db", "SELECT state FROM jobs WHERE id = '" + queued + "'"), "cancelled");
    const std::string retried = submit(small, {{"lobes", 2}}, "retry-me");
    EXPECT_NE(retried, queued);
    EXPECT_EQ(status_of("DELETE", "/v1/jobs/" + retried), 204);

    // Running: gone at once from the API; its fit stops, its folder goes, and the next job runs.
    EXPECT_EQ(status_of("DELETE", "/v1/jobs/" + running), 204);
    EXPECT_EQ(status_of("GET", "/v1/jobs/" + running), 404);
    EXPECT_EQ(status_of("GET", "/v1/jobs/" + running + "/model"), 404);
    EXPECT_EQ(poll_job(server, next, [](const json& j) { return j.at("done").get<bool>(); }).value("state", ""), "succeeded");
    EXPECT_FALSE(fs::exists(data / "jobs" / running)) << "the stopped fit's checkpoint is left";
    EXPECT_EQ(sqlite_text(data / "server.db", "SELECT state FROM jobs WHERE id = '" + running + "'"), "cancelled");

    // Succeeded: its model and report go with it; the dataset stays.
    EXPECT_EQ(status_of("DELETE", "/v1/jobs/" + succeeded), 204);
    EXPECT_FALSE(fs::exists(data / "jobs" / succeeded));
    EXPECT_EQ(status_of("GET", "/v1/jobs/" + succeeded + "/report"), 404);
    EXPECT_EQ(status_of("GET", "/v1/datasets/" + small), 200);
    EXPECT_EQ(status_of("DELETE", "/v1/jobs/nonsense"), 404);
    const json left = json::parse(client.Get("/v1/jobs", server.auth())->body);
    ASSERT_EQ(left.at("jobs").size(), 1u) << left.dump();
    EXPECT_EQ(left.at("jobs").at(0).at("id"), next);
    // A token is a position: the one given before still names the page after the second job (deleted since).
    const json after_deletions = json::parse(client.Get("/v1/jobs?page_size=2&page_token=" + token, server.auth())->body);
    ASSERT_EQ(after_deletions.at("jobs").size(), 1u) << after_deletions.dump();
    EXPECT_EQ(after_deletions.at("jobs").at(0).at("id"), next);
    EXPECT_EQ(json::parse(client.Get("/v1/jobs?page_token=", server.auth())->body).at("jobs").size(), 1u) << "empty: the first page";
    EXPECT_EQ(server.stop(), 0) << server.log();
    EXPECT_EQ(sqlite_integrity_check(data / "server.db"), "ok");
}

// --keep-finished: a finished job is deleted with its folder once it is older than the retention; a
// restart sweeps a deleted job's folder that was left behind.
TEST(Server, FinishedJobsAreDeletedAfterTheRetention) {
    test::TempDir dir;
    const fs::path data = fs::absolute(dir / "data");
    std::string id;
    {
        ServerProcess server(data, {"--keep-finished", "5s"});
        ASSERT_TRUE(server.wait_healthy()) << server.log();
        auto client = server.client();
        const auto uploaded = client.Post("/v1/datasets", server.auth(), read_file(make_zip(dir, "small", 4)), "application/zip");
        ASSERT_TRUE(uploaded && uploaded->status == 201);
        const auto created = client.Post("/v1/jobs", server.auth(),
                                         json{{"dataset", json::parse(uploaded->body).at("id")}, {"options", kOptions}}.dump(), "application/json");
        ASSERT_TRUE(created && created->status == 201);
        id = json::parse(created->body).at("id");
        ASSERT_EQ(poll_job(server, id, [](const json& j) { return j.at("done").get<bool>(); }).value("state", ""), "succeeded");
        ASSERT_TRUE(fs::exists(data / "jobs" / id / "model.btfm")) << "deleted before the retention was over";
        // The job leaves the API when its deletion is recorded, then its folder goes, then the line is
        // logged: wait for all three.
        const std::string logged = "deleted 1 finished job older than the retention";
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
        while ((client.Get("/v1/jobs/" + id, server.auth())->status == 200 || fs::exists(data / "jobs" / id) ||
                server.log().find(logged) == std::string::npos) &&
               std::chrono::steady_clock::now() < deadline)
            std::this_thread::sleep_for(std::chrono::milliseconds(200));
        EXPECT_EQ(client.Get("/v1/jobs/" + id, server.auth())->status, 404) << server.log();
        EXPECT_FALSE(fs::exists(data / "jobs" / id));
        EXPECT_THAT(server.log(), HasSubstr(logged));
        EXPECT_EQ(server.stop(), 0) << server.log();
    }
    // A folder the deletion left (a crash between the two) goes at the next start.
    fs::create_directories(data / "jobs" / id / "checkpoint");
    ServerProcess server(data);
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    EXPECT_FALSE(fs::exists(data / "jobs" / id));
    EXPECT_THAT(server.log(), HasSubstr("removed the folders of 1 deleted job"));
}

// A data folder of the previous schema (2: no jobs.store_key) is migrated in place: its datasets and
// jobs stay, and deleting the dataset still finds the store of its succeeded job in the result.
TEST(Server, MigratesTheDatabaseOfThePreviousSchema) {
    test::TempDir dir;
    fs::create_directories(dir / "data" / "datasets");
    fs::create_directories(dir / "data" / "stores" / std::string(32, 'c'));
    const std::string id(64, 'a');
    test::write_file(dir / "data" / "datasets" / (id + ".zip"), "not read");
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((dir / "data" / "server.db").c_str(), &db), SQLITE_OK);
    const std::string v2 = R"sql(
CREATE TABLE datasets (id TEXT PRIMARY KEY, bytes INTEGER NOT NULL, summary TEXT NOT NULL, created_at TEXT NOT NULL, deleted_at TEXT);
CREATE TABLE jobs (seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT NOT NULL UNIQUE, dataset TEXT NOT NULL REFERENCES datasets(id),
  state TEXT NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')), options TEXT NOT NULL,
  attempts INTEGER NOT NULL DEFAULT 0, created_at TEXT NOT NULL, started_at TEXT, finished_at TEXT, error TEXT, result TEXT, progress TEXT);
CREATE TABLE idempotency (key TEXT PRIMARY KEY, request_hash TEXT NOT NULL, job TEXT NOT NULL REFERENCES jobs(id), created_at INTEGER NOT NULL);
INSERT INTO datasets VALUES ('aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa', 8, '{"name": "old"}', '2026-12-01T00:00:00Z', NULL);
INSERT INTO jobs (id, dataset, state, options, attempts, created_at, result) VALUES ('0123456789abcdef0123456789abcdef',
  'aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa', 'succeeded', '{}', 1, '2026-12-01T00:00:00Z',
  '{"store": {"key": "cccccccccccccccccccccccccccccccc"}}');
PRAGMA user_version = 2;
)sql";
    ASSERT_EQ(sqlite3_exec(db, v2.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
    sqlite3_close(db);
    {
        ServerProcess server(dir / "data");
        ASSERT_TRUE(server.wait_healthy()) << server.log();
        auto client = server.client();
        EXPECT_EQ(client.Get("/v1/jobs/0123456789abcdef0123456789abcdef", server.auth())->status, 200);
        const auto deleted = client.Delete("/v1/datasets/" + id, server.auth());
        ASSERT_TRUE(deleted);
        EXPECT_EQ(deleted->status, 204) << deleted->body;
        EXPECT_FALSE(fs::exists(dir / "data" / "stores" / std::string(32, 'c')));
        EXPECT_EQ(server.stop(), 0) << server.log();
    }
    EXPECT_EQ(sqlite_text(dir / "data" / "server.db", "PRAGMA user_version"), "4");
    EXPECT_EQ(sqlite_text(dir / "data" / "server.db", "SELECT count(*) FROM pragma_table_info('jobs') WHERE name = 'store_key'"), "1");
    EXPECT_EQ(sqlite_text(dir / "data" / "server.db", "SELECT count(*) FROM pragma_table_info('jobs') WHERE name = 'deleted_at'"), "1");
    EXPECT_EQ(sqlite_integrity_check(dir / "data" / "server.db"), "ok");
}

TEST(Server, StartupErrorsAreClear) {
    test::TempDir dir;
    const std::string server = std::string("timeout 120 '") + BTF_SERVER_BINARY + "'";
    const auto help = test::run_command(server + " --help");
    EXPECT_EQ(help.exit_code, 0);
    EXPECT_THAT(help.output, HasSubstr("--max-upload-bytes"));
    EXPECT_THAT(help.output, HasSubstr("--version"));
    const auto version = test::run_command(server + " --version");
    EXPECT_EQ(version.exit_code, 0);
    EXPECT_THAT(version.output, ::testing::MatchesRegex("btf-server [0-9.]+ \\(commit [0-9a-z-]+\\)\n"));
    const auto no_dir = test::run_command(server);
    EXPECT_EQ(no_dir.exit_code, 2);
    EXPECT_THAT(no_dir.output, HasSubstr("--data-dir"));
    const auto bad_listen = test::run_command(server + " --data-dir '" + (dir / "d").string() + "' --listen 8080");
    EXPECT_EQ(bad_listen.exit_code, 2);
    EXPECT_THAT(bad_listen.output, HasSubstr("--listen must be HOST:PORT"));
    for (const std::string keep : {"30", "2x", "0d", "-1h", "99999999999d"}) {
        const auto bad_keep = test::run_command(server + " --data-dir '" + (dir / "d").string() + "' --keep-finished " + keep);
        EXPECT_EQ(bad_keep.exit_code, 2) << keep;
        EXPECT_THAT(bad_keep.output, HasSubstr("--keep-finished must be a positive number and a unit")) << keep;
    }
    for (const std::string mib : {"0", "-1", "lots"}) {
        const auto bad_mib = test::run_command(server + " --data-dir '" + (dir / "d").string() + "' --max-database-mib " + mib);
        EXPECT_EQ(bad_mib.exit_code, 2) << mib;
        EXPECT_THAT(bad_mib.output, HasSubstr("--max-database-mib must be an integer in 1..1073741824")) << mib;
    }
    for (const std::string timeout : {"0", "3601", "soon"}) {
        const auto bad_timeout = test::run_command(server + " --data-dir '" + (dir / "d").string() + "' --header-timeout " + timeout);
        EXPECT_EQ(bad_timeout.exit_code, 2) << timeout;
        EXPECT_THAT(bad_timeout.output, HasSubstr("--header-timeout")) << timeout << ": " << bad_timeout.output;
    }
    // A token file that others may read is refused.
    test::write_file(dir / "token", "0123456789abcdef0123456789abcdef\n");
    fs::permissions(dir / "token", fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read | fs::perms::others_read);
    const auto open_token = test::run_command(server + " --data-dir '" + (dir / "d").string() + "' --token-file '" +
                                              (dir / "token").string() + "' --listen 127.0.0.1:" + std::to_string(free_port()));
    EXPECT_EQ(open_token.exit_code, 1);
    EXPECT_THAT(open_token.output, HasSubstr("readable by its owner only"));
    // No such device: the server says so and ends.
    const auto no_device = test::run_command(server + " --data-dir '" + (dir / "d").string() + "' --device no-such-device-here --listen 127.0.0.1:" +
                                             std::to_string(free_port()));
    EXPECT_EQ(no_device.exit_code, 1) << no_device.output;
    EXPECT_THAT(no_device.output, HasSubstr("cannot open the Vulkan device"));
}

}  // namespace
}  // namespace btf
