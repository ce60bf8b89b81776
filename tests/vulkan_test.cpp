// The Vulkan layer (compute/vk/vulkan.h) on whatever device is here: lavapipe where there is no GPU.
#include "vk/vulkan.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cstdlib>
#include <iostream>
#include <numeric>
#include <optional>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_support.h"

namespace btf::vk {
namespace {

using ::testing::HasSubstr;

// Sets (or, with nullopt, unsets) an environment variable for one scope.
class ScopedEnv {
public:
    ScopedEnv(const char* name, std::optional<std::string> value) : name_(name) {
        if (const char* old = std::getenv(name)) old_ = old;
        if (value) ::setenv(name, value->c_str(), 1);
        else ::unsetenv(name);
    }
    ~ScopedEnv() {
        if (old_) ::setenv(name_, old_->c_str(), 1);
        else ::unsetenv(name_);
    }
    ScopedEnv(const ScopedEnv&) = delete;
    ScopedEnv& operator=(const ScopedEnv&) = delete;

private:
    const char* name_;
    std::optional<std::string> old_;
};

ContextOptions validated(ContextOptions options = {}) {
    options.validation = true;  // where the layer is installed; said once and skipped otherwise
    return options;
}

TEST(VulkanCheck, NamesTheCallAndTheResult) {
    EXPECT_NO_THROW(check(VK_SUCCESS, "vkCreateBuffer"));
    EXPECT_EQ(test::error_of([] { check(VK_ERROR_OUT_OF_DEVICE_MEMORY, "vkCreateBuffer (device buffer 'data', ", format_bytes(12u << 20), ")"); }),
              "vkCreateBuffer (device buffer 'data', 12 MiB) failed: VK_ERROR_OUT_OF_DEVICE_MEMORY");
    EXPECT_EQ(test::error_of([] { check(VK_TIMEOUT, "vkWaitForFences"); }), "vkWaitForFences failed: VK_TIMEOUT");
    EXPECT_STREQ(result_name(VK_ERROR_DEVICE_LOST), "VK_ERROR_DEVICE_LOST");
    EXPECT_STREQ(result_name(static_cast<VkResult>(-12345)), "VkResult(-12345)");
}

TEST(VulkanCheck, FormatsSizesAndVersions) {
    EXPECT_EQ(format_bytes(0), "0 B");
    EXPECT_EQ(format_bytes(1023), "1023 B");
    EXPECT_EQ(format_bytes(1536), "1.5 KiB");
    EXPECT_EQ(format_bytes(uint64_t{12} << 20), "12 MiB");
    EXPECT_EQ(format_bytes(uint64_t{3} << 30), "3.0 GiB");
    EXPECT_EQ(format_version(VK_MAKE_API_VERSION(0, 1, 3, 230)), "1.3.230");
}

// What the benchmarks print beside their numbers (base/resources.h). On x86-64 Linux /proc/cpuinfo has
// a model name, a clock and flags, and SSE2 is the baseline, so none of them may come out unknown.
TEST(VulkanCheck, DescribesTheCpu) {
    EXPECT_THAT(cpu_vector_width(), ::testing::AnyOf("AVX-512 (512-bit)", "AVX2 (256-bit)", "AVX (256-bit)",
                                                     "SSE (128-bit)", "unknown"));
#if defined(__x86_64__) && defined(__linux__)
    EXPECT_NE(cpu_model(), "unknown");
    EXPECT_NE(cpu_vector_width(), "unknown");
    EXPECT_GT(cpu_mhz(), 0.0);
#endif
}

// choose_device on made-up lists: the ranking and the matching, without a driver.
DeviceInfo fake(uint32_t index, std::string name, VkPhysicalDeviceType type, bool usable = true) {
    DeviceInfo d;
    d.index = index;
    d.name = std::move(name);
    d.type = type;
    d.driver = "fake";
    d.api_version = VK_API_VERSION_1_3;
    d.usable = usable;
    return d;
}

TEST(VulkanDeviceChoice, RanksDiscreteThenIntegratedThenVirtualThenCpu) {
    const ScopedEnv no_env("BTF_DEVICE", std::nullopt);
    const std::vector<DeviceInfo> devices = {
        fake(0, "llvmpipe", VK_PHYSICAL_DEVICE_TYPE_CPU),
        fake(1, "Virtio GPU", VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU),
        fake(2, "Intel Iris", VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU),
        fake(3, "NVIDIA H100 (old driver)", VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU, false),
        fake(4, "NVIDIA H100", VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU),
        fake(5, "NVIDIA H100", VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU),
    };
    EXPECT_EQ(choose_device(devices, {}), 4u);  // unusable 3 skipped; 4 before 5
    EXPECT_EQ(choose_device(std::span(devices).first(3), {}), 2u);
    EXPECT_EQ(choose_device(std::span(devices).first(2), {}), 1u);
    EXPECT_EQ(choose_device(std::span(devices).first(1), {}), 0u);

    ContextOptions options;
    options.device = "1";
    EXPECT_EQ(choose_device(devices, options), 1u);
    options.device = "nvidia";  // case-insensitive; the usable one ranked first
    EXPECT_EQ(choose_device(devices, options), 4u);
    options.device = "pipe";
    EXPECT_EQ(choose_device(devices, options), 0u);
    options.device = "3";
    EXPECT_THAT(test::error_of([&] { choose_device(devices, options); }), HasSubstr("device 3 (from the device option) is not usable"));
    options.device = "old driver";
    EXPECT_THAT(test::error_of([&] { choose_device(devices, options); }), HasSubstr("matches no usable Vulkan device"));
    EXPECT_THAT(test::error_of([] { choose_device({}, {}); }), HasSubstr("no Vulkan device found"));
    const std::vector<DeviceInfo> unusable = {fake(0, "old", VK_PHYSICAL_DEVICE_TYPE_CPU, false)};
    EXPECT_THAT(test::error_of([&] { choose_device(unusable, {}); }), HasSubstr("no usable Vulkan device"));
}

TEST(VulkanDeviceChoice, OptionWinsOverEnvironment) {
    const ScopedEnv env("BTF_DEVICE", "integrated");
    const std::vector<DeviceInfo> devices = {fake(0, "llvmpipe", VK_PHYSICAL_DEVICE_TYPE_CPU),
                                             fake(1, "integrated thing", VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU)};
    EXPECT_EQ(choose_device(devices, {}), 1u);
    ContextOptions options;
    options.device = "0";
    EXPECT_EQ(choose_device(devices, options), 0u);
}

TEST(VulkanContext, CreatesAndDescribesTheDevice) {
    Context ctx(validated());
    std::cout << "device: " << ctx.describe() << "\n"
              << "validation: " << (ctx.validation_enabled() ? "on" : "off") << ", timestamp bits "
              << ctx.timestamp_valid_bits() << "\n";
    EXPECT_FALSE(ctx.device_info().name.empty());
    EXPECT_THAT(ctx.describe(), HasSubstr(ctx.device_info().name));
    EXPECT_THAT(ctx.describe(), HasSubstr("Vulkan 1."));
    EXPECT_TRUE(ctx.device_info().usable);
    EXPECT_NE(ctx.device(), VK_NULL_HANDLE);
    EXPECT_NE(ctx.queue(), VK_NULL_HANDLE);
    EXPECT_GE(ctx.limits().maxComputeWorkGroupCount[0], 65535u);

    // The context chose what choose_device chooses from the static list.
    const auto devices = Context::list_devices();
    ASSERT_FALSE(devices.empty());
    const auto chosen = choose_device(devices, {});
    EXPECT_EQ(devices[chosen].name, ctx.device_info().name);
    EXPECT_EQ(ctx.device_info().index, chosen);
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(VulkanContext, ChoosesByIndexAndNameFromEnvironment) {
    const auto devices = Context::list_devices();
    for (const auto& d : devices) {
        if (!d.usable) continue;
        {
            const ScopedEnv env("BTF_DEVICE", std::to_string(d.index));
            Context ctx(validated());
            EXPECT_EQ(ctx.device_info().index, d.index);
            EXPECT_EQ(ctx.validation_error_count(), 0u);
        }
        {
            // A part of the name in other case: the first usable match ranked by type, which has this name.
            std::string part = d.name.substr(0, std::min<std::size_t>(d.name.size(), 6));
            std::transform(part.begin(), part.end(), part.begin(), [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
            const ScopedEnv env("BTF_DEVICE", part);
            Context ctx(validated());
            EXPECT_EQ(ctx.device_info().name.substr(0, part.size()), d.name.substr(0, part.size()));
            EXPECT_EQ(ctx.validation_error_count(), 0u);
        }
    }
}

TEST(VulkanContext, BadChoiceListsTheDevices) {
    const auto devices = Context::list_devices();
    {
        const ScopedEnv env("BTF_DEVICE", "no-such-device");
        const std::string message = test::error_of([] { Context ctx(validated()); });
        EXPECT_THAT(message, HasSubstr("'no-such-device' (from BTF_DEVICE) matches no usable Vulkan device"));
        EXPECT_THAT(message, HasSubstr("available devices:"));
        for (const auto& d : devices) EXPECT_THAT(message, HasSubstr(d.name));
    }
    ContextOptions options = validated();
    options.device = "99";
    const std::string message = test::error_of([&] { Context ctx(options); });
    EXPECT_THAT(message, HasSubstr("device index 99 (from the device option) is out of range"));
    EXPECT_THAT(message, HasSubstr(devices[0].name));
}

TEST(VulkanContext, MovesWithItsValidationLog) {
    Context moved(validated());
    Context ctx(std::move(moved));
    {
        Buffer buffer(ctx, 64, "after move");  // objects point to the state, which did not move
        buffer.upload(std::vector<float>{1, 2});
        EXPECT_EQ(buffer.download_vector<float>(2), (std::vector<float>{1, 2}));
    }
    EXPECT_EQ(ctx.validation_error_count(), 0u);
    ctx = Context(validated());  // destroys the first context's device: its objects must be gone
    Buffer again(ctx, 64, "after assignment");
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

// A deliberate misuse must be reported, or the zero counts the other tests end with prove nothing.
TEST(VulkanValidation, CatchesAnInvalidCall) {
    Context ctx(validated());
    if (!ctx.validation_enabled()) GTEST_SKIP() << "VK_LAYER_KHRONOS_validation is not installed";
    VkBufferCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
    info.size = 0;  // VUID-VkBufferCreateInfo-size-00912: size must be greater than 0
    info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    VkBuffer buffer = VK_NULL_HANDLE;
    std::cerr << "(a validation error about a zero-sized buffer is expected next)\n";
    const VkResult result = vkCreateBuffer(ctx.device(), &info, nullptr, &buffer);
    if (result == VK_SUCCESS && buffer != VK_NULL_HANDLE) vkDestroyBuffer(ctx.device(), buffer, nullptr);
    EXPECT_GE(ctx.validation_error_count(), 1u);
    const auto messages = ctx.validation_messages();
    ASSERT_FALSE(messages.empty());
    EXPECT_THAT(messages.front(), HasSubstr("VUID-VkBufferCreateInfo-size"));
    ctx.clear_validation_messages();
    EXPECT_TRUE(ctx.validation_messages().empty());
    EXPECT_EQ(ctx.validation_error_count(), 0);
}

class VulkanBuffer : public ::testing::TestWithParam<bool> {};

TEST_P(VulkanBuffer, RoundTrips) {
    ContextOptions options = validated();
    options.force_staging = GetParam();
    Context ctx(options);
    const VkDeviceSize size = 1001;  // not a multiple of 4
    Buffer buffer(ctx, size, "round trip");
    EXPECT_EQ(buffer.size(), size);
    if (options.force_staging) {
        EXPECT_FALSE(buffer.host_mapped());
    }
    std::cout << "host mapped: " << buffer.host_mapped() << "\n";

    std::vector<std::byte> bytes(size);
    for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<std::byte>((i * 37 + 11) & 0xff);
    buffer.upload(std::span<const std::byte>(bytes));
    std::vector<std::byte> back(size);
    buffer.download(back);
    EXPECT_EQ(back, bytes);

    // At an offset, typed.
    const std::vector<float> floats = {1.5f, -2.25f, 3.0f};
    buffer.upload(floats, 100);
    EXPECT_EQ(buffer.download_vector<float>(3, 100), floats);
    std::vector<std::byte> head(100);
    buffer.download(head);
    EXPECT_TRUE(std::equal(head.begin(), head.end(), bytes.begin()));  // untouched before the offset

    EXPECT_THAT(test::error_of([&] { buffer.upload(floats, size - 8); }), HasSubstr("runs past its end"));
    EXPECT_THAT(test::error_of([&] { (void)buffer.download_vector<float>(1, size); }), HasSubstr("runs past its end"));
    buffer.upload(std::span<const float>{}, size);  // an empty transfer at the end is fine

    Buffer moved(std::move(buffer));
    EXPECT_EQ(moved.download_vector<float>(3, 100), floats);
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST_P(VulkanBuffer, TransfersLargerThanOneStagingChunk) {
    ContextOptions options = validated();
    options.force_staging = GetParam();
    Context ctx(options);
    const std::size_t count = (std::size_t{64} << 20) / sizeof(uint32_t) + 12345;  // 64 MiB and a bit: two chunks
    std::vector<uint32_t> values(count);
    std::iota(values.begin(), values.end(), 7u);
    Buffer buffer(ctx, count * sizeof(uint32_t), "large");
    buffer.upload(values);
    const auto back = buffer.download_vector<uint32_t>(count);
    EXPECT_TRUE(back == values);
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

INSTANTIATE_TEST_SUITE_P(Paths, VulkanBuffer, ::testing::Values(false, true),
                         [](const auto& p) { return p.param ? "staging" : "direct"; });

TEST(VulkanBufferErrors, ZeroSizeIsRejected) {
    Context ctx(validated());
    EXPECT_THAT(test::error_of([&] { Buffer b(ctx, 0, "empty"); }), HasSubstr("device buffer 'empty': size 0 requested"));
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(VulkanGrid, SpreadsLargeCountsOverRows) {
    VkPhysicalDeviceLimits limits{};
    limits.maxComputeWorkGroupCount[0] = 65535;
    limits.maxComputeWorkGroupCount[1] = 65535;
    limits.maxComputeWorkGroupCount[2] = 65535;
    auto grid = workgroup_grid(1, limits);
    EXPECT_EQ(grid.groups.x, 1u);
    EXPECT_EQ(grid.groups.y, 1u);
    EXPECT_EQ(grid.items_per_row, 1u);
    grid = workgroup_grid(65535, limits);
    EXPECT_EQ(grid.groups.x, 65535u);
    EXPECT_EQ(grid.groups.y, 1u);
    grid = workgroup_grid(65536, limits);
    EXPECT_EQ(grid.groups.x, 65535u);
    EXPECT_EQ(grid.groups.y, 2u);
    EXPECT_EQ(grid.items_per_row, 65535u);
    EXPECT_EQ(grid.groups.z, 1u);
    EXPECT_NO_THROW(workgroup_grid(uint64_t{65535} * 65535, limits));
    EXPECT_THAT(test::error_of([&] { workgroup_grid(uint64_t{65535} * 65535 + 1, limits); }), HasSubstr("do not fit"));
    EXPECT_THAT(test::error_of([&] { workgroup_grid(0, limits); }), HasSubstr("0 workgroups"));
}

// shaders/texel_sse.comp as a plain pipeline: 4 storage buffers and 20 bytes of push constants.
struct SsePush {
    uint32_t texel_count, values_per_texel, channels, use_weights, texels_per_row;
};

struct SseSetup {
    Buffer data, recon, weights, sse;
    SseSetup(const Context& ctx, uint32_t texels, uint32_t values_per_texel)
        : data(ctx, uint64_t{texels} * values_per_texel * 4, "data"),
          recon(ctx, uint64_t{texels} * values_per_texel * 4, "recon"),
          weights(ctx, 4, "weights"),
          sse(ctx, uint64_t{texels} * 4, "sse") {
        data.upload(std::vector<float>(std::size_t{texels} * values_per_texel, 2.0f));
        recon.upload(std::vector<float>(std::size_t{texels} * values_per_texel, 0.5f));
    }
};

TEST(VulkanPipeline, DispatchesAndTimes) {
    Context ctx(validated());
    auto pipeline = ComputePipeline::embedded(ctx, "texel_sse_f32", 4, sizeof(SsePush));
    const uint32_t texels = 300, n = 10;
    SseSetup s(ctx, texels, n);
    pipeline.bind({s.data, s.recon, s.weights, s.sse});
    DeviceTimer timer(ctx);
    CommandBuffer cmd(ctx);
    timer.start(cmd.handle());
    pipeline.dispatch(cmd.handle(), {texels, 1, 1}, SsePush{texels, n, 1, 0, texels});
    timer.stop(cmd.handle());
    cmd.submit_and_wait("test dispatch");
    const auto sums = s.sse.download_vector<float>(texels);
    EXPECT_TRUE(std::all_of(sums.begin(), sums.end(), [](float v) { return v == 10 * 2.25f; }));
    const auto ms = timer.milliseconds();
    EXPECT_EQ(ms.has_value(), ctx.timestamp_valid_bits() > 0);
    if (ms) {
        EXPECT_GE(*ms, 0.0);
        std::cout << "device time: " << *ms << " ms\n";
    }

    // The command buffer is ready again; Context::submit records a one-off.
    s.recon.upload(std::vector<float>(std::size_t{texels} * n, 1.0f));
    pipeline.dispatch(cmd.handle(), {texels, 1, 1}, SsePush{texels, n, 1, 0, texels});
    cmd.submit_and_wait("test dispatch again");
    EXPECT_EQ(s.sse.download_vector<float>(1)[0], 10.0f);
    s.recon.upload(std::vector<float>(std::size_t{texels} * n, 3.0f));
    ctx.submit([&](VkCommandBuffer c) { pipeline.dispatch(c, {texels, 1, 1}, SsePush{texels, n, 1, 0, texels}); }, "one-off");
    EXPECT_EQ(s.sse.download_vector<float>(1, (texels - 1) * 4)[0], 10.0f);
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(VulkanPipeline, RejectsMisuse) {
    Context ctx(validated());
    const std::vector<uint32_t> not_spirv = {1, 2, 3};
    EXPECT_THAT(test::error_of([&] { ComputePipeline p(ctx, "bad", not_spirv, 4, 20); }), HasSubstr("not SPIR-V"));
    EXPECT_THAT(test::error_of([&] { ComputePipeline::embedded(ctx, "texel_sse_f32", 4, 18); }), HasSubstr("18 bytes of push constants"));
    EXPECT_THAT(test::error_of([&] { ComputePipeline::embedded(ctx, "no_such_shader", 4, 20); }),
                HasSubstr("no shader variant 'no_such_shader' is built in (there are: "));
    EXPECT_THAT(test::error_of([&] { ComputePipeline::embedded(ctx, "no_such_shader", 4, 20); }),
                HasSubstr("texel_sse_f16, texel_sse_f32"));

    auto pipeline = ComputePipeline::embedded(ctx, "texel_sse_f32", 4, sizeof(SsePush));
    SseSetup s(ctx, 4, 4);
    CommandBuffer cmd(ctx);
    EXPECT_THAT(test::error_of([&] { pipeline.dispatch(cmd.handle(), {1, 1, 1}, SsePush{}); }), HasSubstr("before its buffers were bound"));
    EXPECT_THAT(test::error_of([&] { pipeline.bind({s.data, s.recon}); }), HasSubstr("4 buffer bindings; 2 buffers"));
    pipeline.bind({s.data, s.recon, s.weights, s.sse});
    EXPECT_THAT(test::error_of([&] { pipeline.dispatch(cmd.handle(), {1, 1, 1}, uint32_t{1}); }), HasSubstr("takes 20 bytes of push constants; 4"));
    EXPECT_THAT(test::error_of([&] { pipeline.dispatch(cmd.handle(), {0, 1, 1}, SsePush{}); }), HasSubstr("dispatch of 0 x 1 x 1"));
    const uint32_t too_many = ctx.limits().maxComputeWorkGroupCount[0] + 1u;
    if (too_many != 0) {  // the limit is not UINT32_MAX
        EXPECT_THAT(test::error_of([&] { pipeline.dispatch(cmd.handle(), {too_many, 1, 1}, SsePush{}); }), HasSubstr("device's limit"));
    }

    DeviceTimer timer(ctx);
    if (timer.supported()) {
        EXPECT_THAT(test::error_of([&] { (void)timer.milliseconds(); }), HasSubstr("not both recorded"));
    }
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

// Uniform texel buffer bindings (the lanes kernels' per-sample inputs): a format outside the list, a
// buffer made without texel-buffer use and one larger than the device's texel buffers are errors
// that name them; rebinding replaces the views without validation errors.
TEST(VulkanPipeline, TexelBufferBindingsCheckTheirBuffers) {
    Context ctx(validated());
    const std::array<uint32_t, 1> one_lobe{1};
    const auto bindings_with = [](VkFormat data_format) {
        return std::vector<Binding>{Binding::texels(data_format), Binding::texels(VK_FORMAT_R32G32B32A32_SFLOAT),
                                    Binding::texels(VK_FORMAT_R32_SFLOAT), Binding::storage(), Binding::storage(),
                                    Binding::storage()};
    };
    const char* variant = "srbf_gram_lanes_unrolled_k1_linear_f32";
    EXPECT_THAT(test::error_of([&] { ComputePipeline::embedded(ctx, variant, bindings_with(VK_FORMAT_R8_UNORM), 20, one_lobe); }),
                HasSubstr("is not one of R32_UINT, R32_SFLOAT, R32G32B32A32_SFLOAT"));
    auto pipeline = ComputePipeline::embedded(ctx, variant, bindings_with(VK_FORMAT_R32_SFLOAT), 20, one_lobe);
    const VkBufferUsageFlags texels = VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT;
    Buffer data(ctx, 64, "test data", texels), directions(ctx, 64, "test directions", texels), weights(ctx, 16, "test weights", texels);
    Buffer plain(ctx, 64, "plain storage"), params(ctx, 64, "params"), slots(ctx, 16, "slots"), out(ctx, 64, "out");
    EXPECT_THAT(test::error_of([&] { pipeline.bind({plain, directions, weights, params, slots, out}); }),
                HasSubstr("buffer 'plain storage' was not made for uniform texel buffer use (binding 0)"));
    const VkDeviceSize max_texels = ctx.limits().maxTexelBufferElements;
    if (max_texels < (VkDeviceSize{1} << 28)) {  // a buffer one texel too large is cheap enough to make
        Buffer huge(ctx, (max_texels + 1) * 4, "huge data", texels);
        EXPECT_THAT(test::error_of([&] { pipeline.bind({huge, directions, weights, params, slots, out}); }),
                    HasSubstr(cat("buffer 'huge data' holds ", max_texels + 1, " texels of 4 bytes")));
    }
    pipeline.bind({data, directions, weights, params, slots, out});
    pipeline.bind({data, directions, weights, params, slots, out});  // the first views are released
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

// A wait that runs out is an error, not a hang, and the abandoned context neither takes more work
// nor frees memory that the still-running dispatch uses. Validation is off: the abandoned objects are
// left undestroyed on purpose, which the layer would report.
TEST(VulkanSubmit, FenceTimeoutIsAnError) {
    ContextOptions options;
    options.validation = false;
    options.fence_timeout = std::chrono::milliseconds(0);
    Context ctx(options);
    auto pipeline = ComputePipeline::embedded(ctx, "texel_sse_f32", 4, sizeof(SsePush));
    const uint32_t texels = 4000, n = 1000;  // 4 M values (and shader compilation on first use in lavapipe)
    SseSetup s(ctx, texels, n);
    pipeline.bind({s.data, s.recon, s.weights, s.sse});
    const std::string message = test::error_of([&] {
        ctx.submit([&](VkCommandBuffer c) { pipeline.dispatch(c, {texels, 1, 1}, SsePush{texels, n, 1, 0, texels}); }, "slow dispatch");
    });
    if (message == "(no btf::Error thrown)") GTEST_SKIP() << "the device finished the dispatch within a 0 ms wait";
    EXPECT_THAT(message, HasSubstr("slow dispatch: the device did not finish within 0 s (the fence timeout)"));
    EXPECT_THAT(test::error_of([&] { Buffer b(ctx, 4, "later"); }), HasSubstr("takes no more work"));
    EXPECT_THAT(test::error_of([&] { (void)s.sse.download_vector<float>(1); }), HasSubstr("takes no more work"));
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(VulkanCli, DevicesListsMarksAndSelfTests) {
    const auto devices = (test::cli_dir() / "btf-devices").string();
    auto listed = test::run_command(devices + " --device 0");
    EXPECT_EQ(listed.exit_code, 0) << listed.output;
    EXPECT_THAT(listed.output, HasSubstr("* 0: "));
    auto bad = test::run_command(devices + " --device no-such-device");
    EXPECT_EQ(bad.exit_code, 1) << bad.output;
    EXPECT_THAT(bad.output, HasSubstr("available devices:"));
    EXPECT_EQ(test::run_command(devices + " --no-such-option").exit_code, 2);
    auto self_test = test::run_command(devices + " --self-test --validation --texels 300");
    EXPECT_EQ(self_test.exit_code, 0) << self_test.output;
    EXPECT_THAT(self_test.output, HasSubstr("texel_sse fp16: 300 texels x 243 values: max relative error"));
    EXPECT_THAT(self_test.output, HasSubstr("self-test passed"));
}

}  // namespace
}  // namespace btf::vk
