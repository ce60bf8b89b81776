// btf-export: a fitted model as files other tools read: OpenEXR layers with the model's mip levels,
// a JSON description and a standalone GLSL shader (compute/export/model_export.h,
// proto/export-format.md).
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "base/resources.h"
#include "command_line/command_line.h"
#include "export/model_export.h"
#include "model/model_file.h"
#include "model/model_filter.h"

int main(int argc, const char** argv) {
    return btf::run_main("btf-export", [&]() -> int {
        btf::CommandLine line("btf-export", "MODEL.btfm -o DIR [--format exr|npz] [--values half|float] [--filter texels|parameters] [--texture-map MAP]",
                              "Writes a fitted model as files other tools read (proto/export-format.md): DIR/model.json (what\n"
                              "the model is and how to evaluate it), DIR/planes/*.exr (one RGBA OpenEXR file per texture layer,\n"
                              "tiled, with the model's levels as the file's mipmap levels; or planes.npz), DIR/srbf_model.glsl (the\n"
                              "viewer's own evaluation and filtering, as GLSL to include in a renderer's shader) and\n"
                              "DIR/srbf_model.hlsl (the same as HLSL). With --texture-map, DIR/texture_map.exr too, and the\n"
                              "shaders read the model through it. DIR must not exist.");
        std::vector<std::string> positional;
        std::string out, values_name = "as-model", filter_name = "auto", format_name = "exr", map_name;
        line.positionals("MODEL", positional, "The model file (.btfm), as btf-fit or btf-client download wrote it");
        line.text("-o", out, "DIR", "The folder to write (required; created, must not exist)");
        line.text("--values", values_name, "V",
                  "How the layers store values: as-model (default: half for an fp16 model, float for fp32), half or float");
        line.text("--format", format_name, "F",
                  "Where the layers go: exr (default: planes/NN-*.exr, one OpenEXR file per layer with the mip levels) or npz "
                  "(planes.npz for numpy: an array levelL of shape (layers, height, width, 4) per mip level)");
        line.text("--filter", filter_name, "F",
                  "The shader's filtering between texels and levels: texels (exact, the viewer's default), parameters (the "
                  "sampler blends the planes: cheaper, wrong where neighbours differ) or auto (default: what the fit "
                  "recommends, recorded in the model)");
        line.text("--texture-map", map_name, "MAP",
                  "A texture map of this model (btf-texture's output, proto/texture-map.md) to export with it as "
                  "texture_map.exr: a surface larger than the sample, read through the map by the exported shaders "
                  "(default: none)");
        if (!line.parse(argc, argv)) return 0;
        if (positional.size() != 1) throw btf::UsageError("expected one MODEL file");
        if (out.empty()) throw btf::UsageError("no output folder given (-o DIR)");
        btf::ExportOptions options;
        if (values_name == "half") options.values = btf::ExportValues::half;
        else if (values_name == "float") options.values = btf::ExportValues::full;
        else if (values_name != "as-model") throw btf::UsageError("--values must be as-model, half or float, got \"" + values_name + "\"");
        if (format_name == "npz") options.format = btf::ExportFormat::npz;
        else if (format_name != "exr") throw btf::UsageError("--format must be exr or npz, got \"" + format_name + "\"");
        if (!btf::parse_filter_choice(filter_name, options.filter))
            throw btf::UsageError(btf::cat("--filter must be ", btf::model_filter_choices(), ", got '", filter_name, "'"));
        options.source = positional[0];
        const btf::ModelFile model = btf::read_model(positional[0]);
        std::optional<btf::TextureMapFile> map;
        if (!map_name.empty()) {
            map = btf::read_texture_map(map_name);
            options.texture_map = &*map;
            options.texture_map_name = map_name;
        }
        const btf::ExportSummary s = btf::export_model(model, out, options);
        std::printf("model    %s: %s, %u live lobes, levels %u..%u of the dataset (%ux%u finest)\n", positional[0].c_str(),
                    model.shape.describe().c_str(), s.layout.shape.lobes, model.first_level,
                    model.first_level + unsigned(model.levels.size()) - 1, model.levels.front().width, model.levels.front().height);
        if (!s.padded_levels.empty())
            std::printf("levels   %zu coarser levels (down to 1x1) averaged from the model's coarsest, so that the mip chain is whole\n",
                        s.padded_levels.size());
        if (options.format == btf::ExportFormat::npz)
            std::printf("layers   %zu in %s/planes.npz (an array per mip level)\n", s.layout.planes.size(), out.c_str());
        else
            std::printf("layers   %zu OpenEXR files in %s/planes\n", s.layout.planes.size(), out.c_str());
        std::printf("shaders  %s/srbf_model.glsl and .hlsl, filter %s\n", out.c_str(), std::string(btf::model_filter_name(s.filter)).c_str());
        if (map)
            std::printf("map      %s/texture_map.exr: %ux%u texels of the model, read through by the shaders\n", out.c_str(), map->map.width,
                        map->map.height);
        std::printf("wrote    %s: %zu files, %s\n", out.c_str(), s.files.size(), btf::format_bytes(s.bytes).c_str());
        return 0;
    });
}
