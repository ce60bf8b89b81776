#include "viewer_commands.h"

#include <cstdio>

namespace btf::client {

bool is_viewer_command(std::string_view command) { return command == "view" || command == "render"; }

int run_viewer_command(std::string_view command, int, char**) {
    std::fprintf(stderr, "btf-client %.*s: not built yet\n", int(command.size()), command.data());
    return 1;
}

}  // namespace btf::client
