// `btf-client view`: a GLFW window with a Vulkan swapchain showing the renderer's scene (renderer.h).
//
// Controls: left drag orbits the camera, right drag (or shift + left drag) moves the light, the wheel
// zooms; arrow keys move the light (left/right around, up/down towards/away from the normal); + and -
// change the exposure, T and G the tiling; L shows or hides the light's sphere; 1 to 4 switch to the
// plane, sphere, cloth and knot; P saves a screenshot (PNG); Esc or Q quits. The title shows the frame
// rate.
//
// For automation (tests, demos): `frames` ends the loop after that many frames; frame i (0-based)
// shows the camera at phi + i * spin_camera_deg and the light at phi + i * spin_light_deg; with a
// screenshot path the last frame is saved there, read back from the swapchain image that was
// presented (so it is what the window showed).
//
// Progressive sampling (renderer.h, TexelSampling; the default for the texels filter): while the scene,
// the mesh and the window's size stay the same, each frame is averaged with the ones before it, up to
// kProgressiveFrames; after that the window only shows the average again (a still view costs a copy).
// Any change starts the average afresh.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "mesh.h"
#include "model/model_file.h"
#include "renderer.h"
#include "vk/vulkan.h"

namespace btf::viewer {

struct WindowOptions {
    uint32_t width = 1024, height = 768;
    std::optional<uint64_t> frames;
    double spin_camera_deg = 0, spin_light_deg = 0;
    std::filesystem::path screenshot;                 // the last frame, with `frames`
    std::filesystem::path screenshot_dir = ".";       // where P saves btf-view-N.png
    bool vsync = false;                               // FIFO presentation; off: mailbox or immediate where offered
    std::string title = "btf-client view";
    vk::ContextOptions context;                       // device choice, validation
    TextureValues textures = TextureValues::as_model;
    ModelFilter filter = kDefaultViewerFilter;
    TexelSampling sampling = TexelSampling::progressive;
    const TextureMap* texture_map = nullptr;          // the surface through a map (ModelTextures); must outlive the window
};

// Opens the window and runs until it is closed or the frames are done. Returns 0, or 1 when
// validation reported errors. Throws btf::Error when there is no display, no Vulkan surface support
// or the device cannot present, and for what the renderer refuses.
int run_window(const ModelFile& model, const Mesh& mesh, const SceneSettings& scene, const WindowOptions& options);

}  // namespace btf::viewer
