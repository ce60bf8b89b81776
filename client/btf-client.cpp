// btf-client: one program, a command per word. The job commands live in jobs/, the viewer's in
// viewer/; this file only dispatches and prints the overview.
#include <cstdio>
#include <cstring>
#include <string_view>

#include "jobs/job_commands.h"
#include "base/version.h"
#include "viewer/viewer_commands.h"

namespace {

void print_usage(std::FILE* out) {
    std::fputs(
        "usage: btf-client COMMAND [options]   (btf-client COMMAND --help for its options)\n"
        "\n"
        "Jobs on a btf-server (server and token from --server/--token-file, $BTF_SERVER/$BTF_TOKEN or the config file):\n"
        "  submit DATASET [fit options]   upload a dataset (a folder is packed) and start a fit; prints the job id\n"
        "  status ID                      a job's state, progress and result\n"
        "  watch ID                       a live progress bar until the job ends\n"
        "  cancel ID                      stop a job (its checkpoint is kept)\n"
        "  delete ID                      delete a job and its model and report on the server\n"
        "  list                           every job\n"
        "  download ID -o FILE            the job's model, resumed when interrupted, its SHA-256 verified\n"
        "\n"
        "Models:\n"
        "  view MODEL                     a window that renders the model on a mesh under a movable light\n"
        "  render MODEL -o out.png        the same renderer, offscreen\n"
        "\n"
        "  --version                      the version and the commit it was built from\n",
        out);
}

}  // namespace

int main(int argc, char** argv) {
    if (btf::print_version_if_asked("btf-client", argc, argv)) return 0;
    if (argc < 2) {
        print_usage(stderr);
        return 2;
    }
    const std::string_view command = argv[1];
    if (command == "--help" || command == "-h" || command == "help") {
        print_usage(stdout);
        return 0;
    }
    // The command's own arguments: argv[0] is "btf-client COMMAND" for its messages.
    if (btf::client::is_job_command(command)) return btf::client::run_job_command(command, argc - 1, argv + 1);
    if (btf::client::is_viewer_command(command)) return btf::client::run_viewer_command(command, argc - 1, argv + 1);
    std::fprintf(stderr, "btf-client: error: unknown command \"%s\"\n\n", argv[1]);
    print_usage(stderr);
    return 2;
}
