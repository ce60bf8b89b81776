// The job commands of btf-client: submit, status, watch, cancel, list, download. Each talks to one
// btf-server over HTTP (http_client.h; server and token as client_config.h finds them) and prints
// the server's own message when it refuses something ("btf-client: error: <message>").
//
//   submit DATASET [fit options] [--watch]  uploads DATASET (a .zip, or a folder packed into one) unless the
//                                           server has those bytes already, creates the job, prints its id
//   status ID [--json]                      the job's state, progress, result or error
//   watch ID [--poll]                       a progress bar until the job ends (the event stream, else polling)
//   cancel ID                               asks the job to stop
//   list [--json]                           every job
//   download ID -o FILE                     the model, resumed from FILE.part, its SHA-256 checked, then renamed
//
// The fit options are btf-fit's (compute/options/fit_option_table.h), checked here with the server's messages.
// stdout carries only what scripts read (submit's job id, status, list); progress, confirmations and
// errors go to stderr.
#pragma once

#include <string_view>

namespace btf::client {

bool is_job_command(std::string_view command);
// argv[0] is the command's name; returns the exit status: 0 done (watch: the job succeeded), 1 failed
// (watch: the job failed or was cancelled), 2 bad command line.
int run_job_command(std::string_view command, int argc, char** argv);

}  // namespace btf::client
