#include "base/parallel.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace btf {

void parallel_for(std::size_t begin, std::size_t end, unsigned threads, const std::function<void(std::size_t)>& body) {
    if (begin >= end) return;
    const std::size_t wanted = threads ? threads : std::max(1u, std::thread::hardware_concurrency());
    const std::size_t count = std::min(wanted, end - begin);
    std::atomic<std::size_t> next{begin};
    std::atomic<bool> stop{false};
    std::mutex mutex;
    std::exception_ptr error;
    auto worker = [&] {
        try {
            for (std::size_t i; !stop && (i = next++) < end;) body(i);
        } catch (...) {
            std::lock_guard lock(mutex);
            if (!error) error = std::current_exception();
            stop = true;
        }
    };
    std::vector<std::thread> pool;
    for (std::size_t t = 1; t < count; ++t) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();
    if (error) std::rethrow_exception(error);
}

void parallel_for_chunks(std::size_t count, std::size_t chunk, unsigned threads,
                         const std::function<void(std::size_t first, std::size_t last)>& body) {
    chunk = std::max<std::size_t>(chunk, 1);
    parallel_for(0, (count + chunk - 1) / chunk, threads,
                 [&](std::size_t c) { body(c * chunk, std::min(count, (c + 1) * chunk)); });
}

}  // namespace btf
