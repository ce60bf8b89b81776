// Wall-clock accounting for profiles: a scope that adds its own duration to a running total.
#pragma once

#include <chrono>

namespace btf {

// Adds the wall time from its construction to its destruction to `total` (seconds).
class AddsSeconds {
public:
    explicit AddsSeconds(double& total) : total_(total), start_(std::chrono::steady_clock::now()) {}
    AddsSeconds(const AddsSeconds&) = delete;
    AddsSeconds& operator=(const AddsSeconds&) = delete;
    ~AddsSeconds() { total_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }

private:
    double& total_;
    std::chrono::steady_clock::time_point start_;
};

}  // namespace btf
