// What every program's --version prints: "<program> <version> (commit <git describe>)", the
// project's version (CMakeLists.txt) and the commit the binary was built from (cmake/Version.cmake).
#pragma once

#include <string>
#include <string_view>

namespace btf {

std::string version_line(std::string_view program);
// Whether any argument is --version; then version_line(program) is printed on stdout. Every program
// asks first, so that --version works with or without its other arguments.
bool print_version_if_asked(std::string_view program, int argc, const char* const* argv);
// What made a file: "btf <version> (commit <git describe>)", recorded in every model (its header's
// "software"), every fit report and the server's /health.
std::string software_version();

}  // namespace btf
