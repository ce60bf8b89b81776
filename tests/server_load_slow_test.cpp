// btf-server under load: 50 clients at once — half polling GET /v1/jobs/{id}, half following its
// event stream — while a fit runs. Every request must be answered correctly and every stream must
// end with the finished job; the latencies (p50, p99) and the fit's slowdown against the same fit
// without clients are printed (a measurement, not a pass mark: this machine is shared).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server_process.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

double percentile(std::vector<double> values, double p) {
    if (values.empty()) return 0;
    std::sort(values.begin(), values.end());
    return values[std::min(values.size() - 1, std::size_t(p * double(values.size() - 1) + 0.5))];
}

TEST(ServerLoad, FiftyClientsPollingAndStreamingWhileAFitRuns) {
    constexpr int kPollers = 25, kStreamers = 25;
    constexpr auto kPollInterval = std::chrono::milliseconds(100);
    test::TempDir dir;
    const std::vector<Angles> lights = {{0, 0}, {30, 0}, {30, 120}, {45, 240}, {60, 60}, {75, 300}};
    const std::vector<Angles> views = {{0, 0}, {30, 180}, {60, 90}, {45, 0}};
    test::write_bonn_dataset(dir / "load", lights, views, 32, 32, PixelFormat::uint16, test::test_pattern);
    test::zip_folder(dir / "load", dir / "load.zip");
    test::ServerProcess server(dir / "data");
    ASSERT_TRUE(server.wait_healthy()) << server.log();
    auto client = server.client();
    const auto uploaded = client.Post("/v1/datasets", server.auth(), test::read_file(dir / "load.zip"), "application/zip");
    ASSERT_TRUE(uploaded);
    ASSERT_EQ(uploaded->status, 201) << uploaded->body;
    const std::string dataset_id = json::parse(uploaded->body).at("id");
    const json options = {{"lobes", 4}, {"modes", 2}, {"iterations", 60}, {"subsample_iterations", 20}, {"tile", 8}};
    auto run_fit = [&]() -> std::string {
        const auto created = client.Post("/v1/jobs", server.auth(), json{{"dataset", dataset_id}, {"options", options}}.dump(),
                                         "application/json");
        EXPECT_TRUE(created && created->status == 201);
        return created ? json::parse(created->body).value("id", "") : "";
    };
    auto fit_seconds = [&](const std::string& id) {
        const json done = test::poll_job(server, id, [](const json& j) { return j.at("done").get<bool>(); });
        EXPECT_EQ(done.value("state", ""), "succeeded") << done.dump(1);
        return done.contains("result") && done["result"].is_object() ? done["result"].value("seconds", 0.0) : 0.0;
    };

    // The same fit three times: to warm up (the level store built, the device's pipelines compiled),
    // alone, and under load.
    fit_seconds(run_fit());
    const double alone = fit_seconds(run_fit());
    const std::string job = run_fit();

    std::mutex mutex;
    std::vector<double> poll_ms, first_event_ms;
    std::atomic<int> poll_failures{0}, stream_failures{0}, events_seen{0};
    std::atomic<bool> finished{false};
    const auto deadline = Clock::now() + std::chrono::minutes(10);  // the loop ends by itself
    std::vector<std::thread> clients;
    for (int i = 0; i < kPollers; ++i)
        clients.emplace_back([&] {
            auto c = server.client();
            while (!finished && Clock::now() < deadline) {
                const auto start = Clock::now();
                const auto r = c.Get("/v1/jobs/" + job, server.auth());
                const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
                if (!r || r->status != 200) {
                    ++poll_failures;
                } else {
                    std::lock_guard lock(mutex);
                    poll_ms.push_back(ms);
                    if (json::parse(r->body).at("done").get<bool>()) finished = true;
                }
                std::this_thread::sleep_for(kPollInterval);
            }
        });
    for (int i = 0; i < kStreamers; ++i)
        clients.emplace_back([&] {
            const auto start = Clock::now();
            bool first = true;
            const test::EventStream s = test::read_events(server, job, {}, [&](const test::EventStream& so_far) {
                if (first && !so_far.events.empty()) {
                    first = false;
                    std::lock_guard lock(mutex);
                    first_event_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
                }
                return Clock::now() < deadline;
            });
            events_seen += int(s.events.size());
            const bool ended_done = s.ended && !s.events.empty() && json::parse(s.events.back().data).at("done").get<bool>();
            if (s.status != 200 || !ended_done) ++stream_failures;
        });
    for (std::thread& t : clients) t.join();
    const double loaded = fit_seconds(job);

    EXPECT_EQ(poll_failures.load(), 0);
    EXPECT_EQ(stream_failures.load(), 0);
    EXPECT_GT(poll_ms.size(), std::size_t(kPollers));
    const auto health = client.Get("/health");
    ASSERT_TRUE(health);
    EXPECT_EQ(health->status, 200);
    std::printf("server load: %d polling clients (every %lld ms) + %d event streams during a fit of 32x32 texels\n", kPollers,
                static_cast<long long>(kPollInterval.count()), kStreamers);
    std::printf("  polls: %zu answered, latency p50 %.2f ms, p99 %.2f ms, max %.2f ms\n", poll_ms.size(), percentile(poll_ms, 0.5),
                percentile(poll_ms, 0.99), percentile(poll_ms, 1.0));
    std::printf("  streams: %d events in all, first event p50 %.2f ms, p99 %.2f ms\n", events_seen.load(),
                percentile(first_event_ms, 0.5), percentile(first_event_ms, 0.99));
    std::printf("  fit: %.2f s alone, %.2f s under load: slowdown %.2fx\n", alone, loaded, alone > 0 ? loaded / alone : 0.0);
    EXPECT_EQ(server.stop(), 0) << server.log();
}

}  // namespace
}  // namespace btf
