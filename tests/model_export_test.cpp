// btf-export (compute/export/model_export.h): what another tool gets. The EXR layers read back through
// OpenImageIO are the model's planes at every mip level; the standalone GLSL, compiled by glslang and
// run on the device in a small compute harness that samples the layers as a renderer would, gives
// what the filtering twin (model_filter.h) gives; the command refuses what it cannot do and leaves
// nothing half-written.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include <Imath/half.h>
#include <OpenImageIO/imageio.h>
#include <nlohmann/json.hpp>

#include "export/model_export.h"
#include "gpu.h"
#include "model/model_file.h"
#include "model/model_filter.h"
#include "model/srbf_model.h"
#include "renderer.h"
#include "texture_map/texture_map.h"
#include "test_support.h"
#include "vk/vulkan.h"

namespace btf {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using nlohmann::json;

// A model of random texels (near the default start) at the levels of a width x height pyramid from
// the finest down to `coarsest_size` texels wide (1: the whole chain); lobe `dead_lobe` zero everywhere.
ModelFile random_model(const ModelShape& shape, uint32_t width, uint32_t height, uint32_t coarsest_width, int dead_lobe, uint32_t seed) {
    ModelFile m;
    m.shape = shape;
    m.first_level = 1;
    m.source_name = "random";
    m.color = "srgb-decoded";
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0, 0.6);
    for (uint32_t w = width, h = height;; w = std::max(1u, w / 2), h = std::max(1u, h / 2)) {
        ModelLevel level;
        level.width = w, level.height = h, level.rms = 0.01 * w;
        std::vector<double> params;
        for (std::size_t t = 0; t < std::size_t{w} * h; ++t) {
            std::vector<double> p = default_params(shape);
            for (double& v : p) v += n(rng);
            params.insert(params.end(), p.begin(), p.end());
        }
        level.planes = params_to_planes(shape, params, std::size_t{w} * h);
        if (dead_lobe >= 0) {
            const std::size_t plane = 1 + std::size_t(dead_lobe) * (1 + shape.modes), texels = std::size_t{w} * h;
            std::fill_n(level.planes.begin() + std::ptrdiff_t(plane * texels * 4), texels * 4, 0.0f);
        }
        m.levels.push_back(std::move(level));
        if (w <= coarsest_width && h <= coarsest_width) break;
    }
    return m;
}

json read_json(const fs::path& file) {
    std::ifstream in(file);
    return json::parse(in);
}

// Every mip level of an RGBA file as floats.
std::vector<std::vector<float>> read_levels(const fs::path& file, std::vector<std::pair<int, int>>& sizes, OIIO::TypeDesc& stored) {
    auto in = OIIO::ImageInput::open(file.string());
    EXPECT_TRUE(in) << OIIO::geterror();
    std::vector<std::vector<float>> levels;
    if (!in) return levels;
    stored = in->spec().format;
    for (int mip = 0; in->seek_subimage(0, mip); ++mip) {
        const OIIO::ImageSpec& spec = in->spec();
        EXPECT_EQ(spec.nchannels, 4);
        EXPECT_EQ(spec.channelnames, (std::vector<std::string>{"R", "G", "B", "A"}));
        sizes.emplace_back(spec.width, spec.height);
        std::vector<float> pixels(std::size_t(spec.width) * std::size_t(spec.height) * 4);
        EXPECT_TRUE(in->read_image(0, mip, 0, 4, OIIO::TypeDesc::FLOAT, pixels.data())) << in->geterror();
        levels.push_back(std::move(pixels));
    }
    return levels;
}

TEST(ModelExport, LayersReadBackAsTheModelsPlanesAtEveryMipLevel) {
    test::TempDir dir;
    const ModelShape shape{4, 3, Reparam::optimal};
    const ModelFile model = random_model(shape, 13, 6, 1, /*dead_lobe=*/2, 7);
    for (const ExportValues values : {ExportValues::full, ExportValues::half}) {
        const fs::path out = dir / (values == ExportValues::half ? "half" : "float");
        ExportOptions options;
        options.values = values;
        options.source = "random.btfm";
        const ExportSummary summary = export_model(model, out, options);
        EXPECT_EQ(summary.layout.live_lobes, (std::vector<uint32_t>{0, 1, 3}));  // lobe 2 is dead, as in the viewer
        EXPECT_TRUE(summary.padded_levels.empty());
        const json description = read_json(out / "model.json");
        EXPECT_EQ(description.at("format"), "btf-export");
        EXPECT_EQ(description.at("model").at("lobes"), 3);
        EXPECT_EQ(description.at("model").at("modes"), 3);
        EXPECT_EQ(description.at("color").at("encoding"), "srgb-decoded");
        EXPECT_EQ(description.at("values"), values == ExportValues::half ? "half" : "float");
        EXPECT_EQ(description.at("levels").size(), model.levels.size());
        EXPECT_EQ(description.at("levels")[0].at("dataset_level"), 1);
        ASSERT_EQ(description.at("layers").size(), 1 + 3 * 4u);
        for (std::size_t i = 0; i < summary.layout.planes.size(); ++i) {
            const json& layer = description.at("layers")[i];
            const uint32_t plane = summary.layout.planes[i];
            EXPECT_EQ(layer.at("plane"), plane);
            std::vector<std::pair<int, int>> sizes;
            OIIO::TypeDesc stored;
            const auto levels = read_levels(out / layer.at("file").get<std::string>(), sizes, stored);
            EXPECT_EQ(stored, values == ExportValues::half ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::FLOAT);
            ASSERT_EQ(levels.size(), model.levels.size()) << layer.dump();
            for (std::size_t l = 0; l < levels.size(); ++l) {
                const ModelLevel& ml = model.levels[l];
                ASSERT_EQ(sizes[l], std::make_pair(int(ml.width), int(ml.height)));
                const std::size_t texels = std::size_t{ml.width} * ml.height;
                for (std::size_t v = 0; v < texels * 4; ++v) {
                    const float expected = ml.planes[plane * texels * 4 + v];
                    const float want = values == ExportValues::half ? float(Imath::half(expected)) : expected;
                    ASSERT_EQ(levels[l][v], want) << layer.at("file") << " level " << l << " value " << v;
                }
            }
        }
        EXPECT_TRUE(fs::exists(out / "srbf_model.glsl"));
        EXPECT_TRUE(fs::exists(out / "srbf_model.hlsl"));
        EXPECT_TRUE(fs::exists(out / "srbf_model_webgl2.glsl"));
        EXPECT_EQ(summary.files.size(), 4 + summary.layout.planes.size());
    }
    // A folder that exists is refused, and nothing is left beside it.
    EXPECT_THROW(export_model(model, dir / "half", {}), Error);
    std::size_t entries = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++entries;
    EXPECT_EQ(entries, 2u);
}

TEST(ModelExport, AModelStoppingAboveOneTexelIsPaddedToAWholeMipChain) {
    test::TempDir dir;
    const ModelShape shape{2, 2, Reparam::halfway};
    const ModelFile model = random_model(shape, 16, 8, 4, -1, 3);  // levels 16x8, 8x4, 4x2
    ASSERT_EQ(model.levels.size(), 3u);
    const ExportSummary summary = export_model(model, dir / "out", {});
    EXPECT_EQ(summary.padded_levels, (std::vector<uint32_t>{4, 5}));  // 2x1 and 1x1, as dataset levels (the first is 1)
    const json description = read_json(dir / "out" / "model.json");
    ASSERT_EQ(description.at("levels").size(), 5u);  // 16x8 8x4 4x2 2x1 1x1
    EXPECT_TRUE(description.at("levels")[2].at("fitted").get<bool>());
    EXPECT_FALSE(description.at("levels")[3].at("fitted").get<bool>());
    EXPECT_EQ(description.at("levels")[4].at("width"), 1);
    // The padded 2x1 level is the mean of the 2x2 blocks of 4x2, centres renormalised.
    const std::vector<ModelLevel> padding = padding_levels(model);
    ASSERT_EQ(padding.size(), 2u);
    EXPECT_TRUE(padding_levels(random_model(shape, 16, 8, 1, -1, 3)).empty());  // a model down to 1x1 needs none
    const ModelLevel& fine = model.levels[2];
    const ModelLevel& coarse = padding[0];
    const std::size_t centre_plane = 2;  // lobe 0, mode 0
    for (uint32_t x = 0; x < 2; ++x) {
        double sum[4] = {0, 0, 0, 0};
        for (uint32_t fy = 0; fy < 2; ++fy)
            for (uint32_t fx = 2 * x; fx < 2 * x + 2; ++fx)
                for (int c = 0; c < 4; ++c) sum[c] += 0.25 * fine.planes[(centre_plane * 8 + fy * 4 + fx) * 4 + std::size_t(c)];
        const double norm = std::sqrt(sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(coarse.planes[(centre_plane * 2 + x) * 4 + std::size_t(c)], sum[c] / norm, 1e-6);
        EXPECT_NEAR(coarse.planes[(centre_plane * 2 + x) * 4 + 3], sum[3], 1e-5);  // the bandwidth, averaged
    }
}

// The exported shader in a compute harness: the planes as the viewer's array texture, a point per
// invocation (uv, lod, wi, wo), the value filtered_model gives; through `map` (its text exported with
// the map): the value at exemplar_uv(uv), as a renderer of the export reads it.
std::vector<glm::vec4> run_standalone_glsl(const vk::Context& ctx, const ModelFile& model, const std::string& glsl,
                                           const std::vector<glm::vec4>& queries, const fs::path& work, const TextureMap* map = nullptr) {
    const std::string source = "#version 450\nlayout(local_size_x = 64) in;\nlayout(set = 0, binding = 0) uniform sampler2DArray planes;\n"
                               "layout(set = 0, binding = 3) uniform usampler2D texture_map;\n" + glsl +
                               (map ? "\nvec2 query_uv(vec2 uv) { return exemplar_uv(uv); }\n" : "\nvec2 query_uv(vec2 uv) { return uv; }\n") + R"(
struct Query { vec4 uv_lod; vec4 wi; vec4 wo; };
layout(std430, set = 0, binding = 1) readonly buffer Queries { Query queries[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Results { vec4 results[]; };
layout(push_constant) uniform Count { uint count; };
void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= count) return;
    Query q = queries[i];
    results[i] = vec4(filtered_model(query_uv(q.uv_lod.xy), q.uv_lod.z, q.wi.xyz, q.wo.xyz), 0.0);
}
)";
    test::write_file(work / "harness.comp", source);
    const auto compiled = test::run_command(std::string("'") + BTF_GLSLANG + "' -V --target-env vulkan1.1 -S comp -o '" +
                                            (work / "harness.spv").string() + "' '" + (work / "harness.comp").string() + "'");
    EXPECT_EQ(compiled.exit_code, 0) << compiled.output;
    std::ifstream spv_in(work / "harness.spv", std::ios::binary);
    std::vector<char> bytes{std::istreambuf_iterator<char>(spv_in), std::istreambuf_iterator<char>()};
    std::vector<uint32_t> spirv(bytes.size() / 4);
    std::memcpy(spirv.data(), bytes.data(), spirv.size() * 4);
    if (spirv.empty()) return {};

    const viewer::ModelTextures textures(ctx, model, viewer::TextureValues::as_model, map);
    const std::size_t count = queries.size() / 3;
    vk::Buffer query_buffer(ctx, queries.size() * sizeof(glm::vec4), "queries");
    query_buffer.upload(queries);
    vk::Buffer result_buffer(ctx, count * sizeof(glm::vec4), "results");
    const VkDevice device = ctx.device();

    const VkDescriptorSetLayoutBinding bindings[] = {
        {0, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
        {1, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
        {2, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
        {3, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr}};
    VkDescriptorSetLayoutCreateInfo set_info{};
    set_info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
    set_info.bindingCount = 4;
    set_info.pBindings = bindings;
    VkDescriptorSetLayout set_layout_handle = VK_NULL_HANDLE;
    vk::check(vkCreateDescriptorSetLayout(device, &set_info, nullptr, &set_layout_handle), "vkCreateDescriptorSetLayout");
    const viewer::OwnedDescriptorSetLayout set_layout(device, set_layout_handle);
    const VkPushConstantRange push{VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(uint32_t)};
    VkPipelineLayoutCreateInfo layout_info{};
    layout_info.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
    layout_info.setLayoutCount = 1;
    layout_info.pSetLayouts = &set_layout_handle;
    layout_info.pushConstantRangeCount = 1;
    layout_info.pPushConstantRanges = &push;
    VkPipelineLayout pipeline_layout_handle = VK_NULL_HANDLE;
    vk::check(vkCreatePipelineLayout(device, &layout_info, nullptr, &pipeline_layout_handle), "vkCreatePipelineLayout");
    const viewer::OwnedPipelineLayout pipeline_layout(device, pipeline_layout_handle);
    const viewer::OwnedShaderModule module = viewer::make_shader_module(device, spirv, "harness");
    VkComputePipelineCreateInfo pipeline_info{};
    pipeline_info.sType = VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO;
    pipeline_info.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, nullptr, 0, VK_SHADER_STAGE_COMPUTE_BIT, module.get(), "main", nullptr};
    pipeline_info.layout = pipeline_layout_handle;
    VkPipeline pipeline_handle = VK_NULL_HANDLE;
    vk::check(vkCreateComputePipelines(device, VK_NULL_HANDLE, 1, &pipeline_info, nullptr, &pipeline_handle), "vkCreateComputePipelines");
    const viewer::OwnedPipeline pipeline(device, pipeline_handle);
    const VkDescriptorPoolSize pool_sizes[] = {{VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 2}, {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 2}};
    VkDescriptorPoolCreateInfo pool_info{};
    pool_info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
    pool_info.maxSets = 1;
    pool_info.poolSizeCount = 2;
    pool_info.pPoolSizes = pool_sizes;
    VkDescriptorPool pool_handle = VK_NULL_HANDLE;
    vk::check(vkCreateDescriptorPool(device, &pool_info, nullptr, &pool_handle), "vkCreateDescriptorPool");
    const viewer::OwnedDescriptorPool pool(device, pool_handle);
    VkDescriptorSetAllocateInfo allocate{};
    allocate.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
    allocate.descriptorPool = pool_handle;
    allocate.descriptorSetCount = 1;
    allocate.pSetLayouts = &set_layout_handle;
    VkDescriptorSet set = VK_NULL_HANDLE;
    vk::check(vkAllocateDescriptorSets(device, &allocate, &set), "vkAllocateDescriptorSets");
    const VkDescriptorImageInfo image_info{textures.sampler(), textures.view(), VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
    const VkDescriptorImageInfo map_info{textures.map_sampler(), textures.map_view(), VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
    const VkDescriptorBufferInfo query_info{query_buffer.handle(), 0, VK_WHOLE_SIZE}, result_info{result_buffer.handle(), 0, VK_WHOLE_SIZE};
    VkWriteDescriptorSet writes[4]{};
    for (uint32_t b = 0; b < 4; ++b) {
        writes[b].sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
        writes[b].dstSet = set;
        writes[b].dstBinding = b;
        writes[b].descriptorCount = 1;
        writes[b].descriptorType = b == 0 || b == 3 ? VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    }
    writes[0].pImageInfo = &image_info;
    writes[1].pBufferInfo = &query_info;
    writes[2].pBufferInfo = &result_info;
    writes[3].pImageInfo = &map_info;
    vkUpdateDescriptorSets(device, 4, writes, 0, nullptr);

    vk::CommandBuffer cmd(ctx);
    VkMemoryBarrier uploaded{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, VK_ACCESS_MEMORY_WRITE_BIT, VK_ACCESS_SHADER_READ_BIT};
    vkCmdPipelineBarrier(cmd.handle(), VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &uploaded, 0, nullptr, 0,
                         nullptr);
    vkCmdBindPipeline(cmd.handle(), VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_handle);
    vkCmdBindDescriptorSets(cmd.handle(), VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout_handle, 0, 1, &set, 0, nullptr);
    const auto n = uint32_t(count);
    vkCmdPushConstants(cmd.handle(), pipeline_layout_handle, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof n, &n);
    vkCmdDispatch(cmd.handle(), (n + 63) / 64, 1, 1);
    cmd.submit_and_wait("the standalone shader's harness");
    return result_buffer.download_vector<glm::vec4>(count);
}

// Every exported shader text of `model` with each filter: the GLSL run on the device at random points
// (uv, lod, wi, wo) equals the filtering twin (model_filter.h) there, through `map` (the text exported
// with it) the twin at map_lookup's exemplar coordinates; the HLSL and the WebGL2 text compile.
void expect_exported_shaders_equal_the_twin(const vk::Context& ctx, const ModelFile& model, const TextureMap* map, const fs::path& dir) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> unit(0, 1);
    std::vector<glm::vec4> queries;
    std::vector<std::array<double, 3>> points;
    std::vector<std::pair<Vec3, Vec3>> directions;
    for (int q = 0; q < 256; ++q) {
        const double u = unit(rng), v = unit(rng), lod = q % 4 == 0 ? 0.0 : 3.5 * unit(rng);
        const Vec3 wi = direction_from_angles({80 * unit(rng), 360 * unit(rng)});
        const Vec3 wo = direction_from_angles({80 * unit(rng), 360 * unit(rng)});
        queries.push_back({float(u), float(v), float(lod), 0});
        queries.push_back({float(wi.x), float(wi.y), float(wi.z), 0});
        queries.push_back({float(wo.x), float(wo.y), float(wo.z), 0});
        const ExemplarCoordinates at = map ? map_lookup(*map, double(float(u)), double(float(v))) : ExemplarCoordinates{double(float(u)), double(float(v))};
        points.push_back({at.u, at.v, double(float(lod))});
        directions.push_back({Vec3(glm::vec3(wi)), Vec3(glm::vec3(wo))});
    }
    const bool mapped = map != nullptr;
    for (const ModelFilter filter : kModelFilters) {
        SCOPED_TRACE(cat(model.shape.describe(), ", ", model_filter_name(filter), mapped ? ", through a map" : ""));
        const std::string glsl = standalone_glsl(texture_layout(model), filter, mapped);
        const std::vector<glm::vec4> got = run_standalone_glsl(ctx, model, glsl, queries, dir, map);
        ASSERT_EQ(got.size(), points.size());
        double worst = 0, scale = 0;
        for (std::size_t q = 0; q < points.size(); ++q) {
            const Vec3 want = filtered_model_value(model, filter, points[q][0], points[q][1], points[q][2], directions[q].first,
                                                   directions[q].second);
            for (int c = 0; c < 3; ++c) {
                worst = std::max(worst, std::abs(double(got[q][c]) - want[c]));
                scale = std::max(scale, std::abs(want[c]));
            }
        }
        EXPECT_GT(scale, 0.01);  // the points see the model, not black
        EXPECT_LT(worst, 2e-4 * (1 + scale)) << "largest difference " << worst << " of values up to " << scale;
        // The HLSL of the same model, compiled by glslang's HLSL front end (no other HLSL compiler is
        // packaged for Debian 12).
        test::write_file(dir / "model.hlsl", standalone_hlsl(texture_layout(model), filter, mapped));
        const auto hlsl = test::run_command(std::string("'") + BTF_GLSLANG + "' -D -V -e main -S frag -o '" + (dir / "hlsl.spv").string() +
                                            "' '" + (dir / "model.hlsl").string() + "'");
        EXPECT_EQ(hlsl.exit_code, 0) << hlsl.output;
        // The WebGL2 text in a GLSL ES 3.00 fragment shader, as a page would use it: validated by glslang's
        // ES front end (no WebGL implementation here to run it).
        const std::string uv = mapped ? "exemplar_uv(uv_lod.xy)" : "uv_lod.xy";
        test::write_file(dir / "webgl2.frag", "#version 300 es\nprecision highp float;\nuniform highp sampler2DArray planes;\n"
                                              "uniform highp usampler2D texture_map;\n" +
                                                  standalone_glsl_es(texture_layout(model), filter, model.levels.size(), mapped) +
                                                  "\nin vec3 uv_lod;\nin vec3 light;\nin vec3 view;\nout vec4 colour;\n"
                                                  "void main() { colour = vec4(filtered_model(" + uv + ", uv_lod.z, light, view), 1.0); }\n");
        const auto es = test::run_command(std::string("'") + BTF_GLSLANG + "' '" + (dir / "webgl2.frag").string() + "'");
        EXPECT_EQ(es.exit_code, 0) << es.output;
    }
}

TEST(ModelExport, StandaloneGlslOnTheDeviceEqualsTheFilteringTwin) {
    test::TempDir dir;
    vk::ContextOptions options;
    options.validation = true;
    const vk::Context ctx(options);
    for (const Reparam reparam : {Reparam::optimal, Reparam::mirror}) {
        const ModelShape shape{3, reparam == Reparam::mirror ? 2u : 3u, reparam};
        expect_exported_shaders_equal_the_twin(ctx, as_stored(random_model(shape, 8, 4, 1, -1, 11)), nullptr, dir.path());
    }
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

// A renderer of the export reads a surface larger than the sample through its texture map: the
// exported shaders' exemplar_uv is map_lookup (texture_map.h), the viewer's lookup. The 8x4 model
// under a scrambled 24x20 map, its texels naming random ones of the model's (reading the model at the
// surface's coordinates instead fails by 0.33 of values up to 0.37: tried).
TEST(ModelExport, StandaloneGlslThroughATextureMapEqualsTheLookupTwin) {
    test::TempDir dir;
    vk::ContextOptions options;
    options.validation = true;
    const vk::Context ctx(options);
    const ModelFile model = as_stored(random_model({3, 3, Reparam::optimal}, 8, 4, 1, -1, 11));
    const TextureMap map = test::scrambled_map(8, 4, 24, 20, 7);
    expect_exported_shaders_equal_the_twin(ctx, model, &map, dir.path());
    // The map's text is kept only where SRBF_TEXTURE_MAP is defined: an export without a map leaves it
    // to the user, so that a shader without `texture_map` still compiles.
    const std::string unmapped = standalone_glsl(texture_layout(model), ModelFilter::texels, false);
    EXPECT_THAT(unmapped, HasSubstr("#ifdef SRBF_TEXTURE_MAP"));
    EXPECT_THAT(unmapped, ::testing::Not(HasSubstr("#define SRBF_TEXTURE_MAP\n")));
    EXPECT_THAT(standalone_glsl(texture_layout(model), ModelFilter::texels, true), HasSubstr("#define SRBF_TEXTURE_MAP\n"));
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(ExportCommand, WritesTheFolderAndRefusesBadArguments) {
    test::TempDir dir;
    const ModelFile model = random_model({3, 1, Reparam::optimal}, 8, 8, 1, -1, 2);
    write_model(dir / "m.btfm", model);
    const std::string command = "'" + (test::cli_dir() / "btf-export").string() + "'";
    const auto ok = test::run_command(command + " '" + (dir / "m.btfm").string() + "' -o '" + (dir / "out").string() + "'");
    ASSERT_EQ(ok.exit_code, 0) << ok.output;
    EXPECT_THAT(ok.output, HasSubstr("layers   7 OpenEXR files"));
    EXPECT_THAT(ok.output, HasSubstr("filter texels"));
    const auto bad_format = test::run_command(command + " m.btfm -o x --format png");
    EXPECT_EQ(bad_format.exit_code, 2);
    EXPECT_THAT(bad_format.output, HasSubstr("--format must be exr or npz"));
    EXPECT_EQ(read_json(dir / "out" / "model.json").at("values"), "float");
    const auto again = test::run_command(command + " '" + (dir / "m.btfm").string() + "' -o '" + (dir / "out").string() + "'");
    EXPECT_EQ(again.exit_code, 1);
    EXPECT_THAT(again.output, HasSubstr("exists"));
    const auto bad_values = test::run_command(command + " m.btfm -o x --values double");
    EXPECT_EQ(bad_values.exit_code, 2);
    EXPECT_THAT(bad_values.output, HasSubstr("--values must be as-model, half or float"));
    const auto bad_filter = test::run_command(command + " m.btfm -o x --filter bilinear");
    EXPECT_EQ(bad_filter.exit_code, 2);
    EXPECT_THAT(bad_filter.output, HasSubstr("--filter must be 'auto', 'parameters' or 'texels', got 'bilinear'"));
    const auto no_output = test::run_command(command + " m.btfm");
    EXPECT_EQ(no_output.exit_code, 2);
    EXPECT_THAT(no_output.output, HasSubstr("-o DIR"));
    const auto missing = test::run_command(command + " '" + (dir / "none.btfm").string() + "' -o '" + (dir / "o2").string() + "'");
    EXPECT_EQ(missing.exit_code, 1);
    EXPECT_FALSE(fs::exists(dir / "o2"));
    const auto parameters = test::run_command(command + " '" + (dir / "m.btfm").string() + "' -o '" + (dir / "p").string() +
                                              "' --filter parameters --values half");
    ASSERT_EQ(parameters.exit_code, 0) << parameters.output;
    EXPECT_EQ(read_json(dir / "p" / "model.json").at("filter"), "parameters");
    EXPECT_EQ(read_json(dir / "p" / "model.json").at("values"), "half");
}

// btf-export --texture-map: the map goes into the folder as texture_map.exr, read back as it was,
// model.json names it and the shaders read through it; a map of another model is refused by name and
// nothing is written.
TEST(ExportCommand, ExportsATextureMapOfTheModelAndRefusesOneOfAnother) {
    test::TempDir dir;
    const ModelFile model = random_model({3, 1, Reparam::optimal}, 8, 8, 1, -1, 2);
    write_model(dir / "m.btfm", model);
    const TextureMapFile map{test::scrambled_map(8, 8, 20, 12, 4), model.source_name, model.source_key, 17, 0.5, true, 1};
    write_texture_map(dir / "map.exr", map);
    const std::string command = "'" + (test::cli_dir() / "btf-export").string() + "' '" + (dir / "m.btfm").string() + "'";
    const auto ok = test::run_command(command + " -o '" + (dir / "out").string() + "' --texture-map '" + (dir / "map.exr").string() + "'");
    ASSERT_EQ(ok.exit_code, 0) << ok.output;
    EXPECT_THAT(ok.output, HasSubstr("texture_map.exr: 20x12 texels"));
    const TextureMapFile back = read_texture_map(dir / "out" / "texture_map.exr");
    EXPECT_EQ(back.map.coords, map.map.coords);
    EXPECT_EQ(back.seed, 17u);
    const json description = read_json(dir / "out" / "model.json");
    EXPECT_EQ(description.at("texture_map").at("file"), "texture_map.exr");
    EXPECT_EQ(description.at("texture_map").at("width"), 20);
    std::ifstream glsl(dir / "out" / "srbf_model.glsl");
    const std::string text{std::istreambuf_iterator<char>(glsl), std::istreambuf_iterator<char>()};
    EXPECT_THAT(text, HasSubstr("#define SRBF_TEXTURE_MAP\n"));

    const auto plain = test::run_command(command + " -o '" + (dir / "plain").string() + "'");
    ASSERT_EQ(plain.exit_code, 0) << plain.output;
    EXPECT_TRUE(read_json(dir / "plain" / "model.json").at("texture_map").is_null());
    EXPECT_FALSE(fs::exists(dir / "plain" / "texture_map.exr"));

    TextureMapFile other = map;
    other.map = test::scrambled_map(8, 4, 20, 12, 4);
    write_texture_map(dir / "other.exr", other);
    const auto refused = test::run_command(command + " -o '" + (dir / "o2").string() + "' --texture-map '" + (dir / "other.exr").string() + "'");
    EXPECT_EQ(refused.exit_code, 1);
    EXPECT_THAT(refused.output, HasSubstr("other.exr: a map of a 8x4 model"));
    EXPECT_FALSE(fs::exists(dir / "o2"));
    const auto missing = test::run_command(command + " -o '" + (dir / "o3").string() + "' --texture-map '" + (dir / "none.exr").string() + "'");
    EXPECT_EQ(missing.exit_code, 1);
    EXPECT_THAT(missing.output, HasSubstr("none.exr: no such file"));
    EXPECT_FALSE(fs::exists(dir / "o3"));
}

}  // namespace
}  // namespace btf
