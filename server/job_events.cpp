#include "job_events.h"

#include <algorithm>

namespace btf::server {

uint64_t JobEvents::next_id() {
    const auto now = std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch());
    last_id_ = std::max(last_id_ + 1, uint64_t(std::max<int64_t>(0, now.count())));
    return last_id_;
}

void JobEvents::changed(const std::string& id) {
    {
        std::lock_guard lock(mutex_);
        latest_[id] = next_id();
    }
    wake_.notify_all();
}

uint64_t JobEvents::current(const std::string& id) {
    std::lock_guard lock(mutex_);
    return latest_locked(id);
}

uint64_t JobEvents::wait(const std::string& id, uint64_t seen, std::chrono::milliseconds timeout) {
    std::unique_lock lock(mutex_);
    uint64_t& latest = latest_locked(id);
    wake_.wait_for(lock, timeout, [&] { return stopping_ || latest != seen; });
    return latest;
}

void JobEvents::shutdown() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
}

bool JobEvents::stopping() const {
    std::lock_guard lock(mutex_);
    return stopping_;
}

}  // namespace btf::server
