#include "sessions.h"

#include <algorithm>

#include "digest.h"
#include "token.h"

namespace btf::server {
namespace {

std::string digest_hex(const std::string& id) {
    Sha256 sha;
    sha.update(id.data(), id.size());
    return to_hex(sha.finish());
}

}  // namespace

Sessions::Sessions(std::chrono::seconds lifetime, std::size_t max_sessions)
    : lifetime_(lifetime), max_sessions_(std::max<std::size_t>(1, max_sessions)) {}

Sessions::Created Sessions::create(Clock::time_point now) {
    Created created{random_hex(32), {random_hex(32), now + lifetime_}};
    const std::string digest = digest_hex(created.id);
    const std::lock_guard lock(mutex_);
    std::erase_if(by_digest_, [&](const auto& entry) { return entry.second.expires <= now; });
    if (by_digest_.size() >= max_sessions_) {
        const auto first_to_expire = std::min_element(by_digest_.begin(), by_digest_.end(),
                                                      [](const auto& a, const auto& b) { return a.second.expires < b.second.expires; });
        by_digest_.erase(first_to_expire);
    }
    by_digest_.emplace(digest, created.session);
    return created;
}

std::optional<Sessions::Session> Sessions::find(const std::string& id, Clock::time_point now) {
    if (id.empty()) return std::nullopt;
    const std::string digest = digest_hex(id);
    const std::lock_guard lock(mutex_);
    const auto it = by_digest_.find(digest);
    if (it == by_digest_.end()) return std::nullopt;
    if (it->second.expires <= now) {
        by_digest_.erase(it);
        return std::nullopt;
    }
    return it->second;
}

bool Sessions::end(const std::string& id) {
    const std::string digest = digest_hex(id);
    const std::lock_guard lock(mutex_);
    return by_digest_.erase(digest) > 0;
}

std::size_t Sessions::size() {
    const std::lock_guard lock(mutex_);
    return by_digest_.size();
}

}  // namespace btf::server
