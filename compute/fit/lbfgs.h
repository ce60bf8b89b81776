// Batched L-BFGS: many independent small problems (the texels of a tile) minimised side by side.
//
// Every problem keeps its own curvature history (the last `memory` pairs) and runs its own line
// search (strong Wolfe: bracketing, then zoom by safeguarded cubic interpolation; Nocedal & Wright,
// algorithms 3.5 and 3.6). Each round collects the trial point of every problem that needs one and
// evaluates them in one call (one dispatch on the device); a problem that has converged leaves the
// batch. A non-finite value or gradient at a trial point counts as "too far" and shrinks the step,
// so it never enters a problem's state; a non-finite start ends that problem alone.
//
// The objective knows nothing about the solver (in the shape of Ceres' FirstOrderFunction, batched);
// progress and cancellation go through one callback per round, in the shape of Ceres'
// IterationCallback. Both are called on the calling thread only; the problems' own updates between
// rounds run on every core (each problem's state is its own, so results do not depend on threads).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace btf {

class BatchObjective {
public:
    virtual ~BatchObjective() = default;
    // Parameters per problem.
    virtual std::size_t parameter_count() const = 0;
    // For each i: values[i] and gradients[i * P ..] of problem problems[i] at points[i * P ..].
    // Non-finite results are allowed (the solver steps back).
    virtual void evaluate(std::span<const uint32_t> problems, std::span<const double> points, std::span<double> values,
                          std::span<double> gradients) = 0;
};

struct LbfgsOptions {
    int memory = 8;                   // curvature pairs kept per problem
    int max_iterations = 200;         // accepted steps per problem
    int max_line_search_steps = 20;   // evaluations per line search
    double gradient_tolerance = 1e-7; // stop: max |g_i| <= tol * max(1, |f|)
    double function_tolerance = 1e-9; // stop: f_prev - f <= tol * max(1e-30, |f|)
    double c1 = 1e-4, c2 = 0.9;       // strong Wolfe constants
    // stop: f <= value_target, at the start or after any step (a texel already good enough costs
    // one evaluation); -infinity: never
    double value_target = -std::numeric_limits<double>::infinity();
    // Per parameter, whether the solver may move it (empty: all); fixed ones keep their start value.
    std::vector<uint8_t> free_parameters;

    // Throws btf::Error naming the first bad option.
    void validate(std::size_t parameter_count) const;
};

enum class Termination : uint8_t {
    running,
    gradient_tolerance,   // converged: gradient small
    function_tolerance,   // converged: no more progress
    max_iterations,
    line_search_failed,   // no step along the direction (nor steepest descent) decreased f
    non_finite_start,
    target_reached,       // converged: f <= value_target
    stopped,              // the callback asked to stop (results are usable)
    aborted               // the callback asked to abort
};
inline constexpr std::size_t kTerminationKinds = 9;
std::string_view termination_name(Termination t);

// What the callback sees after every round of evaluations.
struct BatchIterationSummary {
    int round = 0;
    std::size_t active = 0;        // problems still running
    std::size_t evaluated = 0;     // points evaluated in this round
    std::size_t evaluations = 0;   // points evaluated so far
    double value_sum = 0;          // sum of every problem's best value so far
};
enum class CallbackReturn { proceed, stop, abort };
using BatchIterationCallback = std::function<CallbackReturn(const BatchIterationSummary&)>;

struct BatchSummary {
    std::vector<Termination> termination;  // per problem
    std::vector<int> iterations;           // accepted steps per problem
    std::vector<double> value;             // final value per problem
    std::array<std::size_t, kTerminationKinds> counts{};  // problems per termination
    std::size_t evaluations = 0;           // points evaluated
    int rounds = 0;                        // evaluation calls
    std::string report() const;            // "412 gradient_tolerance, 12 max_iterations; 3021 evaluations in 87 rounds"
};

// The curvature pairs (s, y) that each problem of a batch has collected, carried from one
// minimize_batch call to the next on the same problems: a later phase on a closely related objective
// (the fit's phase on a share of the samples, then the one on all of them) starts from the Hessian
// estimate the earlier phase built, instead of a steepest-descent step and a history rebuilt from
// nothing. Filled by the call it is given to; used by the next one only if that has as many
// problems, parameters and memory (else ignored, then overwritten).
struct BatchCurvature {
    std::size_t problems = 0, parameters = 0;
    int memory = 0;
    std::vector<double> s, y;      // problem i's pair slot m at ((i * memory + m) * parameters)
    std::vector<double> rho;       // 1 / (s.y) per problem and slot
    std::vector<int> head, count;  // per problem: the next slot written, the pairs held
    bool fits(std::size_t n, std::size_t p, int m) const { return problems == n && parameters == p && memory == m; }
};

// Minimises every problem from its start in points (n x P, row per problem), overwriting points
// with the best point found. `problems[i]` is passed to the objective for row i. With `curvature`,
// every problem starts from the pairs it holds (where they fit the batch) and leaves its own there.
BatchSummary minimize_batch(BatchObjective& objective, std::span<const uint32_t> problems, std::span<double> points,
                            const LbfgsOptions& options, const BatchIterationCallback& callback = {},
                            BatchCurvature* curvature = nullptr);

}  // namespace btf
