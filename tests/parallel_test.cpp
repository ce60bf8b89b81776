// The one parallel loop (compute/base/parallel.h): every index once, on several threads, the first
// exception rethrown; and its chunked form: consecutive ranges that cover [0, count) exactly.
#include "base/parallel.h"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace btf {
namespace {

TEST(ParallelFor, EveryIndexOnceOnTheThreadsAsked) {
    std::vector<std::atomic<int>> seen(1000);
    std::mutex mutex;
    std::set<std::thread::id> threads;
    parallel_for(0, seen.size(), 4, [&](std::size_t i) {
        ++seen[i];
        std::lock_guard lock(mutex);
        threads.insert(std::this_thread::get_id());
    });
    for (const auto& s : seen) EXPECT_EQ(s.load(), 1);
    EXPECT_GE(threads.size(), 1u);
    EXPECT_LE(threads.size(), 4u);
    parallel_for(5, 5, 0, [](std::size_t) { FAIL() << "an empty range calls nothing"; });
}

TEST(ParallelFor, TheFirstExceptionIsRethrownAfterTheOthersFinish) {
    for (unsigned threads : {1u, 2u}) {
        std::atomic<int> calls{0};
        EXPECT_THROW(parallel_for(0, 100, threads,
                                  [&](std::size_t i) {
                                      ++calls;
                                      if (i == 10) throw std::runtime_error("item 10");
                                  }),
                     std::runtime_error);
        // On one thread the indices after the throw are never taken; on two, the other thread may
        // have taken the rest already.
        if (threads == 1) {
            EXPECT_EQ(calls.load(), 11);
        }
    }
}

TEST(ParallelForChunks, ConsecutiveRangesCoverTheCountExactly) {
    for (const auto& [count, chunk] : std::vector<std::pair<std::size_t, std::size_t>>{{0, 64}, {1, 64}, {64, 64}, {65, 64}, {1000, 64}, {7, 0}}) {
        std::mutex mutex;
        std::vector<std::pair<std::size_t, std::size_t>> ranges;
        parallel_for_chunks(count, chunk, 0, [&](std::size_t first, std::size_t last) {
            std::lock_guard lock(mutex);
            ranges.emplace_back(first, last);
        });
        std::sort(ranges.begin(), ranges.end());
        std::size_t next = 0;
        for (const auto& [first, last] : ranges) {
            EXPECT_EQ(first, next) << count << " in chunks of " << chunk;
            EXPECT_GT(last, first);
            EXPECT_LE(last - first, std::max<std::size_t>(chunk, 1));
            next = last;
        }
        EXPECT_EQ(next, count) << count << " in chunks of " << chunk;
        EXPECT_EQ(ranges.size(), chunk ? (count + chunk - 1) / chunk : count);
    }
}

}  // namespace
}  // namespace btf
