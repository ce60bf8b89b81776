// bench_varpro: does variable projection (solving the amplitudes F by least squares inside the
// objective) cut the iterations of the per-texel fit? Plain L-BFGS over all parameters against
// L-BFGS over the nonlinear ones with F projected, on the same texels, starts and budgets, with the
// double CPU objective (the device kernel computes the same E_b and gradient).
//
//   bench_varpro STORE_DIR [--level L] [--texels N] [--lobes J] [--modes K]
//
// Prints, per iteration budget, the mean RMS over the texels for both, and their ratio.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "em_start.h"
#include "error.h"
#include "level_store.h"
#include "texel_objectives.h"

int main(int argc, char** argv) {
    try {
        std::string store_dir;
        std::size_t level = 0, texels = 8;
        uint32_t lobes = 20, modes = 3;
        for (int i = 1; i < argc; ++i) {
            const std::string a = argv[i];
            auto next = [&] {
                btf::require(i + 1 < argc, a, " needs a value");
                return std::string(argv[++i]);
            };
            if (a == "--level") level = std::stoul(next());
            else if (a == "--texels") texels = std::stoul(next());
            else if (a == "--lobes") lobes = uint32_t(std::stoul(next()));
            else if (a == "--modes") modes = uint32_t(std::stoul(next()));
            else if (a == "--help" || a == "-h") {
                std::puts("bench_varpro STORE_DIR [--level L (0)] [--texels N (8)] [--lobes J (20)] [--modes K (3)]");
                return 0;
            } else if (store_dir.empty()) store_dir = a;
            else btf::fail("unexpected argument '", a, "'");
        }
        btf::require(!store_dir.empty(), "usage: bench_varpro STORE_DIR (a level store folder, e.g. from btf-ingest --store)");
        const btf::LevelStore store = btf::LevelStore::open(store_dir);
        const btf::ModelShape shape{lobes, modes, btf::Reparam::optimal};
        const btf::LevelSize size = store.level_size(level);
        texels = std::min(texels, size.texel_count());
        const std::size_t P = shape.param_count(), V = store.values_per_texel();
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
        std::printf("store %s, level %zu (%ux%u), %zu texels, %s, %zu samples; start RMS %.5f\n", store.summary().c_str(),
                    level, size.width, size.height, texels, shape.describe().c_str(), store.sample_count(), rms(start));
        std::printf("%10s %12s %12s %8s %10s %10s\n", "iterations", "plain RMS", "varpro RMS", "ratio", "plain s", "varpro s");
        for (int budget : {25, 50, 100, 200, 400}) {
            btf::LbfgsOptions o;
            o.max_iterations = budget;
            o.gradient_tolerance = 0;
            o.function_tolerance = 0;
            std::vector<double> plain = start, projected = start;
            o.free_parameters = btf::free_parameter_mask(shape);
            const auto t0 = std::chrono::steady_clock::now();
            btf::minimize_batch(cpu, ids, plain, o);
            const auto t1 = std::chrono::steady_clock::now();
            o.free_parameters = btf::varpro_free_mask(shape);
            btf::minimize_batch(varpro, ids, projected, o);
            varpro.project(ids, projected);
            const auto t2 = std::chrono::steady_clock::now();
            const double a = rms(plain), b = rms(projected);
            std::printf("%10d %12.5f %12.5f %8.3f %10.2f %10.2f\n", budget, a, b, b / a,
                        std::chrono::duration<double>(t1 - t0).count(), std::chrono::duration<double>(t2 - t1).count());
            std::fflush(stdout);
        }
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_varpro: error: %s\n", e.what());
        return 1;
    }
}
