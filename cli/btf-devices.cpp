// btf-devices: lists the Vulkan devices and marks the one the btf commands would use; with
// --self-test, checks the texel_sse kernel against its CPU twin on that device.
#include <cstdio>
#include <string>

#include "cli_common.h"
#include "kernels/texel_error.h"
#include "vk/vulkan.h"

namespace {

constexpr std::size_t kSamples = 81;  // a Bonn-sized texel: 81 samples x 3 channels
constexpr uint32_t kChannels = 3;

// Runs the kernel in both precisions on random data; throws btf::Error when either is off.
void self_test(const btf::vk::ContextOptions& options, std::size_t texels) {
    btf::vk::Context ctx(options);
    std::printf("self-test on %s\n", ctx.describe().c_str());
    bool passed = true;
    for (const btf::Precision precision : {btf::Precision::fp32, btf::Precision::fp16}) {
        const auto check = btf::check_texel_error_kernel(ctx, precision, texels, kSamples * kChannels, kChannels, true);
        char device_time[64] = "not measurable here (no timestamps)";
        if (check.device_ms) std::snprintf(device_time, sizeof device_time, "%.2f ms", *check.device_ms);
        std::printf("texel_sse %s: %zu texels x %zu values: max relative error %.3g (texel %zu), total %.3g, "
                    "tolerance %.3g; device time %s%s\n",
                    std::string(btf::precision_name(precision)).c_str(), texels, kSamples * kChannels,
                    check.comparison.max_texel_relative_error, check.comparison.worst_texel,
                    check.comparison.total_relative_error, check.tolerance, device_time,
                    check.passed() ? "" : "  FAILED");
        passed = passed && check.passed();
    }
    if (ctx.validation_enabled()) std::printf("validation errors: %zu\n", ctx.validation_error_count());
    btf::require(passed, "self-test failed: the kernel is further from its CPU twin than the tolerance");
    btf::require(ctx.validation_error_count() == 0, "self-test failed: Vulkan validation reported errors");
    std::printf("self-test passed\n");
}

}  // namespace

int main(int argc, const char** argv) {
    return btf::run_main("btf-devices", [&]() -> int {
        btf::CommandLine line("btf-devices", "[--device INDEX|NAME] [--self-test [--texels N]] [--validation]",
                              "Lists the Vulkan devices; '*' marks the one btf commands use. The choice is --device, else\n"
                              "$BTF_DEVICE (an index or a part of the name), else the first discrete GPU, then integrated,\n"
                              "virtual, CPU (Mesa's lavapipe runs anywhere).");
        btf::vk::ContextOptions options;
        bool run_self_test = false, validation = false;
        std::size_t texels = 20000;
        line.text("--device", options.device, "INDEX|NAME", "the device to use, as an index in this list or a part of its name");
        line.flag("--self-test", run_self_test,
                  "run the texel_sse kernel against its double-precision CPU twin on random data on the chosen device, fp32 and "
                  "fp16; print the largest relative error and the device time; exit 1 when an error exceeds its tolerance");
        line.number("--texels", texels, "N", std::size_t{1}, std::size_t{1} << 26, "texels in the self-test (default 20000)");
        line.flag("--validation", validation,
                  "enable the Khronos validation layer for the self-test (as BTF_VALIDATION=1 does)");
        if (!line.parse(argc, argv)) return 0;
        if (validation) options.validation = true;  // else BTF_VALIDATION decides

        const auto devices = btf::vk::Context::list_devices();
        const std::size_t chosen = btf::vk::choose_device(devices, options);  // lists the devices when none matches
        for (std::size_t i = 0; i < devices.size(); ++i)
            std::printf("%s %zu: %s\n", i == chosen ? "*" : " ", i, devices[i].describe().c_str());

        if (run_self_test) self_test(options, texels);
        return 0;
    });
}
