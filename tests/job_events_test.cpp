// JobEvents (server/job_events.h): a job's change and its event id are one step. The event stream
// read a job's state and its latest id separately while the worker wrote the state and then
// announced it, so a stream could send the final state under the previous id, end, and a client
// reconnecting with that id got the final state again (Server.EventsRanges... failed so under load).
#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>

#include <gtest/gtest.h>

#include "job_events.h"

namespace btf::server {
namespace {

TEST(JobEvents, AChangeAndItsEventIdAreReadTogether) {
    JobEvents events;
    const uint64_t before = events.current("job");
    std::atomic<int> state{0};
    std::thread writer([&] {
        events.record("job", [&] {
            state = 1;  // half-way through the change
            std::this_thread::sleep_for(std::chrono::milliseconds(200));
            state = 2;
        });
    });
    while (state == 0) std::this_thread::yield();
    const auto [id, seen] = events.read("job", [&] { return state.load(); });  // waits for the change to end
    writer.join();
    EXPECT_EQ(seen, 2) << "never the state half-way through a change";
    EXPECT_GT(id, before) << "and never the new state under the old id";
    EXPECT_EQ(id, events.current("job"));
}

TEST(JobEvents, NoIdForAChangeThatDidNotHappen) {
    JobEvents events;
    const uint64_t before = events.current("job");
    events.record("job", [] { return false; });
    EXPECT_EQ(events.current("job"), before);
    EXPECT_THROW(events.record("job", []() -> bool { throw std::runtime_error("database or disk is full"); }), std::runtime_error);
    EXPECT_EQ(events.current("job"), before);
    events.record("job", [] { return true; });
    EXPECT_GT(events.current("job"), before);
    // A waiting stream wakes on the change.
    const uint64_t seen = events.current("job");
    std::thread writer([&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        events.record("job", [] {});
    });
    EXPECT_GT(events.wait("job", seen, std::chrono::seconds(10)), seen);
    writer.join();
}

}  // namespace
}  // namespace btf::server
