// btf-client's --model-url: the model of a server job over HTTP with a bearer token, against a small
// loopback stand-in for the server's GET /v1/jobs/{id}/model (the real server's routes are tested in
// server_test); errors name the URL and what the server said.
#include <chrono>
#include <fstream>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <httplib.h>

#include "base/error.h"
#include "model_fetch.h"
#include "model/model_file.h"
#include "model/srbf_model.h"
#include "test_support.h"

namespace btf {
namespace {
using ::testing::HasSubstr;

ModelFile tiny_model() {
    ModelFile m;
    m.shape = {2, 1, Reparam::halfway};
    for (uint32_t s = 4; s >= 1; s /= 2) {
        ModelLevel l;
        l.width = l.height = s;
        std::vector<double> params;
        for (uint32_t t = 0; t < s * s; ++t) {
            const auto p = default_params(m.shape);
            params.insert(params.end(), p.begin(), p.end());
        }
        l.planes = params_to_planes(m.shape, params, std::size_t{s} * s);
        m.levels.push_back(std::move(l));
    }
    return m;
}

TEST(ViewerFetch, LoadsAJobsModelWithTheTokenAndReportsRefusals) {
    test::TempDir dir;
    write_model(dir / "m.btfm", tiny_model());
    std::ifstream in(dir / "m.btfm", std::ios::binary);
    const std::string bytes{std::istreambuf_iterator<char>(in), {}};

    httplib::Server server;
    server.Get("/v1/jobs/job1/model", [&](const httplib::Request& req, httplib::Response& res) {
        if (req.get_header_value("Authorization") != "Bearer secret") {
            res.status = 401;
            res.set_content(R"({"error": {"code": "unauthorized", "message": "a valid bearer token is required"}})",
                            "application/json");
            return;
        }
        res.set_content(bytes, "application/octet-stream");
    });
    server.Get("/v1/jobs/broken/model", [&](const httplib::Request&, httplib::Response& res) {
        res.set_content(bytes.substr(0, bytes.size() - 100), "application/octet-stream");
    });
    const int port = server.bind_to_any_port("127.0.0.1");
    ASSERT_GT(port, 0);
    std::thread thread([&] { server.listen_after_bind(); });
    while (!server.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(5));  // 0.11 has no wait_until_ready
    const std::string origin = "http://127.0.0.1:" + std::to_string(port);

    const ModelFile m = viewer::fetch_model(origin + "/v1/jobs/job1", "secret");  // "/model" is added
    EXPECT_EQ(m.shape.lobes, 2u);
    EXPECT_EQ(m.levels.size(), 3u);
    EXPECT_EQ(viewer::fetch_model(origin + "/v1/jobs/job1/model", "secret").levels.size(), 3u);
    EXPECT_THAT(test::error_of([&] { viewer::fetch_model(origin + "/v1/jobs/job1", "wrong"); }),
                HasSubstr("HTTP 401: a valid bearer token is required"));
    EXPECT_THAT(test::error_of([&] { viewer::fetch_model(origin + "/v1/jobs/broken", "x"); }), HasSubstr("is not valid"));
    EXPECT_THAT(test::error_of([&] { viewer::fetch_model("ftp://somewhere/x", ""); }), HasSubstr("expected http://"));

    // The command: the token from a file, the image written.
    test::write_file(dir / "token", "secret\n");
    const auto r = test::run_command("'" + std::string(BTF_CLIENT_BINARY) + "' render --model-url " + origin +
                                     "/v1/jobs/job1 --token-file '" + (dir / "token").string() + "' --size 32x32 -o '" +
                                     (dir / "out.png").string() + "'");
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_TRUE(std::filesystem::exists(dir / "out.png"));
    server.stop();
    thread.join();
}

}  // namespace
}  // namespace btf
