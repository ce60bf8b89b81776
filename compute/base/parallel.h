// One parallel loop over indices, for work items of similar, large cost (an image each).
#pragma once

#include <cstddef>
#include <functional>

namespace btf {

// Calls body(i) for every i in [begin, end) on up to `threads` threads (0: one per core; the calling
// thread is one of them), each taking the next index when it is done with its last. The first
// exception a body throws stops the loop (indices not yet taken are skipped) and is rethrown once
// every thread has finished its body in hand. Bodies run concurrently: what they share they guard.
void parallel_for(std::size_t begin, std::size_t end, unsigned threads, const std::function<void(std::size_t)>& body);

}  // namespace btf
