// A fit job's state, as the server records it and the API and its clients name it
// (proto/openapi.yaml, Job.state). Converted to and from its name only at the edges (the database's
// state column, the JSON the server writes and the client reads); compared as this enum everywhere
// else. Header only (btf_base): the server and the thin client share the one spelling.
#pragma once

#include <optional>
#include <string_view>

namespace btf {

enum class JobState { queued, running, succeeded, failed, cancelled };
inline constexpr JobState kJobStates[] = {JobState::queued, JobState::running, JobState::succeeded, JobState::failed,
                                          JobState::cancelled};

constexpr std::string_view job_state_name(JobState state) {
    switch (state) {
        case JobState::queued: return "queued";
        case JobState::running: return "running";
        case JobState::succeeded: return "succeeded";
        case JobState::failed: return "failed";
        case JobState::cancelled: return "cancelled";
    }
    return "unknown";
}

// nullopt for a name this version does not know (a newer server's).
constexpr std::optional<JobState> parse_job_state(std::string_view name) {
    for (JobState s : kJobStates)
        if (job_state_name(s) == name) return s;
    return std::nullopt;
}

// succeeded, failed or cancelled: nothing more will happen to the job.
constexpr bool job_state_is_final(JobState state) {
    return state == JobState::succeeded || state == JobState::failed || state == JobState::cancelled;
}

}  // namespace btf
