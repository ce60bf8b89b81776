#include "job_commands.h"

#include <cstdio>

namespace btf::client {

bool is_job_command(std::string_view command) {
    return command == "submit" || command == "status" || command == "watch" || command == "cancel" || command == "list" ||
           command == "download";
}

int run_job_command(std::string_view command, int, char**) {
    std::fprintf(stderr, "btf-client %.*s: not built yet\n", int(command.size()), command.data());
    return 1;
}

}  // namespace btf::client
