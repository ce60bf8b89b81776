// btf-client view and render: command-line handling over the viewer library (window.h, offscreen.h).
#include "viewer_commands.h"

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <OpenImageIO/argparse.h>

#include "base/error.h"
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

struct UsageError : Error {
    using Error::Error;
};

// "A,B,..." as min_count to max_count numbers; a UsageError naming the option otherwise.
std::vector<double> numbers(const std::string& text, const char* option, std::size_t min_count, std::size_t max_count) {
    std::vector<double> values;
    std::size_t start = 0;
    for (;;) {
        const auto comma = text.find(',', start);
        const auto v = parse_number<double>(std::string_view(text).substr(start, comma == std::string::npos ? std::string::npos : comma - start));
        if (!v) throw UsageError(cat(option, " ", text, ": not a comma-separated list of numbers"));
        values.push_back(*v);
        if (comma == std::string::npos) break;
        start = comma + 1;
    }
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

void common_options(OIIO::ArgParse& ap, std::vector<std::string>& positional) {
    ap.arg("filename").hidden().action([&](OIIO::cspan<const char*> a) { positional.emplace_back(a[0]); });
    ap.arg("--model-url URL").help("Load the model from a server job instead of a file: http://HOST:PORT/v1/jobs/ID[/model]");
    ap.arg("--token-file FILE").help("The server's bearer token for --model-url (default: $BTF_TOKEN, else the config file's, as for the job commands)");
    ap.arg("--mesh MESH").help("plane (default), sphere, cloth, knot (69630 triangles) or an OBJ file").defaultval(std::string("plane"));
    ap.arg("--view THETA,PHI").help("The camera's direction from the object, degrees (theta from the plane's normal, phi from "
                                    "its x axis towards 'up the image'; default 45,270). In texel space: wo")
        .defaultval(std::string("45,270"));
    ap.arg("--distance D").help("The camera's distance from the origin (default 3.2; meshes fit the unit sphere)")
        .defaultval(std::string("3.2"));
    ap.arg("--light THETA,PHI").help("The point light's direction, as --view (default 40,315). In texel space: wi")
        .defaultval(std::string("40,315"));
    ap.arg("--light-distance D").help("The light's distance from the origin (default 3)").defaultval(std::string("3"));
    ap.arg("--light-intensity I").help("The model's value times I / distance^2 reaches the eye (default 9)")
        .defaultval(std::string("9"));
    ap.arg("--exposure E").help("Multiplies what is shown (default 1)").defaultval(std::string("1"));
    ap.arg("--repeat N").help("Texture coordinates times N: the material repeats N times across a mesh (default 1)")
        .defaultval(std::string("1"));
    // Its old name, which btf-fit's --tile (the fit's tile edge) made ambiguous: still read, with a note.
    ap.arg("--tile N").hidden();
    ap.arg("--fov DEGREES").help("The camera's vertical field of view (default 45)").defaultval(std::string("45"));
    ap.arg("--no-light-sphere").help("Do not draw the light's small sphere").store_true();
    ap.arg("--fp16-textures").help("Hold the model's planes as half floats on the device whatever the file holds (half "
                                   "the memory; faster where texture reads dominate, e.g. lavapipe)").store_true();
    ap.arg("--filter F").help(cat("Between texels and mip levels: 'texels' evaluates the model at the texels the sampler "
                                  "reads and blends the colours (exact), 'parameters' lets the sampler blend the model's "
                                  "planes (about twice as fast, wrong where neighbours differ); default 'auto': the one "
                                  "the fit's measured rendered error recommends (recorded in the model), else ",
                                  model_filter_name(kDefaultViewerFilter)))
        .defaultval(std::string("auto"));
    ap.arg("--device D").help("Vulkan device by name or index (default: $BTF_DEVICE, else the best)");
}

// --filter, checked before anything is loaded: nullopt for 'auto'.
std::optional<ModelFilter> filter_option(OIIO::ArgParse& ap) {
    const std::string name = ap["filter"].get<std::string>();
    if (name == "auto") return std::nullopt;
    const std::optional<ModelFilter> filter = parse_model_filter(name);
    if (!filter) {
        std::string names = "'auto'";
        for (std::size_t i = 0; i < std::size(kModelFilters); ++i)
            names += cat(i + 1 == std::size(kModelFilters) ? " or '" : ", '", model_filter_name(kModelFilters[i]), "'");
        throw UsageError(cat("--filter must be ", names, ", got '", name, "'"));
    }
    return filter;
}

// The filter to use: the one asked for, else the model's recommended one, else the default.
ModelFilter chosen_filter(std::optional<ModelFilter> asked, const ModelFile& model) {
    return asked ? *asked : model_recommended_filter(model).value_or(kDefaultViewerFilter);
}

TextureValues texture_values(OIIO::ArgParse& ap) {
    return ap["fp16-textures"].get<int>() != 0 ? TextureValues::fp16 : TextureValues::as_model;
}

double real(OIIO::ArgParse& ap, const char* name) {
    const std::string text = ap[name].get<std::string>();
    const auto v = parse_number<double>(text);
    if (!v || !std::isfinite(*v)) throw UsageError(cat("--", name, " ", text, ": not a number"));
    return *v;
}

SceneSettings scene_options(OIIO::ArgParse& ap) {
    SceneSettings s;
    const auto view = numbers(ap["view"].get<std::string>(), "--view", 2, 2);
    const auto light = numbers(ap["light"].get<std::string>(), "--light", 2, 2);
    s.camera = {view[0], view[1], real(ap, "distance")};
    s.light = {light[0], light[1], real(ap, "light-distance")};
    s.light_intensity = real(ap, "light-intensity");
    s.exposure = real(ap, "exposure");
    s.tiling = real(ap, "repeat");
    if (!ap["tile"].get<std::string>().empty()) {
        std::fprintf(stderr, "btf-client: --tile is now --repeat (btf-fit's --tile is the fit's tile edge)\n");
        s.tiling = real(ap, "tile");
    }
    s.fov_deg = real(ap, "fov");
    s.show_light = ap["no-light-sphere"].get<int>() == 0;
    if (s.camera.distance <= 0 || s.light.distance <= 0) throw UsageError("distances must be positive");
    if (s.fov_deg <= 1 || s.fov_deg >= 170) throw UsageError("--fov must be between 1 and 170 degrees");
    return s;
}

ModelFile load_model(OIIO::ArgParse& ap, const std::vector<std::string>& positional) {
    const std::string url = ap["model-url"].get<std::string>();
    if (!url.empty()) {
        if (!positional.empty()) throw UsageError("give either MODEL or --model-url, not both");
        return fetch_model(url, model_url_token(url, ap["token-file"].get<std::string>()));
    }
    if (positional.size() != 1) throw UsageError("expected one MODEL file (or --model-url)");
    return read_model(positional[0]);
}

vk::ContextOptions context_options(OIIO::ArgParse& ap) {
    vk::ContextOptions o;
    o.device = ap["device"].get<std::string>();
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
    OIIO::ArgParse ap;
    std::vector<std::string> positional;
    ap.intro("btf-client render: render an SRBF model offscreen, the viewer's renderer without a window.\n"
             "Perspective (default): the mesh under a point light, from a camera orbiting the origin.\n"
             "Texel space (--texel-space): the flat sample as the dataset's camera saw it for one (light, view)\n"
             "pair, pixel (x, y) = texel (x, y) of the level, to compare pixel for pixel with a measured image.")
        .usage("btf-client render [options] MODEL.btfm -o OUT.png")
        .exit_on_error(false);
    common_options(ap, positional);
    ap.arg("-o FILE").help("The image to write: PNG (8 bits) or any 8-bit format OpenImageIO writes; .exr is float");
    ap.arg("--size WxH").help("Image size in perspective mode (default 512x512)").defaultval(std::string("512x512"));
    ap.arg("--texel-space").help("Render the flat sample in texel space at --light / --view").store_true();
    ap.arg("--level L").help("Texel space: the dataset's mip level to render (default: the model's finest); a fraction "
                             "(2.5) samples between that level and the next coarser one, trilinearly")
        .defaultval(std::string("-1"));
    ap.arg("--offset DX,DY").help("Texel space: shift the sampled points by DX, DY texels (0.5,0.5: every pixel between "
                                  "four texels; default 0,0: texel centres)")
        .defaultval(std::string("0,0"));
    ap.arg("--magnify M").help("Texel space: M x M pixels per texel (1..64, default 1), to see between texels").defaultval(1);
    if (ap.parse_args(argc, const_cast<const char**>(argv)) < 0) {
        std::fprintf(stderr, "btf-client render: %s\n", ap.geterror().c_str());
        ap.briefusage();
        return 2;
    }
    if (ap.aborted()) return 0;
    const std::string out = ap["o"].get<std::string>();
    if (out.empty()) throw UsageError("no output image given (-o OUT.png)");
    const SceneSettings scene = scene_options(ap);
    const std::optional<ModelFilter> asked_filter = filter_option(ap);
    const auto [width, height] = size_option(ap["size"].get<std::string>(), "--size");
    const bool texel_space = ap["texel-space"].get<int>() != 0;
    const std::filesystem::path out_path(out);
    const bool exr = out_path.extension() == ".exr" || out_path.extension() == ".EXR";
    std::optional<TexelSpaceSettings> texel;
    if (texel_space) {
        texel.emplace();
        texel->wi = tangent_direction(numbers(ap["light"].get<std::string>(), "--light", 2, 2), "--light");
        texel->wo = tangent_direction(numbers(ap["view"].get<std::string>(), "--view", 2, 2), "--view");
        texel->exposure = scene.exposure;
        const std::vector<double> offset = numbers(ap["offset"].get<std::string>(), "--offset", 2, 2);
        texel->offset_x = offset[0], texel->offset_y = offset[1];
        const int magnify = ap["magnify"].get<int>();
        if (magnify < 1 || magnify > 64) throw UsageError(cat("--magnify must be 1..64, got ", magnify));
        texel->magnification = uint32_t(magnify);
    }
    const std::string mesh_name = ap["mesh"].get<std::string>();

    const ModelFile model = load_model(ap, positional);
    if (texel) {
        const double level = real(ap, "level");
        const int first = int(model.first_level), last = first + int(model.levels.size()) - 1;
        if (level != -1 && !(level >= first && level <= last))
            throw Error(cat("--level ", level, ": the model holds the dataset's levels ", first, " to ", last));
        const double from_finest = level == -1 ? 0.0 : level - first;
        texel->level = uint32_t(std::floor(from_finest));
        texel->between_levels = from_finest - std::floor(from_finest);
    }
    const ModelFilter filter = chosen_filter(asked_filter, model);
    const vk::Context ctx(context_options(ap));
    const ModelTextures textures(ctx, model, texture_values(ap));
    OffscreenRenderer renderer(ctx, textures, exr ? TargetPrecision::float32 : TargetPrecision::unorm8, filter);
    RenderedImage image;
    if (texel) {
        image = renderer.render_texel_space(*texel);
    } else {
        const GpuMesh mesh(ctx, load_mesh(mesh_name));
        image = renderer.render_scene(mesh, scene, width, height);
    }
    write_image(out_path, image);
    std::printf("%s: %ux%u, %s, %s\n", out.c_str(), image.width, image.height, textures.layout().shape.describe().c_str(),
                texel ? cat("texel space, level ", model.first_level + texel->level + texel->between_levels).c_str()
                      : mesh_name.c_str());
    return validation_status(ctx, "btf-client render");
}

int view_command(int argc, char** argv) {
    OIIO::ArgParse ap;
    std::vector<std::string> positional;
    ap.intro("btf-client view: a window that renders an SRBF model on a mesh under a point light, evaluated per\n"
             "pixel from mipmapped parameter textures (thesis 3.3.6).\n"
             "Mouse: left drag orbits, right (or shift + left) drag moves the light, the wheel zooms.\n"
             "Keys: arrows move the light, + / - exposure, T / G tiling, L the light's sphere, 1-4 plane / sphere /\n"
             "cloth / knot, P screenshot (btf-view-N.png), Esc or Q quits. The title shows the frame rate.")
        .usage("btf-client view [options] MODEL.btfm")
        .exit_on_error(false);
    common_options(ap, positional);
    ap.arg("--size WxH").help("Window size (default 1024x768)").defaultval(std::string("1024x768"));
    ap.arg("--frames N").help("Quit after N frames (for scripts and tests)").defaultval(0);
    ap.arg("--spin-camera DEG").help("Frame i shows the camera at phi + i * DEG").defaultval(std::string("0"));
    ap.arg("--spin-light DEG").help("Frame i shows the light at phi + i * DEG").defaultval(std::string("0"));
    ap.arg("--screenshot FILE").help("With --frames: save the last frame as shown (PNG)");
    ap.arg("--screenshot-dir DIR").help("Where P saves screenshots (default: the current folder)").defaultval(std::string("."));
    ap.arg("--vsync").help("Present in step with the display (default: as fast as possible, to show the frame rate)").store_true();
    if (ap.parse_args(argc, const_cast<const char**>(argv)) < 0) {
        std::fprintf(stderr, "btf-client view: %s\n", ap.geterror().c_str());
        ap.briefusage();
        return 2;
    }
    if (ap.aborted()) return 0;
    const SceneSettings scene = scene_options(ap);
    WindowOptions w;
    std::tie(w.width, w.height) = size_option(ap["size"].get<std::string>(), "--size");
    const int frames = ap["frames"].get<int>();
    if (frames < 0) throw UsageError("--frames must not be negative");
    if (frames > 0) w.frames = uint64_t(frames);
    w.spin_camera_deg = real(ap, "spin-camera");
    w.spin_light_deg = real(ap, "spin-light");
    w.screenshot = ap["screenshot"].get<std::string>();
    if (!w.screenshot.empty() && !w.frames) throw UsageError("--screenshot needs --frames (P saves screenshots interactively)");
    w.screenshot_dir = ap["screenshot-dir"].get<std::string>();
    w.vsync = ap["vsync"].get<int>() != 0;
    w.context = context_options(ap);
    w.textures = texture_values(ap);
    const std::optional<ModelFilter> asked_filter = filter_option(ap);
    const Mesh mesh = load_mesh(ap["mesh"].get<std::string>());
    const ModelFile model = load_model(ap, positional);
    w.filter = chosen_filter(asked_filter, model);
    w.title = cat("btf-client view - ", model.source_name.empty() ? std::string("model") : model.source_name);
    return run_window(model, mesh, scene, w);
}

}  // namespace

bool is_viewer_command(std::string_view command) { return command == "view" || command == "render"; }

int run_viewer_command(std::string_view command, int argc, char** argv) {
    const std::string program = cat("btf-client ", command);
    try {
        return command == "render" ? render_command(argc, argv) : view_command(argc, argv);
    } catch (const UsageError& e) {
        std::fprintf(stderr, "%s: %s (see --help)\n", program.c_str(), e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s: error: %s\n", program.c_str(), e.what());
        return 1;
    }
}

}  // namespace btf::client
