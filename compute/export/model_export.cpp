#include "export/model_export.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <system_error>

#include <Imath/half.h>
#include <OpenImageIO/imageio.h>
#include <zip.h>

#include <btf/srbf_model_k1_linear_hlsl.h>
#include <btf/srbf_model_k1_mirror_hlsl.h>
#include <btf/srbf_model_k2_linear_hlsl.h>
#include <btf/srbf_model_k2_mirror_hlsl.h>
#include <btf/srbf_model_k3_linear_hlsl.h>
#include <btf/srbf_model_k3_mirror_hlsl.h>
#include <btf/srbf_model_k4_linear_hlsl.h>
#include <btf/srbf_model_k4_mirror_hlsl.h>
#include <btf/srbf_model_standalone_glsl.h>

#include "base/durable_file.h"
#include "base/error.h"
#include "base/version.h"
#include "model/srbf_model.h"
#include "srbf_layout.h"

namespace btf {
namespace fs = std::filesystem;
namespace {

constexpr int kExportVersion = 1;
constexpr int kTileEdge = 64;

// The file name of texture layer `index` holding model plane `plane`: "00-angles",
// "01-lobe00-amplitude", "02-lobe00-mode0", ...
std::string layer_stem(std::size_t index, uint32_t plane, uint32_t modes) {
    char prefix[16];
    std::snprintf(prefix, sizeof prefix, "%02zu-", index);
    if (plane == 0) return std::string(prefix) + "angles";
    const uint32_t lobe = (plane - 1) / (1 + modes), within = (plane - 1) % (1 + modes);
    char name[48];
    if (within == 0) std::snprintf(name, sizeof name, "lobe%02u-amplitude", lobe);
    else std::snprintf(name, sizeof name, "lobe%02u-mode%u", lobe, within - 1);
    return prefix + std::string(name);
}

// Level l + 1 from level l: each texel the mean of the 2x2 block above it (sizes halve rounding down,
// so the block always lies inside), the centres renormalised as a sampler's consumer does.
ModelLevel halve(const ModelLevel& fine, const ModelShape& shape) {
    ModelLevel coarse;
    coarse.width = std::max(1u, fine.width / 2);
    coarse.height = std::max(1u, fine.height / 2);
    coarse.rms = -1;  // not fitted
    const std::size_t planes = model_plane_count(shape), fine_texels = std::size_t{fine.width} * fine.height,
                      texels = std::size_t{coarse.width} * coarse.height;
    coarse.planes.assign(planes * texels * 4, 0.0f);
    for (std::size_t p = 0; p < planes; ++p)
        for (uint32_t y = 0; y < coarse.height; ++y)
            for (uint32_t x = 0; x < coarse.width; ++x) {
                const uint32_t x1 = std::min(2 * x + 1, fine.width - 1), y1 = std::min(2 * y + 1, fine.height - 1);
                float* out = &coarse.planes[(p * texels + std::size_t{y} * coarse.width + x) * 4];
                for (const uint32_t fy : {2 * y, y1})
                    for (const uint32_t fx : {2 * x, x1})
                        for (std::size_t c = 0; c < 4; ++c)
                            out[c] += 0.25f * fine.planes[(p * fine_texels + std::size_t{fy} * fine.width + fx) * 4 + c];
                const bool centre = p > 0 && (p - 1) % (1 + shape.modes) != 0;
                if (centre) {
                    const float norm = std::sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2]);
                    if (norm > 0)
                        for (std::size_t c = 0; c < 3; ++c) out[c] /= norm;
                }
            }
    return coarse;
}

// The exported chain: the model's levels, finest first, then the padding (padding_levels).
using LevelList = std::vector<const ModelLevel*>;

// One layer's mip chain as a tiled, mipmapped RGBA OpenEXR file.
void write_layer(const fs::path& file, const LevelList& levels, std::size_t plane, OIIO::TypeDesc values) {
    auto out = OIIO::ImageOutput::create(file.string());
    require(out != nullptr, "cannot write ", file.string(), ": ", OIIO::geterror());
    require(out->supports("tiles") && out->supports("mipmap"), "cannot write ", file.string(), ": its format has no mipmapped tiles");
    for (std::size_t l = 0; l < levels.size(); ++l) {
        const ModelLevel& level = *levels[l];
        OIIO::ImageSpec spec(int(level.width), int(level.height), 4, values);
        spec.channelnames = {"R", "G", "B", "A"};
        spec.tile_width = spec.tile_height = kTileEdge;
        spec.attribute("compression", "zip");
        spec.attribute("openexr:levelmode", 1);     // MIPMAP_LEVELS: the levels are the file's own
        spec.attribute("openexr:roundingmode", 0);  // ROUND_DOWN: each level halves the one above, rounding down
        spec.attribute("textureformat", "Plain Texture");
        spec.attribute("wrapmodes", "periodic,periodic");  // the material tiles
        const std::size_t texels = std::size_t{level.width} * level.height;
        const float* pixels = level.planes.data() + plane * texels * 4;
        const bool opened = out->open(file.string(), spec, l == 0 ? OIIO::ImageOutput::Create : OIIO::ImageOutput::AppendMIPLevel);
        require(opened && out->write_image(OIIO::TypeDesc::FLOAT, pixels), "cannot write ", file.string(), " (level ", l, "): ",
                out->geterror());
    }
    require(out->close(), "cannot write ", file.string(), ": ", out->geterror());
}

// An embedded file's text (EmbedFile.cmake: its bytes and a terminating 0).
template <std::size_t N>
std::string_view embedded_text(const unsigned char (&bytes)[N]) {
    return {reinterpret_cast<const char*>(bytes), N - 1};
}

// One .npy array (format 1.0): the magic, the header dict padded with spaces to a multiple of 64 bytes
// and ending in a newline, then the values in C order.
std::string npy_array(const ModelLevel& l, const TextureLayout& layout, bool half) {
    std::string header = cat("{'descr': '", half ? "<f2" : "<f4", "', 'fortran_order': False, 'shape': (", layout.planes.size(), ", ",
                             l.height, ", ", l.width, ", 4), }");
    const std::size_t unpadded = 10 + header.size() + 1;
    header.append((64 - unpadded % 64) % 64, ' ');
    header += '\n';
    std::string out = std::string("\x93NUMPY\x01\x00", 8);
    out += char(header.size() & 0xff);
    out += char(header.size() >> 8);
    out += header;
    const std::size_t texels = std::size_t{l.width} * l.height;
    out.reserve(out.size() + layout.planes.size() * texels * 4 * (half ? 2 : 4));
    for (const uint32_t plane : layout.planes) {
        const float* values = l.planes.data() + std::size_t{plane} * texels * 4;
        for (std::size_t i = 0; i < texels * 4; ++i) {
            if (half) {
                const uint16_t bits = Imath::half(values[i]).bits();
                out.append(reinterpret_cast<const char*>(&bits), 2);
            } else {
                out.append(reinterpret_cast<const char*>(&values[i]), 4);
            }
        }
    }
    return out;
}

// The layers of every level as a numpy .npz archive (a zip of levelL.npy, deflated).
void write_npz(const fs::path& file, const LevelList& levels, const TextureLayout& layout, bool half) {
    int error = 0;
    zip_t* z = zip_open(file.c_str(), ZIP_CREATE | ZIP_EXCL, &error);
    require(z != nullptr, "cannot create ", file.string(), " (libzip error ", error, ")");
    std::vector<std::string> arrays;  // alive until zip_close reads them
    arrays.reserve(levels.size());
    auto fail_with = [&](const std::string& what) {
        const std::string why = zip_strerror(z);
        zip_discard(z);
        fail("cannot write ", file.string(), ": ", what, " (", why, ")");
    };
    for (std::size_t l = 0; l < levels.size(); ++l) {
        const std::string& bytes = arrays.emplace_back(npy_array(*levels[l], layout, half));
        zip_source_t* source = zip_source_buffer(z, bytes.data(), bytes.size(), 0);
        if (!source) fail_with(cat("level ", l));
        if (zip_file_add(z, cat("level", l, ".npy").c_str(), source, 0) < 0) {
            zip_source_free(source);
            fail_with(cat("level ", l));
        }
    }
    if (zip_close(z) != 0) fail_with("closing it");
}

std::string layer_content(uint32_t plane, uint32_t modes) {
    if (plane == 0) return "mode angles alpha_k in radians in channel k (R = mode 0); channels of no mode are 0";
    if ((plane - 1) % (1 + modes) == 0) return "RGB: the lobe's amplitude F (any sign); A: 0";
    return "RGB: the lobe's unit centre xi for this mode (renormalise after filtering); A: its bandwidth lambda";
}

}  // namespace

std::vector<ModelLevel> padding_levels(const ModelFile& model) {
    require(!model.levels.empty(), "the model has no levels");
    std::vector<ModelLevel> padding;
    for (const ModelLevel* last = &model.levels.back(); last->width > 1 || last->height > 1; last = &padding.back())
        padding.push_back(halve(*last, model.shape));
    return padding;
}

// The first line of an exported shader: what made it, which model, which filter.
std::string shader_banner(const TextureLayout& layout, ModelFilter filter) {
    return cat("// The SRBF model of a btf-export (", software_version(), "): ", layout.shape.describe(), ", ", layout.shape.lobes,
               " live lobes, filtered by ", model_filter_name(filter), ".\n");
}

namespace {
// The model's constants that the shared shader text reads (srbf_material_eval.glsl's contract).
std::string glsl_constants(const TextureLayout& layout, ModelFilter filter) {
    return cat("#define MODES ", layout.shape.modes, "\n", "#define REPARAM ",
               layout.shape.reparam == Reparam::mirror ? SRBF_REPARAM_MIRROR : SRBF_REPARAM_LINEAR, "\n", "const int LOBES = ", layout.shape.lobes,
               ";\n", "const bool FILTER_TEXELS = ", filter == ModelFilter::texels ? "true" : "false", ";\n\n");
}
}  // namespace

namespace {
// How a renderer reads the model through a texture map, for the GLSL texts' banners.
constexpr const char* kMappedGlslUse =
    "// Through a texture map (texture_map.exr, proto/texture-map.md): declare it as `usampler2D texture_map` (its X,\n"
    "// Y as a two-channel 32-bit unsigned integer texture, read by texelFetch), then for the surface's coordinates\n"
    "// uv call filtered_model(exemplar_uv(uv), lod, wi, wo), with lod the level of detail of\n"
    "// continuous_exemplar_uv(uv) (its derivatives; never those of exemplar_uv, which jumps at the map's seams).\n";
}  // namespace

std::string standalone_glsl(const TextureLayout& layout, ModelFilter filter, bool texture_map) {
    const std::string_view shared = embedded_text(embedded::srbf_model_standalone_glsl);
    return cat(shader_banner(layout, filter),
               "// Use: declare the layers of planes/ (model.json, in order) as one mipmapped 2-D array texture with a\n"
               "// repeating, trilinear sampler before this text, e.g.\n"
               "//   layout(set = 0, binding = 0) uniform sampler2DArray planes;   (Vulkan; OpenGL: uniform sampler2DArray planes;)\n"
               "// then call filtered_model(uv, lod, wi, wo): the model's value, clamped at 0, at texture coordinates uv\n"
               "// (REPEAT) and level of detail lod (textureQueryLod(planes, uv).y in a fragment shader) for the light and\n"
               "// view directions wi, wo: unit, in the tangent frame (x along the texture's rows, y up the image, z the\n"
               "// normal), pointing away from the surface. The colour encoding is model.json's. Needs GLSL 4.30.\n",
               kMappedGlslUse, texture_map ? "#define SRBF_TEXTURE_MAP\n" : "", glsl_constants(layout, filter), shared);
}

std::string standalone_glsl_es(const TextureLayout& layout, ModelFilter filter, std::size_t levels, bool texture_map) {
    const std::string_view shared = embedded_text(embedded::srbf_model_standalone_glsl);
    return cat(shader_banner(layout, filter),
               "// GLSL ES 3.00 (WebGL2): the same text as srbf_model.glsl with the mip level count stated (ES has no\n"
               "// textureQueryLevels). After #version 300 es and the precisions, declare the layers of planes/\n"
               "// (model.json, in order) as one mipmapped 2-D array texture with a repeating, trilinear sampler:\n"
               "//   precision highp float; uniform highp sampler2DArray planes;\n"
               "// then call filtered_model(uv, lod, wi, wo) with lod from the screen-space derivatives of uv (ES 3.00 has\n"
               "// no textureQueryLod), as srbf_model.glsl describes.\n",
               kMappedGlslUse, "//   (here: uniform highp usampler2D texture_map;)\n", "#define SRBF_LEVELS ", levels, "\n",
               texture_map ? "#define SRBF_TEXTURE_MAP\n" : "", glsl_constants(layout, filter), shared);
}

std::string standalone_hlsl(const TextureLayout& layout, ModelFilter filter, bool texture_map) {
    // The SPIRV-Cross translation of shaders/srbf_model_entry.frag for this mode count and family.
    static const std::string_view variants[4][2] = {
        {embedded_text(embedded::srbf_model_k1_linear_hlsl), embedded_text(embedded::srbf_model_k1_mirror_hlsl)},
        {embedded_text(embedded::srbf_model_k2_linear_hlsl), embedded_text(embedded::srbf_model_k2_mirror_hlsl)},
        {embedded_text(embedded::srbf_model_k3_linear_hlsl), embedded_text(embedded::srbf_model_k3_mirror_hlsl)},
        {embedded_text(embedded::srbf_model_k4_linear_hlsl), embedded_text(embedded::srbf_model_k4_mirror_hlsl)}};
    require(layout.shape.modes >= 1 && layout.shape.modes <= 4, "no HLSL for ", layout.shape.modes, " modes");
    const std::string_view text = variants[layout.shape.modes - 1][layout.shape.reparam == Reparam::mirror ? 1 : 0];
    return cat(shader_banner(layout, filter),
               "// HLSL (shader model 5.0) translated by SPIRV-Cross from the same evaluation as srbf_model.glsl. Bind the\n"
               "// layers of planes/ (model.json, in order) as one mipmapped Texture2DArray `planes` (register t0) with a\n"
               "// repeating, trilinear SamplerState `_planes_sampler` (s0), then call filtered_model(uv, lod, wi, wo) (the\n"
               "// model's value, clamped at 0; wi, wo unit, in the tangent frame, pointing away from the surface); the\n"
               "// entry point at the end (frag_main) shows the call. Through a texture map (texture_map.exr), bind it as\n"
               "// Texture2D<uint4> `texture_map` (t1) and set MAPPED (SPIRV_CROSS_CONSTANT_ID_2): the entry then reads the\n"
               "// model at exemplar_uv(uv), with lod the level of detail of uv * the map's size / the model's size.\n"
               "// LOBES, FILTER_TEXELS and MAPPED are set here:\n",
               "#define SPIRV_CROSS_CONSTANT_ID_0 ", layout.shape.lobes, "\n", "#define SPIRV_CROSS_CONSTANT_ID_1 ",
               filter == ModelFilter::texels ? "true" : "false", "\n", "#define SPIRV_CROSS_CONSTANT_ID_2 ", texture_map ? "true" : "false",
               "\n\n", text);
}

ExportSummary export_model(const ModelFile& model, const fs::path& dir, const ExportOptions& options) {
    std::error_code ec;
    require(!fs::exists(dir, ec), dir.string(), " exists: btf-export writes a new folder");
    if (options.texture_map) check_map_fits_model(*options.texture_map, model, options.texture_map_name);
    ExportSummary summary;
    summary.layout = texture_layout(model);
    summary.filter = chosen_model_filter(options.filter, model);
    // The model's levels as they are (not copied: a full-size model's planes are hundreds of MB), then
    // the padding down to 1x1.
    const std::vector<ModelLevel> padding = padding_levels(model);
    LevelList levels;
    for (const ModelLevel& l : model.levels) levels.push_back(&l);
    for (const ModelLevel& l : padding) levels.push_back(&l);
    const bool half = options.values == ExportValues::half || (options.values == ExportValues::as_model && model.precision == Precision::fp16);
    const OIIO::TypeDesc values = half ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::FLOAT;

    const fs::path target = fs::absolute(dir);
    const fs::path partial = temporary_beside(target);
    fs::create_directories(partial);
    try {
        nlohmann::ordered_json layers = nlohmann::ordered_json::array();
        const bool npz = options.format == ExportFormat::npz;
        if (npz) {
            write_npz(partial / "planes.npz", levels, summary.layout, half);
            summary.files.push_back("planes.npz");
        } else {
            fs::create_directories(partial / "planes");
        }
        for (std::size_t i = 0; i < summary.layout.planes.size(); ++i) {
            const uint32_t plane = summary.layout.planes[i];
            const std::string file = npz ? std::string("planes.npz") : "planes/" + layer_stem(i, plane, model.shape.modes) + ".exr";
            if (!npz) {
                write_layer(partial / file, levels, plane, values);
                summary.files.push_back(file);
            }
            nlohmann::ordered_json layer = {{"index", i}, {"file", file}, {"plane", plane}, {"content", layer_content(plane, model.shape.modes)}};
            if (plane > 0) {
                layer["lobe"] = (plane - 1) / (1 + model.shape.modes);
                if ((plane - 1) % (1 + model.shape.modes) != 0) layer["mode"] = (plane - 1) % (1 + model.shape.modes) - 1;
            }
            layers.push_back(layer);
        }
        const bool mapped = options.texture_map != nullptr;
        write_file_durably(partial / "srbf_model.glsl", standalone_glsl(summary.layout, summary.filter, mapped));
        write_file_durably(partial / "srbf_model.hlsl", standalone_hlsl(summary.layout, summary.filter, mapped));
        write_file_durably(partial / "srbf_model_webgl2.glsl", standalone_glsl_es(summary.layout, summary.filter, levels.size(), mapped));
        summary.files.push_back("srbf_model.glsl");
        summary.files.push_back("srbf_model.hlsl");
        summary.files.push_back("srbf_model_webgl2.glsl");
        nlohmann::ordered_json texture_map = nullptr;
        if (mapped) {
            const TextureMapFile& m = *options.texture_map;
            write_texture_map(partial / "texture_map.exr", m);
            summary.files.push_back("texture_map.exr");
            texture_map = {{"file", "texture_map.exr"},
                           {"source", options.texture_map_name},
                           {"width", m.map.width},
                           {"height", m.map.height},
                           {"seed", std::to_string(m.seed)},
                           {"lookup", "proto/texture-map.md: for surface coordinates (u, v), m = fract(u, v) * (width, height), t = floor(m); "
                                      "the model is read at (map[t].XY + m - t) / (the finest level's width, height), at the level of "
                                      "detail of (u, v) * (width, height) / (the finest level's width, height)"}};
        }

        nlohmann::ordered_json level_list = nlohmann::ordered_json::array();
        for (std::size_t l = 0; l < levels.size(); ++l) {
            nlohmann::ordered_json entry = {{"mip", l}, {"dataset_level", model.first_level + l}, {"width", levels[l]->width},
                                    {"height", levels[l]->height}, {"fitted", l < model.levels.size()}};
            if (l < model.levels.size()) entry["rms"] = levels[l]->rms;
            level_list.push_back(entry);
        }
        const nlohmann::ordered_json description = {
            {"format", "btf-export"},
            {"version", kExportVersion},
            {"software", software_version()},
            {"source", {{"model", options.source}, {"dataset", model.source_name}, {"dataset_key", model.source_key}, {"fitted_by", model.software}}},
            {"model",
             {{"lobes", summary.layout.shape.lobes},
              {"lobes_in_file", model.shape.lobes},
              {"live_lobes", summary.layout.live_lobes},
              {"modes", model.shape.modes},
              {"reparameterization", reparam_name(model.shape.reparam)},
              {"mode_family", model.shape.reparam == Reparam::mirror ? "mirror" : "linear"},
              {"value",
               "T(wi, wo) = sum_j F_j exp(sum_k lambda_jk (dot(psi_k, xi_jk) - 1)); psi_k = normalize(cos(alpha_k) wi + "
               "sin(alpha_k) wo), but psi_0 = (-wi.x, -wi.y, wi.z) for the mirror family"}}},
            {"tangent_frame",
             "right-handed: x along the texture's rows (increasing column), y up the image (towards row 0), z the surface normal; "
             "wi and wo point away from the surface"},
            {"texture_coordinates", "u along the rows, v down the image (row 0 at v = 0), texel i of a level of width W centred at "
                                    "(i + 0.5) / W; the material tiles (REPEAT)"},
            {"color", {{"encoding", model.color},
                       {"meaning", model.color == "srgb-decoded" ? "linear values (the data was decoded from sRGB before the fit)"
                                                                 : "the data's stored values in [0, 1] (display them as they are)"}}},
            {"values", half ? "half" : "float"},
            {"planes", npz ? "planes.npz: an array levelL per mip level L, shape (layers, height, width, 4); layer i of level L is levelL[i]"
                           : "planes/NN-*.exr: one RGBA OpenEXR file per layer, the mip levels as the file's own"},
            {"filter", model_filter_name(summary.filter)},
            {"levels", level_list},
            {"layers", layers},
            {"shaders", {{"glsl", "srbf_model.glsl"}, {"hlsl", "srbf_model.hlsl"}, {"glsl_es", "srbf_model_webgl2.glsl"}}},
            {"texture_map", texture_map},
        };
        write_json_durably(partial / "model.json", description);
        summary.files.insert(summary.files.begin(), "model.json");
        sync_filesystem(partial);  // the layers were written by OpenImageIO without an fsync each
        fs::rename(partial, target);
        sync_folder(target.parent_path());
    } catch (...) {
        fs::remove_all(partial, ec);
        throw;
    }
    for (const std::string& f : summary.files) summary.bytes += fs::file_size(target / f);
    for (std::size_t l = model.levels.size(); l < levels.size(); ++l) summary.padded_levels.push_back(uint32_t(model.first_level + l));
    return summary;
}

}  // namespace btf
