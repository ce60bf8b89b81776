// bench_objective: throughput of the SRBF objective + gradient (shaders/srbf_objective.comp) on the
// Vulkan device, side by side in one run with the same math as optimised native C++ on this CPU
// (bench/native_srbf.cpp), for the level-0 workload of a Bonn material: 81 x 81 directions, RGB,
// fp16 data, J = 20, K = 3, optimal reparameterization (all of it adjustable).
//
//   bench_objective [--texels N] [--lobes J] [--modes K] [--repeat R] [--device NAME|INDEX] [--lanes-only]
//                   [--sample-blocks B1,B2,...]
//
// Prints, per implementation, the time of one evaluation of N texels, lobe evaluations per second
// (texels x samples x lobes / s), achieved GFLOP/s (by the flop count of the kernel's arithmetic,
// exp not counted), the estimate for all 256 x 256 texels, and the ratio device/native on a line of
// its own. Both must agree on the objective (printed). --sample-blocks adds lanes kernels with those
// samples per lane and step (LanesSampleBlocks), objective and Gram, measured in the same
// interleaved rounds as the default ones: the A/B of that choice in one process.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <Imath/half.h>
#include <omp.h>

#include "base/error.h"
#include "base/parse.h"
#include "base/resources.h"
#include "command_line/command_line.h"
#include "native_srbf.h"
#include "fit/texel_objectives.h"
#include "kernels/srbf_kernels.h"

namespace {

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// Flops of one (texel, sample, lobe) in the kernel, an FMA counted as 2: phase A (psi . xi and the
// exponent per mode, the prediction) 7K + 6, phase B (the lobe's gradient) 12 + 15K, phase C
// (dE/dpsi) 6 + 7K. exp is not counted.
double flops_per_lobe_sample(uint32_t K) { return 24.0 + 29.0 * K; }

}  // namespace

int main(int argc, char** argv) {
    return btf::run_main("bench_objective", [&] {
        std::size_t texels = 1024;
        uint32_t lobes = 20, modes = 3;
        int repeat = 3;
        std::string device;
        bool with_chunks = true;
        btf::CommandLine line("bench_objective", "[options]",
                              "Objective+gradient throughput: Vulkan kernel vs native C++ (-O3 -march=native, all cores).");
        bool lanes_only = false;
        line.number("--texels", texels, "N", std::size_t{1}, std::size_t{1} << 24, "Texels (default 1024)");
        line.number("--lobes", lobes, "J", 1u, 64u, "Lobes (default 20)");
        line.number("--modes", modes, "K", 1u, 4u, "Modes per lobe (default 3)");
        line.number("--repeat", repeat, "R", 1, 1000, "Repetitions of each measurement (default 3)");
        line.text("--device", device, "D", "Vulkan device (as btf-fit's --device)");
        line.flag("--lanes-only", lanes_only, "Measure the per-lane kernel only, not the chunked one");
        std::string block_list;
        line.text("--sample-blocks", block_list, "B1,B2,...",
                  "Also measure lanes kernels with these samples per lane and step (objective and Gram; 1 to 8)");
        if (!line.parse(argc, argv)) return 0;
        std::vector<uint32_t> extra_blocks;
        if (!block_list.empty()) {
            const auto blocks = btf::parse_number_list<uint32_t>(block_list);
            const bool in_range = blocks && std::all_of(blocks->begin(), blocks->end(), [](uint32_t b) {
                return b >= 1 && b <= btf::LanesSampleBlocks::kMax;
            });
            btf::require(in_range, "--sample-blocks: '", block_list, "' is not a comma-separated list of blocks of 1 to ",
                         btf::LanesSampleBlocks::kMax, " samples");
            extra_blocks = *blocks;
        }
        with_chunks = !lanes_only;
        const btf::ModelShape shape{lobes, modes, btf::Reparam::optimal};
        shape.validate();
        const std::size_t P = shape.param_count();

        // The Bonn sampling, random fp16 data in [0, 1], parameters near the default start.
        const btf::DirectionSet bonn = btf::DirectionSet::bonn81();
        std::vector<btf::Vec3> lights, views;
        for (std::size_t v = 0; v < 81; ++v)
            for (std::size_t l = 0; l < 81; ++l) lights.push_back(bonn[l]), views.push_back(bonn[v]);
        const std::size_t S = lights.size();
        std::mt19937_64 rng(1);
        std::uniform_real_distribution<float> u(0, 1);
        std::vector<uint16_t> data(texels * S * 3);
        for (auto& h : data) h = Imath::half(u(rng)).bits();
        const auto start = btf::default_params(shape);
        std::vector<float> params(texels * P);
        for (std::size_t t = 0; t < texels; ++t)
            for (std::size_t p = 0; p < P; ++p) params[t * P + p] = float(start[p]) + 0.3f * (u(rng) - 0.5f);
        for (std::size_t t = 0; t < texels; ++t)
            for (uint32_t j = 0; j < lobes; ++j)
                for (std::size_t c = 0; c < 3; ++c) params[t * P + shape.lobe_offset(j) + c] = 0.1f * u(rng);
        const btf::SampleDirections samples{lights, views, {}};
        const double lobe_samples = double(texels) * double(S) * lobes;
        const double flops = lobe_samples * flops_per_lobe_sample(modes);
        const double full = 256.0 * 256.0 / double(texels);

        btf::vk::ContextOptions options;
        options.device = device;
        btf::vk::Context ctx(options);
        std::printf("workload: %zu texels x %zu samples x RGB, %s, fp16 data; %.3g lobe evaluations, %.3g flop per evaluation\n",
                    texels, S, shape.describe().c_str(), lobe_samples, flops);
        std::printf("cpu:      %s, %s\n", btf::cpu_model().c_str(), btf::cpu_vector_width().c_str());
        std::printf("device:   %s\n", ctx.describe().c_str());
        std::printf("native:   %d OpenMP threads, %u hardware threads, CPU %.0f MHz\n", omp_get_max_threads(),
                    std::thread::hardware_concurrency(), btf::cpu_mhz());

        // Both organisations of the kernel (srbf_kernels.h), the lanes one with other sample blocks where
        // asked, and the native rival.
        std::vector<std::unique_ptr<btf::SrbfObjectiveKernel>> kernels;
        std::vector<std::string> names;
        const auto add_kernel = [&](std::string name, btf::ObjectiveLayout layout, btf::LanesSampleBlocks blocks) {
            kernels.push_back(std::make_unique<btf::SrbfObjectiveKernel>(ctx, shape, btf::Precision::fp16, layout, blocks));
            kernels.back()->set_samples(samples);
            kernels.back()->set_data(std::as_bytes(std::span(data)), texels);
            names.push_back(std::move(name));
        };
        add_kernel("vulkan lanes", btf::ObjectiveLayout::lanes, {});
        std::printf("lanes:    %u samples per lane and step in the objective, %u in the Gram (the defaults)\n",
                    kernels[0]->sample_blocks().objective, kernels[0]->sample_blocks().gram);
        if (with_chunks) add_kernel("vulkan chunks", btf::ObjectiveLayout::chunks, {});
        for (const uint32_t block : extra_blocks)
            add_kernel(btf::cat("lanes block ", block), btf::ObjectiveLayout::lanes, {block, block});
        std::vector<uint32_t> slots(texels);
        for (std::size_t i = 0; i < texels; ++i) slots[i] = uint32_t(i);
        std::vector<double> e_gpu(texels), e_cpu(texels);
        std::vector<float> g_gpu(texels * P), g_cpu(texels * P);
        const btf::bench::NativeSrbfObjective native(shape, samples);

        // Warm-up (pipeline compilation, page faults), then interleaved repeats so that all see the
        // same machine load.
        const auto compile_start = std::chrono::steady_clock::now();
        for (auto& k : kernels) k->evaluate(slots, params, e_gpu, g_gpu);
        std::printf("first evaluation (includes the driver's shader compilation): %.2f s\n",
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - compile_start).count());
        native.evaluate(data, params, texels, e_cpu, g_cpu);
        std::vector<std::vector<double>> t_gpu(kernels.size()), t_device(kernels.size()), t_gram(kernels.size());
        std::vector<double> t_cpu, t_varpro;
        const auto has_gram = [&](std::size_t k) { return kernels[k]->layout() == btf::ObjectiveLayout::lanes; };
        // Variable projection's extra cost (the fitter's default, texel_objectives.h): the Gram
        // kernel alone, and a whole projected evaluation (Gram, host solves, objective).
        std::vector<float> gram_out(texels * kernels[0]->gram_size());
        btf::DeviceVarProObjective varpro(*kernels[0]);
        const std::vector<double> params_d(params.begin(), params.end());
        std::vector<double> g_varpro(texels * P);
        for (std::size_t k = 0; k < kernels.size(); ++k)  // the Gram pipelines' compilation, outside the rounds
            if (has_gram(k)) kernels[k]->gram(slots, params, gram_out);
        // The objective as variable projection evaluates it (the amplitudes held, srbf_kernels.h), on the
        // first kernel.
        std::vector<double> t_held;
        kernels[0]->evaluate(slots, params, e_gpu, g_gpu, btf::Amplitudes::held);
        for (int r = 0; r < repeat; ++r) {
            for (std::size_t k = 0; k < kernels.size(); ++k) {
                const auto t0 = std::chrono::steady_clock::now();
                kernels[k]->evaluate(slots, params, e_gpu, g_gpu);
                t_gpu[k].push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
                if (kernels[k]->last_device_ms()) t_device[k].push_back(*kernels[k]->last_device_ms() / 1e3);
            }
            const auto t1 = std::chrono::steady_clock::now();
            native.evaluate(data, params, texels, e_cpu, g_cpu);
            t_cpu.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count());
            for (std::size_t k = 0; k < kernels.size(); ++k) {
                if (!has_gram(k)) continue;
                const auto t2 = std::chrono::steady_clock::now();
                kernels[k]->gram(slots, params, gram_out);
                t_gram[k].push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t2).count());
            }
            const auto t4 = std::chrono::steady_clock::now();
            kernels[0]->evaluate(slots, params, e_gpu, g_gpu, btf::Amplitudes::held);
            t_held.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t4).count());
            std::vector<double> e_varpro(texels);
            const auto t3 = std::chrono::steady_clock::now();
            varpro.evaluate(slots, params_d, e_varpro, g_varpro);
            t_varpro.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t3).count());
        }
        // Every kernel's results against native: relative objective and gradient (of its norm) differences.
        std::vector<std::pair<double, double>> worst(kernels.size());
        for (std::size_t k = 0; k < kernels.size(); ++k) {
            kernels[k]->evaluate(slots, params, e_gpu, g_gpu);
            auto& [worst_e, worst_g] = worst[k];
            for (std::size_t t = 0; t < texels; ++t) {
                worst_e = std::max(worst_e, std::abs(e_gpu[t] - e_cpu[t]) / std::max(e_cpu[t], 1e-30));
                double norm = 0, diff = 0;
                for (std::size_t p = 0; p < P; ++p) {
                    norm += double(g_cpu[t * P + p]) * double(g_cpu[t * P + p]);
                    diff = std::max(diff, double(std::abs(g_gpu[t * P + p] - g_cpu[t * P + p])));
                }
                worst_g = std::max(worst_g, diff / std::max(std::sqrt(norm), 1e-30));
            }
        }

        auto row = [&](const char* name, double seconds) {
            std::printf("%-22s %10.4f s %12.3g lobe-evals/s %9.2f GFLOP/s   full 256x256 level: %8.1f s\n", name, seconds,
                        lobe_samples / seconds, flops / seconds / 1e9, seconds * full);
        };
        const double cpu = median(t_cpu);
        std::printf("\n%-22s %12s %25s %16s\n", "implementation", "per eval", "throughput", "");
        for (std::size_t k = 0; k < kernels.size(); ++k) {
            row(btf::cat(names[k], " (wall)").c_str(), median(t_gpu[k]));
            if (!t_device[k].empty()) row(btf::cat(names[k], " (device)").c_str(), median(t_device[k]));
        }
        row("native C++", cpu);
        for (std::size_t k = 0; k < kernels.size(); ++k) {
            if (!has_gram(k)) continue;
            const std::string name = k == 0 ? "vulkan Gram" : btf::cat(names[k], " Gram");
            std::printf("%-22s %10.4f s   (lanes layout; %.2f x its objective evaluation)\n", btf::cat(name, " (wall)").c_str(),
                        median(t_gram[k]), median(t_gram[k]) / median(t_gpu[k]));
        }
        std::printf("%-22s %10.4f s   (%s without the amplitudes' gradient; %.2f x with it)\n", "amplitudes held (wall)",
                    median(t_held), names[0].c_str(), median(t_held) / median(t_gpu[0]));
        std::printf("%-22s %10.4f s   (Gram + host solves + objective, amplitudes held; %.2f x the full objective)\n",
                    "variable projection", median(t_varpro), median(t_varpro) / median(t_gpu[0]));
        const btf::ObjectiveLayout chosen = btf::resolve_layout(ctx, btf::ObjectiveLayout::automatic);
        btf::require(chosen == btf::ObjectiveLayout::lanes || with_chunks, "this device's default layout is chunks: drop --lanes-only");
        const double gpu = median(t_gpu[chosen == btf::ObjectiveLayout::lanes ? 0 : 1]);
        for (std::size_t k = 0; k < kernels.size(); ++k)
            std::printf("agreement (%s vs native): objective max relative difference %.2g, gradient %.2g (of its norm)\n",
                        names[k].c_str(), worst[k].first, worst[k].second);
        std::printf("transfers per evaluation: %zu bytes (parameters in, objective and gradient out); data on the device: %zu bytes\n",
                    kernels[0]->last_transfer_bytes(), data.size() * sizeof(uint16_t));
        std::printf("data read by the kernel per evaluation: %.3g bytes (%.2f bytes per lobe evaluation)\n",
                    double(data.size() * 2 + texels * P * 4 * 2), double(data.size() * 2 + texels * P * 8) / lobe_samples);
        const double mhz = btf::cpu_mhz();
        if (mhz > 0) {
            const double peak256 = std::thread::hardware_concurrency() * mhz * 1e6 * 32 / 1e9;  // 2 FMA x 8 lanes x 2
            std::printf("nominal peak at %.0f MHz, %u cores, 2 FMA units: %.0f GFLOP/s with 256-bit vectors (lavapipe's width), "
                        "%.0f with 512-bit\n", mhz, std::thread::hardware_concurrency(), peak256, 2 * peak256);
        }
        std::printf("ratio vulkan/native (throughput, wall, the device's default layout: %s): %.3f\n",
                    chosen == btf::ObjectiveLayout::lanes ? "lanes" : "chunks", cpu / gpu);
        return 0;
    });
}
