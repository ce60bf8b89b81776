// btf-devices: lists the Vulkan devices and marks the one the btf commands would use; with
// --self-test, checks the texel_sse kernel against its CPU twin on that device.
#include <cstdio>
#include <string>

#include <OpenImageIO/argparse.h>

#include "cli_common.h"
#include "base/version.h"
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
    if (btf::print_version_if_asked("btf-devices", argc, argv)) return 0;
    return btf::cli::run_main("btf-devices", [&]() -> int {
        OIIO::ArgParse ap;
        ap.intro("btf-devices: lists the Vulkan devices; '*' marks the one btf commands use.\n"
                 "The choice is --device, else $BTF_DEVICE (an index or a part of the name), else the first\n"
                 "discrete GPU, then integrated, virtual, CPU (Mesa's lavapipe runs anywhere).")
            .usage("btf-devices [--device INDEX|NAME] [--self-test [--texels N]] [--validation]")
            .exit_on_error(false)
            .add_help(false);  // ours returns instead of exiting, like every other way out of here
        ap.arg("--version").help("Print the version and the commit it was built from, and exit");
        ap.arg("--help").help("print this help").action(OIIO::ArgParse::store_true());
        ap.arg("--device INDEX|NAME").help("the device to use, as an index in this list or a part of its name");
        ap.arg("--self-test")
            .help("run the texel_sse kernel against its double-precision CPU twin on random data on the chosen "
                  "device, fp32 and fp16; print the largest relative error and the device time; exit 1 when "
                  "an error exceeds its tolerance")
            .action(OIIO::ArgParse::store_true());
        ap.arg("--texels N").help("texels in the self-test (default 20000)").defaultval(20000);
        ap.arg("--validation")
            .help("enable the Khronos validation layer for the self-test (as BTF_VALIDATION=1 does)")
            .action(OIIO::ArgParse::store_true());
        if (ap.parse_args(argc, argv) < 0) {
            std::fprintf(stderr, "btf-devices: %s\n", ap.geterror().c_str());
            ap.briefusage();
            return 2;
        }
        if (ap["help"].get<int>()) {
            ap.print_help();
            return 0;
        }
        const int texels = ap["texels"].get<int>();
        if (texels < 1) {
            std::fprintf(stderr, "btf-devices: --texels must be at least 1, not %d\n", texels);
            return 2;
        }

        btf::vk::ContextOptions options;
        options.device = ap["device"].get<std::string>();
        if (ap["validation"].get<int>()) options.validation = true;

        const auto devices = btf::vk::Context::list_devices();
        const std::size_t chosen = btf::vk::choose_device(devices, options);  // lists the devices when none matches
        for (std::size_t i = 0; i < devices.size(); ++i)
            std::printf("%s %zu: %s\n", i == chosen ? "*" : " ", i, devices[i].describe().c_str());

        if (ap["self-test"].get<int>()) self_test(options, static_cast<std::size_t>(texels));
        return 0;
    });
}
