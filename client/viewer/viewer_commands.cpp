// btf-client view and render: command-line handling over the viewer library (window.h, offscreen.h).
#include "viewer_commands.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "base/error.h"
#include "command_line/command_line.h"
#include "model/directions.h"
#include "mesh.h"
#include "model_fetch.h"
#include "model/model_file.h"
#include "offscreen.h"
#include "base/parse.h"
#include "renderer.h"
#include "window.h"

namespace btf::client {
namespace {

using namespace btf::viewer;

// "A,B,..." as min_count to max_count numbers; a UsageError naming the option otherwise.
std::vector<double> numbers(const std::string& text, const char* option, std::size_t min_count, std::size_t max_count) {
    const std::optional<std::vector<double>> parsed = parse_number_list<double>(text);
    if (!parsed) throw UsageError(cat(option, " ", text, ": not a comma-separated list of numbers"));
    const std::vector<double>& values = *parsed;
    if (values.size() < min_count || values.size() > max_count)
        throw UsageError(cat(option, " ", text, ": expected ", min_count == max_count ? cat(min_count) : cat(min_count, " or ", max_count),
                             " numbers"));
    return values;
}

std::pair<uint32_t, uint32_t> size_option(const std::string& text, const char* option) {
    const auto x = text.find_first_of("xX");
    const auto w = parse_number<uint32_t>(std::string_view(text).substr(0, x));
    const auto h = x == std::string::npos ? w : parse_number<uint32_t>(std::string_view(text).substr(x + 1));
    if (!w || !h || *w == 0 || *h == 0 || *w > 16384 || *h > 16384)
        throw UsageError(cat(option, " ", text, ": expected WxH (or N), 1 to 16384 each"));
    return {*w, *h};
}

// What view and render both take.
struct ViewerArgs {
    std::vector<std::string> positional;
    std::string model_url, token_file, mesh = "plane", view = "45,270", light = "40,315", filter = "auto", device, texture_map,
                sampling;  // empty: the command's default
    double distance = 3.2, light_distance = 3, light_intensity = 9, exposure = 1, repeat = 1, old_tile = 1, fov = 45;
    bool no_light_sphere = false, fp16_textures = false;
};

void common_options(CommandLine& line, ViewerArgs& a) {
    constexpr double lowest = std::numeric_limits<double>::lowest(), highest = std::numeric_limits<double>::max();
    line.positionals("MODEL", a.positional, "The model file (.btfm), unless --model-url names a server's");
    line.text("--model-url", a.model_url, "URL", "Load the model from a server job instead of a file: http://HOST:PORT/v1/jobs/ID[/model]");
    line.text("--token-file", a.token_file, "FILE",
              "The server's bearer token for --model-url (default: $BTF_TOKEN, else the config file's, as for the job commands)");
    line.text("--mesh", a.mesh, "MESH", "plane (default), sphere, cloth, knot (69630 triangles) or an OBJ file");
    line.text("--view", a.view, "THETA,PHI",
              "The camera's direction from the object, degrees (theta from the plane's normal, phi from its x axis towards "
              "'up the image'; default 45,270). In texel space: wo");
    line.number("--distance", a.distance, "D", lowest, highest, "The camera's distance from the origin (default 3.2; meshes fit the unit sphere)");
    line.text("--light", a.light, "THETA,PHI", "The point light's direction, as --view (default 40,315). In texel space: wi");
    line.number("--light-distance", a.light_distance, "D", lowest, highest, "The light's distance from the origin (default 3)");
    line.number("--light-intensity", a.light_intensity, "I", lowest, highest, "The model's value times I / distance^2 reaches the eye (default 9)");
    line.number("--exposure", a.exposure, "E", lowest, highest, "Multiplies what is shown (default 1)");
    line.number("--repeat", a.repeat, "N", lowest, highest, "Texture coordinates times N: the material repeats N times across a mesh (default 1)");
    // Its old name, which btf-fit's --tile (the fit's tile edge) made ambiguous: still read, with a note.
    line.number("--tile", a.old_tile, "N", lowest, highest, "");
    line.number("--fov", a.fov, "DEGREES", 1.0, 170.0, "The camera's vertical field of view (default 45)");
    line.flag("--no-light-sphere", a.no_light_sphere, "Do not draw the light's small sphere");
    line.flag("--fp16-textures", a.fp16_textures,
              "Hold the model's planes as half floats on the device whatever the file holds (half the memory; faster where "
              "texture reads dominate, e.g. lavapipe)");
    line.text("--filter", a.filter,
              "F",
              cat("Between texels and mip levels: 'texels' evaluates the model at the texels the sampler reads and blends the "
                  "colours (exact), 'parameters' lets the sampler blend the model's planes (about twice as fast as texels with "
                  "--sampling exact, wrong where neighbours differ); default 'auto': the one the fit's measured rendered error recommends (recorded in the "
                  "model), else ",
                  model_filter_name(kDefaultViewerFilter)));
    line.text("--sampling", a.sampling, "S",
              "With the texels filter: 'progressive' evaluates one of the texels per pixel and frame, chosen at random with "
              "the filter's weights, and averages the frames while the view stays the same (exact once converged; a single "
              "frame is noisy where neighbouring texels differ; on lavapipe 1.5-2.5x the frame rate of 'parameters'); "
              "'exact' evaluates every texel every frame. Default: progressive for view (a window), exact for render");
    line.text("--texture-map", a.texture_map, "MAP",
              "Show the surface through a texture map (btf-texture's MAP.exr, made from this model or its dataset): every "
              "map texel shows the model of the texel it names, so the material covers the map's texels without repeating; "
              "--repeat then repeats the map");
    line.text("--device", a.device, "D", "Vulkan device by name or index (default: $BTF_DEVICE, else the best)");
}

// --texture-map, read and checked against the model: nullopt without one.
std::optional<TextureMap> texture_map_option(const ViewerArgs& a, const ModelFile& model) {
    if (a.texture_map.empty()) return std::nullopt;
    TextureMapFile file = read_texture_map(a.texture_map);
    check_map_fits_model(file, model, a.texture_map);
    return std::move(file.map);
}

// --filter, checked before anything is loaded: nullopt for 'auto'.
std::optional<ModelFilter> filter_option(const ViewerArgs& a) {
    std::optional<ModelFilter> asked;
    if (!parse_filter_choice(a.filter, asked)) throw UsageError(cat("--filter must be ", model_filter_choices(), ", got '", a.filter, "'"));
    return asked;
}

// --sampling, checked before anything is loaded.
TexelSampling sampling_option(const ViewerArgs& a, TexelSampling command_default) {
    if (a.sampling.empty()) return command_default;
    const std::optional<TexelSampling> s = parse_texel_sampling(a.sampling);
    if (!s) throw UsageError(cat("--sampling must be 'exact' or 'progressive', got '", a.sampling, "'"));
    return *s;
}

TextureValues texture_values(const ViewerArgs& a) { return a.fp16_textures ? TextureValues::fp16 : TextureValues::as_model; }

SceneSettings scene_options(const CommandLine& line, const ViewerArgs& a) {
    SceneSettings s;
    const auto view = numbers(a.view, "--view", 2, 2);
    const auto light = numbers(a.light, "--light", 2, 2);
    s.camera = {view[0], view[1], a.distance};
    s.light = {light[0], light[1], a.light_distance};
    s.light_intensity = a.light_intensity;
    s.exposure = a.exposure;
    s.tiling = a.repeat;
    if (line.given("--tile")) {
        std::fprintf(stderr, "btf-client: --tile is now --repeat (btf-fit's --tile is the fit's tile edge)\n");
        s.tiling = a.old_tile;
    }
    s.fov_deg = a.fov;
    s.show_light = !a.no_light_sphere;
    if (s.camera.distance <= 0 || s.light.distance <= 0) throw UsageError("distances must be positive");
    return s;
}

ModelFile load_model(const ViewerArgs& a) {
    if (!a.model_url.empty()) {
        if (!a.positional.empty()) throw UsageError("give either MODEL or --model-url, not both");
        return fetch_model(a.model_url, model_url_token(a.model_url, a.token_file));
    }
    if (a.positional.size() != 1) throw UsageError("expected one MODEL file (or --model-url)");
    return read_model(a.positional[0]);
}

vk::ContextOptions context_options(const ViewerArgs& a) {
    vk::ContextOptions o;
    o.device = a.device;
    o.graphics = true;
    return o;
}

// Direction (theta, phi) in degrees to a unit vector of the tangent frame (the Bonn convention).
Vec3 tangent_direction(const std::vector<double>& angles, const char* option) {
    if (!(angles[0] >= 0 && angles[0] < 90)) throw UsageError(cat(option, ": theta must be in [0, 90) in texel space"));
    return direction_from_angles({angles[0], angles[1]});
}

int validation_status(const vk::Context& ctx, const char* program) {
    if (ctx.validation_enabled() && ctx.validation_error_count() > 0) {
        std::fprintf(stderr, "%s: %zu Vulkan validation errors\n", program, ctx.validation_error_count());
        return 1;
    }
    return 0;
}

int render_command(int argc, char** argv) {
    CommandLine line("btf-client render", "[options] MODEL.btfm -o OUT.png",
                     "Renders an SRBF model offscreen, the viewer's renderer without a window. Perspective (default): the mesh\n"
                     "under a point light, from a camera orbiting the origin. Texel space (--texel-space): the flat sample as\n"
                     "the dataset's camera saw it for one (light, view) pair, pixel (x, y) = texel (x, y) of the level, to\n"
                     "compare pixel for pixel with a measured image (through --texture-map: texel (x, y) of the map, at the\n"
                     "level's LOD).");
    ViewerArgs a;
    std::string out, size_text = "512x512", offset_text = "0,0";
    bool texel_space = false;
    double level = -1;
    uint32_t magnify = 1, progressive_frames = kProgressiveFrames;
    common_options(line, a);
    line.text("-o", out, "FILE", "The image to write: PNG (8 bits) or any 8-bit format OpenImageIO writes; .exr is float");
    line.text("--size", size_text, "WxH", "Image size in perspective mode (default 512x512)");
    line.flag("--texel-space", texel_space, "Render the flat sample in texel space at --light / --view");
    line.number("--level", level, "L", -1.0, 31.0,
                "Texel space: the dataset's mip level to render (default: the model's finest); a fraction (2.5) samples between "
                "that level and the next coarser one, trilinearly");
    line.text("--offset", offset_text, "DX,DY",
              "Texel space: shift the sampled points by DX, DY texels (0.5,0.5: every pixel between four texels; default 0,0: "
              "texel centres)");
    line.number("--magnify", magnify, "M", 1u, 64u, "Texel space: M x M pixels per texel (1..64, default 1), to see between texels");
    line.number("--frames", progressive_frames, "N", 1u, 65536u,
                cat("With --sampling progressive: the frames averaged into the image (default ", kProgressiveFrames, ")"));
    if (!line.parse(argc, argv)) return 0;
    if (out.empty()) throw UsageError("no output image given (-o OUT.png)");
    const SceneSettings scene = scene_options(line, a);
    const std::optional<ModelFilter> asked_filter = filter_option(a);
    const TexelSampling sampling = sampling_option(a, TexelSampling::exact);
    const auto [width, height] = size_option(size_text, "--size");
    const std::filesystem::path out_path(out);
    const bool exr = out_path.extension() == ".exr" || out_path.extension() == ".EXR";
    std::optional<TexelSpaceSettings> texel;
    if (texel_space) {
        texel.emplace();
        texel->wi = tangent_direction(numbers(a.light, "--light", 2, 2), "--light");
        texel->wo = tangent_direction(numbers(a.view, "--view", 2, 2), "--view");
        texel->exposure = scene.exposure;
        const std::vector<double> offset = numbers(offset_text, "--offset", 2, 2);
        texel->offset_x = offset[0], texel->offset_y = offset[1];
        texel->magnification = magnify;
    }
    const std::string& mesh_name = a.mesh;

    const ModelFile model = load_model(a);
    if (texel) {
        const int first = int(model.first_level), last = first + int(model.levels.size()) - 1;
        if (level != -1 && !(level >= first && level <= last))
            throw Error(cat("--level ", level, ": the model holds the dataset's levels ", first, " to ", last));
        const double from_finest = level == -1 ? 0.0 : level - first;
        texel->level = uint32_t(std::floor(from_finest));
        texel->between_levels = from_finest - std::floor(from_finest);
    }
    const ModelFilter filter = chosen_model_filter(asked_filter, model);
    const std::optional<TextureMap> map = texture_map_option(a, model);
    const vk::Context ctx(context_options(a));
    const ModelTextures textures(ctx, model, texture_values(a), map ? &*map : nullptr);
    OffscreenRenderer renderer(ctx, textures, exr ? TargetPrecision::float32 : TargetPrecision::unorm8, filter, sampling,
                               progressive_frames);
    RenderedImage image;
    if (texel) {
        image = renderer.render_texel_space(*texel);
    } else {
        const GpuMesh mesh(ctx, load_mesh(mesh_name));
        image = renderer.render_scene(mesh, scene, width, height);
    }
    write_image(out_path, image);
    std::printf("%s: %ux%u, %s, %s%s\n", out.c_str(), image.width, image.height, textures.layout().shape.describe().c_str(),
                texel ? cat("texel space, level ", model.first_level + texel->level + texel->between_levels).c_str()
                      : mesh_name.c_str(),
                map ? cat(", through ", a.texture_map, " (", map->width, "x", map->height, ")").c_str() : "");
    return validation_status(ctx, "btf-client render");
}

int view_command(int argc, char** argv) {
    CommandLine line("btf-client view", "[options] MODEL.btfm",
                     "A window that renders an SRBF model on a mesh under a point light, evaluated per pixel from mipmapped\n"
                     "parameter textures (thesis 3.3.6).\n"
                     "Mouse: left drag orbits, right (or shift + left) drag moves the light, the wheel zooms.\n"
                     "Keys: arrows move the light, + / - exposure, T / G tiling, L the light's sphere, 1-4 plane / sphere /\n"
                     "cloth / knot, P screenshot (btf-view-N.png), Esc or Q quits. The title shows the frame rate.");
    ViewerArgs a;
    WindowOptions w;
    std::string size_text = "1024x768", screenshot, screenshot_dir = ".";
    uint64_t frames = 0;
    constexpr double lowest = std::numeric_limits<double>::lowest(), highest = std::numeric_limits<double>::max();
    common_options(line, a);
    line.text("--size", size_text, "WxH", "Window size (default 1024x768)");
    line.number("--frames", frames, "N", uint64_t{0}, ~uint64_t{0}, "Quit after N frames (for scripts and tests)");
    line.number("--spin-camera", w.spin_camera_deg, "DEG", lowest, highest, "Frame i shows the camera at phi + i * DEG");
    line.number("--spin-light", w.spin_light_deg, "DEG", lowest, highest, "Frame i shows the light at phi + i * DEG");
    line.text("--screenshot", screenshot, "FILE", "With --frames: save the last frame as shown (PNG)");
    line.text("--screenshot-dir", screenshot_dir, "DIR", "Where P saves screenshots (default: the current folder)");
    line.flag("--vsync", w.vsync, "Present in step with the display (default: as fast as possible, to show the frame rate)");
    if (!line.parse(argc, argv)) return 0;
    const SceneSettings scene = scene_options(line, a);
    std::tie(w.width, w.height) = size_option(size_text, "--size");
    if (frames > 0) w.frames = frames;
    w.screenshot = screenshot;
    w.screenshot_dir = screenshot_dir;
    if (!w.screenshot.empty() && !w.frames) throw UsageError("--screenshot needs --frames (P saves screenshots interactively)");
    w.context = context_options(a);
    w.textures = texture_values(a);
    const std::optional<ModelFilter> asked_filter = filter_option(a);
    w.sampling = sampling_option(a, TexelSampling::progressive);
    const Mesh mesh = load_mesh(a.mesh);
    const ModelFile model = load_model(a);
    w.filter = chosen_model_filter(asked_filter, model);
    const std::optional<TextureMap> map = texture_map_option(a, model);
    w.texture_map = map ? &*map : nullptr;
    w.title = cat("btf-client view - ", model.source_name.empty() ? std::string("model") : model.source_name);
    return run_window(model, mesh, scene, w);
}

}  // namespace

bool is_viewer_command(std::string_view command) { return command == "view" || command == "render"; }

int run_viewer_command(std::string_view command, int argc, char** argv) {
    return run_main("btf-client", [&] { return command == "render" ? render_command(argc, argv) : view_command(argc, argv); },
                    cat("btf-client ", command));
}

}  // namespace btf::client
