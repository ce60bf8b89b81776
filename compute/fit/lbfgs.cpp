#include "fit/lbfgs.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "base/error.h"
#include "base/parallel.h"

namespace btf {
namespace {

double dot(std::span<const double> a, std::span<const double> b) {
    double s = 0;
    for (std::size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
    return s;
}

bool all_finite(std::span<const double> v) {
    return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

// Problems updated by one thread in a row: enough work (~1 ms at 300 parameters) to pay for a thread.
constexpr std::size_t kUpdateChunk = 64;

// A point on the line x + alpha d with its value, directional derivative, position and gradient.
struct LinePoint {
    double alpha = 0, f = 0, slope = 0;
    std::vector<double> x, g;
};

// Minimiser of the cubic through (a, fa, da) and (b, fb, db), or NaN when it has none.
double cubic_minimum(double a, double fa, double da, double b, double fb, double db) {
    const double d1 = da + db - 3 * (fa - fb) / (a - b);
    const double disc = d1 * d1 - da * db;
    if (!(disc >= 0)) return std::numeric_limits<double>::quiet_NaN();
    const double d2 = std::copysign(std::sqrt(disc), b - a);
    return b - (b - a) * (db + d2 - d1) / (db - da + 2 * d2);
}

class Problem {
public:
    Problem(std::size_t n, const LbfgsOptions& o) : o_(o), n_(n) {
        x_.resize(n), g_.resize(n), d_.resize(n), trial_.resize(n);
        s_.assign(std::size_t(o.memory) * n, 0.0), y_.assign(std::size_t(o.memory) * n, 0.0), rho_.assign(std::size_t(o.memory), 0.0);
        lo_.x.resize(n), lo_.g.resize(n), hi_.x.resize(n), hi_.g.resize(n);
    }

    Termination termination = Termination::running;
    int iterations = 0;
    double value() const { return f_; }
    const std::vector<double>& best() const { return x_; }
    // The point the next evaluation is for.
    const std::vector<double>& trial() const { return trial_; }

    void start(std::span<const double> x0) {
        std::copy(x0.begin(), x0.end(), trial_.begin());
        phase_ = Phase::start;
    }

    // The curvature pairs of problem `row` in c, in (load) or out of (save) this problem.
    void load_curvature(const BatchCurvature& c, std::size_t row) {
        const std::size_t m = std::size_t(o_.memory), at = row * m * n_;
        std::copy_n(c.s.begin() + std::ptrdiff_t(at), m * n_, s_.begin());
        std::copy_n(c.y.begin() + std::ptrdiff_t(at), m * n_, y_.begin());
        std::copy_n(c.rho.begin() + std::ptrdiff_t(row * m), m, rho_.begin());
        head_ = c.head[row], count_ = c.count[row];
    }
    void save_curvature(BatchCurvature& c, std::size_t row) const {
        const std::size_t m = std::size_t(o_.memory), at = row * m * n_;
        std::copy(s_.begin(), s_.end(), c.s.begin() + std::ptrdiff_t(at));
        std::copy(y_.begin(), y_.end(), c.y.begin() + std::ptrdiff_t(at));
        std::copy(rho_.begin(), rho_.end(), c.rho.begin() + std::ptrdiff_t(row * m));
        c.head[row] = head_, c.count[row] = count_;
    }

    // The objective's value and gradient at trial().
    void evaluated(double f, std::span<const double> g_raw) {
        std::vector<double> g(g_raw.begin(), g_raw.end());
        mask(g);
        const bool finite = std::isfinite(f) && all_finite(g);
        if (phase_ == Phase::start) {
            if (!finite) {
                termination = Termination::non_finite_start;
                x_ = trial_;
                f_ = f;
                return;
            }
            x_ = trial_, g_ = g, f_ = f;
            if (!check_target() && !check_gradient()) begin_iteration();
            return;
        }
        line_search_step(f, g, finite);
    }

private:
    enum class Phase { start, bracket, zoom };

    void mask(std::vector<double>& g) const {
        if (o_.free_parameters.empty()) return;
        for (std::size_t i = 0; i < n_; ++i)
            if (!o_.free_parameters[i]) g[i] = 0;
    }

    bool check_target() {
        if (f_ > o_.value_target) return false;
        termination = Termination::target_reached;
        return true;
    }

    bool check_gradient() {
        double gmax = 0;
        for (double v : g_) gmax = std::max(gmax, std::abs(v));
        if (gmax <= o_.gradient_tolerance * std::max(1.0, std::abs(f_))) {
            termination = Termination::gradient_tolerance;
            return true;
        }
        return false;
    }

    // d = -H g by the two-loop recursion over the stored pairs, H0 = (s.y / y.y) I.
    void compute_direction() {
        for (std::size_t i = 0; i < n_; ++i) d_[i] = -g_[i];
        std::vector<double> a(static_cast<std::size_t>(count_));
        for (int k = 0; k < count_; ++k) {
            const std::size_t idx = std::size_t((head_ - 1 - k + o_.memory) % o_.memory);
            const std::span<const double> s(&s_[idx * n_], n_), y(&y_[idx * n_], n_);
            a[std::size_t(k)] = rho_[idx] * dot(s, d_);
            for (std::size_t i = 0; i < n_; ++i) d_[i] -= a[std::size_t(k)] * y[i];
        }
        if (count_ > 0) {
            const std::size_t last = std::size_t((head_ - 1 + o_.memory) % o_.memory);
            const std::span<const double> y(&y_[last * n_], n_);
            const double gamma = 1.0 / (rho_[last] * dot(y, y));
            for (double& v : d_) v *= gamma;
        }
        for (int k = count_ - 1; k >= 0; --k) {
            const std::size_t idx = std::size_t((head_ - 1 - k + o_.memory) % o_.memory);
            const std::span<const double> s(&s_[idx * n_], n_), y(&y_[idx * n_], n_);
            const double b = rho_[idx] * dot(y, d_);
            for (std::size_t i = 0; i < n_; ++i) d_[i] += (a[std::size_t(k)] - b) * s[i];
        }
    }

    void begin_iteration() {
        compute_direction();
        slope0_ = dot(g_, d_);
        if (!(slope0_ < 0)) {  // not a descent direction (lost curvature): steepest descent
            count_ = 0;
            for (std::size_t i = 0; i < n_; ++i) d_[i] = -g_[i];
            slope0_ = dot(g_, d_);
        }
        double alpha = 1.0;
        if (count_ == 0) alpha = 1.0 / std::max(1.0, std::sqrt(dot(d_, d_)));  // a first step of unit length
        phase_ = Phase::bracket;
        steps_ = 0;
        lo_.alpha = 0, lo_.f = f_, lo_.slope = slope0_, lo_.x = x_, lo_.g = g_;
        try_alpha(alpha);
    }

    void try_alpha(double alpha) {
        alpha_ = alpha;
        for (std::size_t i = 0; i < n_; ++i) trial_[i] = x_[i] + alpha * d_[i];
    }

    void line_search_step(double f, const std::vector<double>& g, bool finite) {
        ++steps_;
        const double slope = finite ? dot(g, d_) : std::numeric_limits<double>::quiet_NaN();
        const bool sufficient = finite && f <= f_ + o_.c1 * alpha_ * slope0_;
        const bool curvature = finite && std::abs(slope) <= -o_.c2 * slope0_;
        auto keep = [&](LinePoint& p) {
            p.alpha = alpha_, p.f = finite ? f : std::numeric_limits<double>::infinity(), p.slope = slope;
            p.x = trial_, p.g = g;
        };
        if (phase_ == Phase::bracket) {
            if (!sufficient || (steps_ > 1 && f >= lo_.f)) {
                keep(hi_);
                phase_ = Phase::zoom;
            } else if (curvature) {
                accept(f, g);
                return;
            } else if (slope >= 0) {
                hi_ = lo_;
                keep(lo_);
                phase_ = Phase::zoom;
            } else {
                keep(lo_);
                if (steps_ < o_.max_line_search_steps) {
                    try_alpha(std::min(alpha_ * 4, 1e10));
                    return;
                }
            }
        } else {  // zoom
            if (!sufficient || f >= lo_.f) {
                keep(hi_);
            } else {
                if (curvature) {
                    accept(f, g);
                    return;
                }
                if (slope * (hi_.alpha - lo_.alpha) >= 0) hi_ = lo_;
                keep(lo_);
            }
        }
        if (steps_ >= o_.max_line_search_steps || std::abs(hi_.alpha - lo_.alpha) <= 1e-14 * std::max(1.0, lo_.alpha)) {
            give_up();
            return;
        }
        // Zoom into [lo, hi]: the cubic's minimiser when it is safely inside, else the midpoint.
        const double a = lo_.alpha, b = hi_.alpha;
        double next = std::isfinite(hi_.f) ? cubic_minimum(a, lo_.f, lo_.slope, b, hi_.f, hi_.slope)
                                           : std::numeric_limits<double>::quiet_NaN();
        const double left = std::min(a, b) + 0.1 * std::abs(b - a), right = std::max(a, b) - 0.1 * std::abs(b - a);
        if (!(next >= left && next <= right)) next = 0.5 * (a + b);
        phase_ = Phase::zoom;
        try_alpha(next);
    }

    // The line search found no point meeting the Wolfe conditions: take the best decrease if there is
    // one, else retry once along steepest descent, else stop.
    void give_up() {
        if (lo_.alpha > 0 && lo_.f < f_) {
            alpha_ = lo_.alpha;
            trial_ = lo_.x;
            accept(lo_.f, lo_.g);
            return;
        }
        if (count_ > 0) {
            count_ = 0;
            begin_iteration();
            return;
        }
        termination = Termination::line_search_failed;
    }

    void accept(double f, const std::vector<double>& g) {
        double sy = 0, ss = 0, yy = 0;
        for (std::size_t i = 0; i < n_; ++i) {
            const double s = trial_[i] - x_[i], y = g[i] - g_[i];
            sy += s * y, ss += s * s, yy += y * y;
        }
        // Keep the pair only with positive curvature (guaranteed by strong Wolfe, up to rounding); it
        // replaces the oldest when the history is full.
        if (sy > 1e-12 * std::sqrt(ss * yy)) {
            const std::size_t slot = std::size_t(head_);
            for (std::size_t i = 0; i < n_; ++i) s_[slot * n_ + i] = trial_[i] - x_[i], y_[slot * n_ + i] = g[i] - g_[i];
            rho_[slot] = 1.0 / sy;
            head_ = (head_ + 1) % o_.memory;
            count_ = std::min(count_ + 1, o_.memory);
        }
        const double previous = f_;
        x_ = trial_, g_ = g, f_ = f;
        ++iterations;
        if (check_target() || check_gradient()) return;
        if (previous - f_ <= o_.function_tolerance * std::max(std::abs(f_), 1e-30)) {
            termination = Termination::function_tolerance;
            return;
        }
        if (iterations >= o_.max_iterations) {
            termination = Termination::max_iterations;
            return;
        }
        begin_iteration();
    }

    const LbfgsOptions& o_;
    std::size_t n_;
    std::vector<double> x_, g_, d_, trial_;
    double f_ = 0, slope0_ = 0, alpha_ = 0;
    std::vector<double> s_, y_, rho_;
    int head_ = 0, count_ = 0;
    Phase phase_ = Phase::start;
    int steps_ = 0;
    LinePoint lo_, hi_;
};

}  // namespace

std::string_view termination_name(Termination t) {
    switch (t) {
        case Termination::running: return "running";
        case Termination::gradient_tolerance: return "gradient_tolerance";
        case Termination::function_tolerance: return "function_tolerance";
        case Termination::max_iterations: return "max_iterations";
        case Termination::line_search_failed: return "line_search_failed";
        case Termination::non_finite_start: return "non_finite_start";
        case Termination::target_reached: return "target_reached";
        case Termination::stopped: return "stopped";
        case Termination::aborted: return "aborted";
    }
    return "?";
}

void LbfgsOptions::validate(std::size_t parameter_count) const {
    require(memory >= 1 && memory <= 64, "L-BFGS memory must be 1..64, got ", memory);
    require(max_iterations >= 1, "L-BFGS max_iterations must be positive, got ", max_iterations);
    require(max_line_search_steps >= 2, "L-BFGS max_line_search_steps must be at least 2, got ", max_line_search_steps);
    require(gradient_tolerance >= 0 && function_tolerance >= 0, "L-BFGS tolerances must not be negative");
    require(!std::isnan(value_target), "L-BFGS value_target must not be NaN");
    require(c1 > 0 && c1 < c2 && c2 < 1, "L-BFGS Wolfe constants need 0 < c1 < c2 < 1, got c1 = ", c1, ", c2 = ", c2);
    require(free_parameters.empty() || free_parameters.size() == parameter_count, "L-BFGS free_parameters holds ",
            free_parameters.size(), " flags for ", parameter_count, " parameters");
}

std::string BatchSummary::report() const {
    std::string out;
    for (std::size_t k = 0; k < kTerminationKinds; ++k)
        if (counts[k]) out += cat(out.empty() ? "" : ", ", counts[k], " ", termination_name(Termination(k)));
    return cat(out, "; ", evaluations, " evaluations in ", rounds, " rounds");
}

BatchSummary minimize_batch(BatchObjective& objective, std::span<const uint32_t> problems, std::span<double> points,
                            const LbfgsOptions& options, const BatchIterationCallback& callback,
                            BatchCurvature* curvature) {
    const std::size_t P = objective.parameter_count(), n = problems.size();
    options.validate(P);
    require(points.size() == n * P, "minimize_batch: ", points.size(), " values for ", n, " problems x ", P);
    const bool carried = curvature && curvature->fits(n, P, options.memory);
    std::vector<Problem> state;
    state.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
        state.emplace_back(P, options);
        if (carried) state.back().load_curvature(*curvature, i);
        state.back().start(points.subspan(i * P, P));
    }
    BatchSummary summary;
    std::vector<uint32_t> ids, rows;
    std::vector<double> at, values, gradients;
    bool aborted = false;
    for (;;) {
        ids.clear(), rows.clear(), at.clear();
        for (std::size_t i = 0; i < n; ++i)
            if (state[i].termination == Termination::running) {
                ids.push_back(problems[i]);
                rows.push_back(uint32_t(i));
                at.insert(at.end(), state[i].trial().begin(), state[i].trial().end());
            }
        if (ids.empty()) break;
        values.assign(ids.size(), 0.0);
        gradients.assign(ids.size() * P, 0.0);
        objective.evaluate(ids, at, values, gradients);
        ++summary.rounds;
        summary.evaluations += ids.size();
        // The problems' updates (line search, two-loop recursion) over the cores, a chunk at a time:
        // each problem's state is its own, and a device that evaluated the round is idle meanwhile.
        parallel_for_chunks(rows.size(), kUpdateChunk, 0, [&](std::size_t first, std::size_t last) {
            for (std::size_t k = first; k < last; ++k)
                state[rows[k]].evaluated(values[k], std::span<const double>(gradients).subspan(k * P, P));
        });
        if (callback) {
            BatchIterationSummary it;
            it.round = summary.rounds;
            it.evaluated = ids.size();
            it.evaluations = summary.evaluations;
            for (const Problem& p : state) {
                it.active += p.termination == Termination::running;
                it.value_sum += p.value();
            }
            const CallbackReturn r = callback(it);
            if (r != CallbackReturn::proceed) {
                for (Problem& p : state)
                    if (p.termination == Termination::running)
                        p.termination = r == CallbackReturn::stop ? Termination::stopped : Termination::aborted;
                aborted = r == CallbackReturn::abort;
                break;
            }
        }
    }
    for (std::size_t i = 0; i < n; ++i) {
        const Problem& p = state[i];
        if (!aborted) std::copy(p.best().begin(), p.best().end(), points.begin() + std::ptrdiff_t(i * P));
        summary.termination.push_back(p.termination);
        summary.iterations.push_back(p.iterations);
        summary.value.push_back(p.value());
        ++summary.counts[std::size_t(p.termination)];
    }
    if (curvature) {
        const std::size_t m = std::size_t(options.memory);
        *curvature = {n, P, options.memory, std::vector<double>(n * m * P), std::vector<double>(n * m * P),
                      std::vector<double>(n * m), std::vector<int>(n), std::vector<int>(n)};
        for (std::size_t i = 0; i < n; ++i) state[i].save_curvature(*curvature, i);
    }
    return summary;
}

}  // namespace btf
