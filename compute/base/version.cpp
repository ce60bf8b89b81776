#include "base/version.h"

#include <cstdio>

#include "btf_version.h"  // generated at build time (cmake/Version.cmake)

namespace btf {

std::string version_line(std::string_view program) {
    return std::string(program) + " " + BTF_VERSION + " (commit " + BTF_COMMIT + ")";
}

std::string software_version() { return version_line("btf"); }

bool print_version_if_asked(std::string_view program, int argc, const char* const* argv) {
    for (int i = 1; i < argc; ++i)
        if (std::string_view(argv[i]) == "--version") {
            std::printf("%s\n", version_line(program).c_str());
            return true;
        }
    return false;
}

}  // namespace btf
