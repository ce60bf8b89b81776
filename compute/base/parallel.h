// One parallel loop over indices, for work items of similar, large cost (an image each), and its
// form for many small items taken a chunk at a time.
#pragma once

#include <cstddef>
#include <functional>

namespace btf {

// Calls body(i) for every i in [begin, end) on up to `threads` threads (0: one per core; the calling
// thread is one of them), each taking the next index when it is done with its last. The first
// exception a body throws stops the loop (indices not yet taken are skipped) and is rethrown once
// every thread has finished its body in hand. Bodies run concurrently: what they share they guard.
void parallel_for(std::size_t begin, std::size_t end, unsigned threads, const std::function<void(std::size_t)>& body);

// The same over [0, count) for small items: body(first, last) for consecutive ranges of `chunk`
// indices (the last one shorter), so that each thread's share pays for starting it.
void parallel_for_chunks(std::size_t count, std::size_t chunk, unsigned threads,
                         const std::function<void(std::size_t first, std::size_t last)>& body);

}  // namespace btf
