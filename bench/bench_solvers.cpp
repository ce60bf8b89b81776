// bench_solvers: the per-texel fit's solver against the reference solvers (DESIGN.md section 4), on
// the same texels, starts, objective (E_b, the double CPU twin of the device kernel) and budgets:
//   lbfgs         the fitter's batched L-BFGS (lbfgs.h) over all parameters, a curvature history and
//                 line search per texel;
//   lbfgs+varpro  the same over the nonlinear parameters with the amplitudes solved by least squares
//                 inside the objective (the fitter's default);
//   ceres-lbfgs   Ceres' L-BFGS (GradientProblemSolver) over the whole tile as one problem, the
//                 texels' objectives summed (one line search for all of them);
//   ceres-lm      Ceres' Levenberg-Marquardt per texel (a Problem of the texel's residuals, one
//                 block of 3 per sample, Jacobians by automatic differentiation of srbf_predict).
// Budgets are iterations of each solver: compare RMS at equal seconds, not at equal iterations.
//
//   bench_solvers STORE_DIR [--level L] [--texels N] [--lobes J] [--modes K] [--budgets 25,100,...]
//                           [--lm-budgets 10,25,...]
//
// Prints one line per solver and budget: mean RMS over the texels and seconds; then, for every
// other solver's row, the lowest RMS that lbfgs+varpro (the fitter's default) reached in no more
// time, as a ratio.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include <ceres/ceres.h>

#include "base/error.h"
#include "command_line/command_line.h"
#include "data/level_store.h"
#include "fit/em_start.h"
#include "fit/texel_objectives.h"
#include "model/srbf_model.h"

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The tile's E_b summed over its texels, as one function of all their parameters.
class TileSum final : public ceres::FirstOrderFunction {
public:
    TileSum(btf::BatchObjective& objective, std::size_t texels, std::size_t P) : objective_(&objective), texels_(texels), P_(P) {
        for (std::size_t i = 0; i < texels; ++i) ids_.push_back(uint32_t(i));
    }
    int NumParameters() const override { return int(texels_ * P_); }
    bool Evaluate(const double* parameters, double* cost, double* gradient) const override {
        std::vector<double> values(texels_), g(texels_ * P_);
        objective_->evaluate(ids_, std::span(parameters, texels_ * P_), values, g);
        *cost = 0;
        for (double v : values) *cost += v;
        if (gradient) std::copy(g.begin(), g.end(), gradient);
        return std::isfinite(*cost);
    }

private:
    btf::BatchObjective* objective_;
    std::size_t texels_, P_;
    std::vector<uint32_t> ids_;
};

// One sample's 3 residuals T(wi, wo) - data, differentiated by Ceres' dynamic Jets.
struct SampleResidual {
    const btf::ModelShape* shape;
    btf::Vec3 wi, wo;
    const float* rgb;
    template <class T>
    bool operator()(T const* const* params, T* residual) const {
        const auto p = btf::srbf_predict(*shape, params[0], wi, wo);
        for (int c = 0; c < 3; ++c) residual[c] = p[std::size_t(c)] - T(double(rgb[c]));
        return true;
    }
};

std::vector<int> parse_budgets(const std::string& list) {
    std::vector<int> out;
    std::stringstream in(list);
    std::string item;
    while (std::getline(in, item, ',')) {
        const int b = std::stoi(item);
        btf::require(b > 0, "--budgets: ", b, " is not a positive iteration count");
        out.push_back(b);
    }
    btf::require(!out.empty(), "--budgets needs at least one number");
    return out;
}

}  // namespace

int main(int argc, char** argv) {
    return btf::run_main("bench_solvers", [&] {
        std::string store_dir;
        std::size_t level = 0, texels = 8;
        uint32_t lobes = 20, modes = 3;
        std::vector<int> budgets{25, 100, 400, 1600}, lm_budgets{10, 25, 100};
        btf::CommandLine line("bench_solvers", "STORE_DIR [options]",
                              "The fitter's batched L-BFGS (plain and with variable projection) against Ceres' L-BFGS over the\n"
                              "tile and Ceres' Levenberg-Marquardt per texel, same texels, starts and objective (double, CPU).");
        std::vector<std::string> positional;
        std::string budgets_text, lm_budgets_text;
        line.positionals("STORE_DIR", positional, "A level store folder, e.g. from btf-ingest --store");
        line.number("--level", level, "L", std::size_t{0}, std::size_t{31}, "The level (default 0)");
        line.number("--texels", texels, "N", std::size_t{1}, std::size_t{1} << 20, "Texels (default 8)");
        line.number("--lobes", lobes, "J", 1u, 64u, "Lobes (default 20)");
        line.number("--modes", modes, "K", 1u, 4u, "Modes per lobe (default 3)");
        line.text("--budgets", budgets_text, "LIST", "L-BFGS iteration budgets (default 25,100,400,1600)");
        line.text("--lm-budgets", lm_budgets_text, "LIST", "Levenberg-Marquardt budgets (default 10,25,100; 0: none)");
        if (!line.parse(argc, argv)) return 0;
        if (positional.size() != 1) throw btf::UsageError("expected one STORE_DIR");
        store_dir = positional[0];
        if (!budgets_text.empty()) budgets = parse_budgets(budgets_text);
        if (!lm_budgets_text.empty()) lm_budgets = lm_budgets_text == "0" ? std::vector<int>{} : parse_budgets(lm_budgets_text);
        const btf::LevelStore store = btf::LevelStore::open(store_dir);
        btf::require(level < store.level_count(), "--level ", level, ": the store has levels 0..", store.level_count() - 1);
        const btf::ModelShape shape{lobes, modes, btf::Reparam::optimal};
        shape.validate();
        const btf::LevelSize size = store.level_size(level);
        texels = std::min(texels, size.texel_count());
        const std::size_t P = shape.param_count(), V = store.values_per_texel(), S = store.sample_count();
        const btf::SampleDirections samples{store.sample_lights(), store.sample_views(), {}};
        // Texels spread over the level, their data, and one start each (the fit's coarsest-level start).
        std::vector<float> data(texels * V);
        std::vector<double> start;
        std::vector<uint32_t> ids;
        for (std::size_t i = 0; i < texels; ++i) {
            const std::size_t t = i * size.texel_count() / texels;
            store.read_texel(level, uint32_t(t % size.width), uint32_t(t / size.width), std::span(data).subspan(i * V, V));
            const auto p = btf::em_start(shape, samples, std::span(data).subspan(i * V, V), 0);
            start.insert(start.end(), p.begin(), p.end());
            ids.push_back(uint32_t(i));
        }
        btf::CpuTexelObjective cpu(shape, samples, data);
        btf::VarProObjective varpro(cpu, shape, samples, data);
        auto rms = [&](const std::vector<double>& x) {
            std::vector<double> values(texels), g(texels * P);
            cpu.evaluate(ids, x, values, g);
            double sum = 0;
            for (double v : values) sum += v;
            return std::sqrt(sum / double(texels * V));
        };
        std::printf("store %s, level %zu (%ux%u), %zu texels, %s (%zu parameters), %zu samples; start RMS %.5f\n",
                    store.summary().c_str(), level, size.width, size.height, texels, shape.describe().c_str(), P, S, rms(start));
        struct Row {
            std::string solver;
            int budget;
            double rms, seconds;
        };
        std::vector<Row> rows;
        auto report = [&](const char* solver, int budget, const std::vector<double>& x, Clock::time_point t) {
            rows.push_back({solver, budget, rms(x), seconds_since(t)});
            std::printf("%-13s %8d %10.5f %9.2f\n", solver, budget, rows.back().rms, rows.back().seconds);
            std::fflush(stdout);
        };
        std::printf("%-13s %8s %10s %9s\n", "solver", "budget", "RMS", "seconds");
        for (const int budget : budgets) {
            btf::LbfgsOptions o;
            o.max_iterations = budget;
            o.gradient_tolerance = 0;
            o.function_tolerance = 0;
            {
                std::vector<double> x = start;
                o.free_parameters = btf::free_parameter_mask(shape);
                const auto t = Clock::now();
                btf::minimize_batch(cpu, ids, x, o);
                report("lbfgs", budget, x, t);
            }
            {
                std::vector<double> x = start;
                o.free_parameters = btf::varpro_free_mask(shape);
                const auto t = Clock::now();
                btf::minimize_batch(varpro, ids, x, o);
                varpro.project(ids, x);
                report("lbfgs+varpro", budget, x, t);
            }
            {
                std::vector<double> x = start;
                ceres::GradientProblem problem(new TileSum(cpu, texels, P));
                ceres::GradientProblemSolver::Options co;
                co.line_search_direction_type = ceres::LBFGS;
                co.max_num_iterations = budget;
                co.function_tolerance = 0, co.gradient_tolerance = 0, co.parameter_tolerance = 0;
                co.logging_type = ceres::SILENT;
                ceres::GradientProblemSolver::Summary summary;
                const auto t = Clock::now();
                ceres::Solve(co, problem, x.data(), &summary);
                report("ceres-lbfgs", budget, x, t);
            }
        }
        for (const int budget : lm_budgets) {
            std::vector<double> x = start;
            const auto t = Clock::now();
            for (std::size_t i = 0; i < texels; ++i) {
                ceres::Problem problem;
                double* block = &x[i * P];
                for (std::size_t s = 0; s < S; ++s) {
                    auto* cost = new ceres::DynamicAutoDiffCostFunction<SampleResidual, 8>(
                        new SampleResidual{&shape, samples.lights[s], samples.views[s], &data[i * V + 3 * s]});
                    cost->AddParameterBlock(int(P));
                    cost->SetNumResiduals(3);
                    problem.AddResidualBlock(cost, nullptr, block);
                }
                ceres::Solver::Options so;
                so.linear_solver_type = ceres::DENSE_QR;
                so.max_num_iterations = budget;
                so.function_tolerance = 0, so.gradient_tolerance = 0, so.parameter_tolerance = 0;
                so.logging_type = ceres::SILENT;
                so.num_threads = 2;
                ceres::Solver::Summary summary;
                ceres::Solve(so, &problem, &summary);
            }
            report("ceres-lm", budget, x, t);
        }
        // At equal time: the fitter's default against every other row.
        std::printf("\nat equal time: the lowest lbfgs+varpro RMS within each row's seconds (ratio < 1: the row is better)\n");
        for (const Row& r : rows) {
            if (r.solver == "lbfgs+varpro") continue;
            const Row* best = nullptr;
            for (const Row& v : rows)
                if (v.solver == "lbfgs+varpro" && v.seconds <= r.seconds && (!best || v.rms < best->rms)) best = &v;
            if (best)
                std::printf("%-13s %8d: RMS %.5f in %.2f s; lbfgs+varpro %.5f in %.2f s (budget %d): ratio %.3f\n", r.solver.c_str(),
                            r.budget, r.rms, r.seconds, best->rms, best->seconds, best->budget, r.rms / best->rms);
            else
                std::printf("%-13s %8d: RMS %.5f in %.2f s; faster than any lbfgs+varpro row\n", r.solver.c_str(), r.budget, r.rms,
                            r.seconds);
        }
        return 0;
    });
}
