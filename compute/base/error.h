// The project's one error-reporting facility.
//
// Every failure that a user can cause or see (bad input, a missing file, a Vulkan call that fails)
// is thrown as btf::Error with a message that names what is wrong and where. Programs catch it at
// the top, print what(), and exit non-zero; the server turns it into a JSON error.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace btf {

class Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Concatenates its arguments with operator<< (the toolchain's libstdc++ has no <format>).
template <class... Args>
std::string cat(Args&&... args) {
    std::ostringstream out;
    out.precision(10);
    (out << ... << std::forward<Args>(args));
    return out.str();
}

template <class... Args>
[[noreturn]] void fail(Args&&... args) {
    throw Error(cat(std::forward<Args>(args)...));
}

// Checks a condition that guards against bad input: throws btf::Error with the message when false.
template <class... Args>
void require(bool condition, Args&&... args) {
    if (!condition) fail(std::forward<Args>(args)...);
}

}  // namespace btf

namespace btf {
// Thrown when the user cancelled long work (Ctrl-C, a cancelled job); whatever was being written has
// been removed again.
class Cancelled : public Error {
public:
    Cancelled() : Error("cancelled") {}
};
}  // namespace btf
