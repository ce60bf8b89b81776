// The job commands of btf-client: submit, status, watch, cancel, list, download.
#pragma once

#include <string_view>

namespace btf::client {

bool is_job_command(std::string_view command);
// argv[0] is the command's name; returns the exit status (0 done, 1 failed, 2 bad command line).
int run_job_command(std::string_view command, int argc, char** argv);

}  // namespace btf::client
