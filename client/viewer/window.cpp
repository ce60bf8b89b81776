#include "window.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <memory>
#include <vector>

#define GLFW_INCLUDE_NONE
#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include "camera.h"
#include "base/error.h"
#include "offscreen.h"

namespace btf::viewer {
namespace {

using Clock = std::chrono::steady_clock;
constexpr uint32_t kFramesInFlight = 2;

// glfwInit / glfwTerminate.
class GlfwSession {
public:
    GlfwSession() {
        glfwSetErrorCallback([](int code, const char* text) { std::fprintf(stderr, "btf-client view: GLFW error %d: %s\n", code, text); });
        require(glfwInit() == GLFW_TRUE, "cannot start GLFW (is there a display? under no X server, run through xvfb-run)");
    }
    ~GlfwSession() { glfwTerminate(); }
    GlfwSession(const GlfwSession&) = delete;
    GlfwSession& operator=(const GlfwSession&) = delete;
};

struct WindowDeleter {
    void operator()(GLFWwindow* w) const { glfwDestroyWindow(w); }
};

class Surface {
public:
    Surface(VkInstance instance, GLFWwindow* window) : instance_(instance) {
        vk::check(glfwCreateWindowSurface(instance, window, nullptr, &surface_), "glfwCreateWindowSurface");
    }
    ~Surface() { vkDestroySurfaceKHR(instance_, surface_, nullptr); }
    Surface(const Surface&) = delete;
    Surface& operator=(const Surface&) = delete;
    VkSurfaceKHR get() const { return surface_; }

private:
    VkInstance instance_;
    VkSurfaceKHR surface_ = VK_NULL_HANDLE;
};

using OwnedSwapchain = Owned<VkSwapchainKHR, vkDestroySwapchainKHR>;

// The swapchain with its images' views, one depth buffer and a framebuffer per image.
struct Swapchain {
    OwnedSwapchain swapchain;
    VkExtent2D extent{};
    std::vector<VkImage> images;
    std::vector<OwnedImageView> views;
    std::optional<Image> depth;
    std::vector<OwnedFramebuffer> framebuffers;
    std::vector<OwnedSemaphore> rendered;  // per image: signalled by its frame's submission, waited on by present
};

VkSurfaceFormatKHR choose_format(VkPhysicalDevice device, VkSurfaceKHR surface) {
    uint32_t count = 0;
    vk::check(vkGetPhysicalDeviceSurfaceFormatsKHR(device, surface, &count, nullptr), "vkGetPhysicalDeviceSurfaceFormatsKHR");
    std::vector<VkSurfaceFormatKHR> formats(count);
    vk::check(vkGetPhysicalDeviceSurfaceFormatsKHR(device, surface, &count, formats.data()), "vkGetPhysicalDeviceSurfaceFormatsKHR");
    // UNORM, not SRGB: the shader writes what the headless renderer's RGBA8 target gets, so that
    // screenshots and headless renders agree (a linear model is encoded in the shader).
    for (VkFormat wanted : {VK_FORMAT_B8G8R8A8_UNORM, VK_FORMAT_R8G8B8A8_UNORM})
        for (const auto& f : formats)
            if (f.format == wanted && f.colorSpace == VK_COLOR_SPACE_SRGB_NONLINEAR_KHR) return f;
    fail("the window's surface offers neither B8G8R8A8_UNORM nor R8G8B8A8_UNORM");
}

VkPresentModeKHR choose_present_mode(VkPhysicalDevice device, VkSurfaceKHR surface, bool vsync) {
    if (vsync) return VK_PRESENT_MODE_FIFO_KHR;
    uint32_t count = 0;
    vk::check(vkGetPhysicalDeviceSurfacePresentModesKHR(device, surface, &count, nullptr), "vkGetPhysicalDeviceSurfacePresentModesKHR");
    std::vector<VkPresentModeKHR> modes(count);
    vk::check(vkGetPhysicalDeviceSurfacePresentModesKHR(device, surface, &count, modes.data()),
              "vkGetPhysicalDeviceSurfacePresentModesKHR");
    for (VkPresentModeKHR wanted : {VK_PRESENT_MODE_MAILBOX_KHR, VK_PRESENT_MODE_IMMEDIATE_KHR})
        if (std::find(modes.begin(), modes.end(), wanted) != modes.end()) return wanted;
    return VK_PRESENT_MODE_FIFO_KHR;
}

OwnedSemaphore make_semaphore(VkDevice device) {
    VkSemaphoreCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO;
    VkSemaphore s = VK_NULL_HANDLE;
    vk::check(vkCreateSemaphore(device, &info, nullptr, &s), "vkCreateSemaphore");
    return OwnedSemaphore(device, s);
}

OwnedFence make_fence(VkDevice device) {
    VkFenceCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
    info.flags = VK_FENCE_CREATE_SIGNALED_BIT;
    VkFence f = VK_NULL_HANDLE;
    vk::check(vkCreateFence(device, &info, nullptr, &f), "vkCreateFence");
    return OwnedFence(device, f);
}

// What the user's input changes, shared with GLFW's callbacks through the window's user pointer.
struct InputState {
    SceneSettings* scene = nullptr;
    bool dragging_camera = false, dragging_light = false;
    double last_x = 0, last_y = 0;
    bool screenshot_requested = false;
    int mesh_requested = -1;  // index into kBuiltinMeshes
    bool resized = false;
};

void install_callbacks(GLFWwindow* window) {
    glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int button, int action, int mods) {
        auto& in = *static_cast<InputState*>(glfwGetWindowUserPointer(w));
        const bool pressed = action == GLFW_PRESS;
        if (button == GLFW_MOUSE_BUTTON_LEFT && (mods & GLFW_MOD_SHIFT) == 0) in.dragging_camera = pressed;
        if (button == GLFW_MOUSE_BUTTON_RIGHT || (button == GLFW_MOUSE_BUTTON_LEFT && (mods & GLFW_MOD_SHIFT) != 0))
            in.dragging_light = pressed;
        if (!pressed) in.dragging_camera = in.dragging_light = false;
        glfwGetCursorPos(w, &in.last_x, &in.last_y);
    });
    glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
        auto& in = *static_cast<InputState*>(glfwGetWindowUserPointer(w));
        if (in.dragging_camera) drag_orbit(in.scene->camera, x - in.last_x, y - in.last_y);
        if (in.dragging_light) drag_orbit(in.scene->light, x - in.last_x, y - in.last_y);
        in.last_x = x, in.last_y = y;
    });
    glfwSetScrollCallback(window, [](GLFWwindow* w, double, double dy) {
        auto& in = *static_cast<InputState*>(glfwGetWindowUserPointer(w));
        zoom(in.scene->camera, dy);
    });
    glfwSetFramebufferSizeCallback(window, [](GLFWwindow* w, int, int) {
        static_cast<InputState*>(glfwGetWindowUserPointer(w))->resized = true;
    });
    glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int, int action, int) {
        if (action != GLFW_PRESS && action != GLFW_REPEAT) return;
        auto& in = *static_cast<InputState*>(glfwGetWindowUserPointer(w));
        SceneSettings& s = *in.scene;
        switch (key) {
            case GLFW_KEY_ESCAPE:
            case GLFW_KEY_Q: glfwSetWindowShouldClose(w, GLFW_TRUE); break;
            case GLFW_KEY_LEFT: move_light(s.light, -1, 0); break;
            case GLFW_KEY_RIGHT: move_light(s.light, 1, 0); break;
            case GLFW_KEY_UP: move_light(s.light, 0, -1); break;
            case GLFW_KEY_DOWN: move_light(s.light, 0, 1); break;
            case GLFW_KEY_EQUAL:
            case GLFW_KEY_KP_ADD: change_exposure(s, 1); break;
            case GLFW_KEY_MINUS:
            case GLFW_KEY_KP_SUBTRACT: change_exposure(s, -1); break;
            case GLFW_KEY_T: change_tiling(s, 1); break;
            case GLFW_KEY_G: change_tiling(s, -1); break;
            case GLFW_KEY_L: s.show_light = !s.show_light; break;
            case GLFW_KEY_P:
            case GLFW_KEY_F12: in.screenshot_requested = true; break;
            case GLFW_KEY_1:
            case GLFW_KEY_2:
            case GLFW_KEY_3:
            case GLFW_KEY_4: in.mesh_requested = key - GLFW_KEY_1; break;
            default: break;
        }
    });
}

class Viewer {
public:
    Viewer(const ModelFile& model, const Mesh& mesh, const SceneSettings& scene, const WindowOptions& options)
        : options_(options), scene_(scene), ctx_(context_options(options.context)) {
        glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
        window_.reset(glfwCreateWindow(int(options.width), int(options.height), options.title.c_str(), nullptr, nullptr));
        require(window_ != nullptr, "cannot open a window (is there a display?)");
        surface_.emplace(ctx_.instance(), window_.get());
        VkBool32 present = VK_FALSE;
        vk::check(vkGetPhysicalDeviceSurfaceSupportKHR(ctx_.physical_device(), ctx_.queue_family_index(), surface_->get(), &present),
                  "vkGetPhysicalDeviceSurfaceSupportKHR");
        require(present == VK_TRUE, "device ", ctx_.device_info().name, " cannot present to this window from its queue");
        format_ = choose_format(ctx_.physical_device(), surface_->get());
        textures_.emplace(ctx_, model, options.textures, options.texture_map);
        renderer_.emplace(ctx_, *textures_, format_.format, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, options.filter, options.sampling);
        mesh_.emplace(ctx_, mesh);
        mesh_name_ = mesh.name;

        const VkDevice device = ctx_.device();
        VkCommandPoolCreateInfo pool{};
        pool.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
        pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
        pool.queueFamilyIndex = ctx_.queue_family_index();
        VkCommandPool command_pool = VK_NULL_HANDLE;
        vk::check(vkCreateCommandPool(device, &pool, nullptr, &command_pool), "vkCreateCommandPool (window)");
        pool_ = OwnedCommandPool(device, command_pool);
        VkCommandBufferAllocateInfo alloc{};
        alloc.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
        alloc.commandPool = command_pool;
        alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
        alloc.commandBufferCount = kFramesInFlight;
        vk::check(vkAllocateCommandBuffers(device, &alloc, commands_.data()), "vkAllocateCommandBuffers (window)");
        for (uint32_t f = 0; f < kFramesInFlight; ++f) {
            acquired_[f] = make_semaphore(device);
            in_flight_[f] = make_fence(device);
        }
        input_.scene = &scene_;
        glfwSetWindowUserPointer(window_.get(), &input_);
        install_callbacks(window_.get());
        create_swapchain();
    }

    ~Viewer() {
        if (ctx_.device()) vkDeviceWaitIdle(ctx_.device());  // nothing may be in use when the members go
    }

    int run() {
        const double camera_phi0 = scene_.camera.phi_deg, light_phi0 = scene_.light.phi_deg;
        uint64_t frame = 0;
        const auto started = Clock::now();
        auto fps_since = started;
        uint64_t fps_frames = 0;
        while (!glfwWindowShouldClose(window_.get()) && (!options_.frames || frame < *options_.frames)) {
            glfwPollEvents();
            if (options_.spin_camera_deg != 0) scene_.camera.phi_deg = camera_phi0 + double(frame) * options_.spin_camera_deg;
            if (options_.spin_light_deg != 0) scene_.light.phi_deg = light_phi0 + double(frame) * options_.spin_light_deg;
            if (input_.mesh_requested >= 0) switch_mesh();
            const bool last = options_.frames && frame + 1 == *options_.frames;
            std::filesystem::path shot;
            if (last && !options_.screenshot.empty()) shot = options_.screenshot;
            if (input_.screenshot_requested) {
                input_.screenshot_requested = false;
                shot = options_.screenshot_dir / cat("btf-view-", ++screenshots_, ".png");
            }
            if (!draw(frame % kFramesInFlight, shot)) continue;  // the swapchain was rebuilt: draw again
            ++frame, ++fps_frames;
            const double elapsed = std::chrono::duration<double>(Clock::now() - fps_since).count();
            if (elapsed >= 0.5) {
                fps_ = double(fps_frames) / elapsed;
                fps_since = Clock::now();
                fps_frames = 0;
                update_title();
            }
        }
        vkDeviceWaitIdle(ctx_.device());
        const double seconds = std::chrono::duration<double>(Clock::now() - started).count();
        std::printf("%llu frames in %.2f s: %.1f FPS (%ux%u, %s)\n", static_cast<unsigned long long>(frame), seconds,
                    seconds > 0 ? double(frame) / seconds : 0.0, swapchain_.extent.width, swapchain_.extent.height,
                    mesh_name_.c_str());
        if (ctx_.validation_enabled() && ctx_.validation_error_count() > 0) {
            std::fprintf(stderr, "btf-client view: %zu Vulkan validation errors\n", ctx_.validation_error_count());
            return 1;
        }
        return 0;
    }

private:
    static vk::ContextOptions context_options(vk::ContextOptions options) {
        require(glfwVulkanSupported() == GLFW_TRUE, "GLFW finds no Vulkan loader with surface support");
        uint32_t count = 0;
        const char** extensions = glfwGetRequiredInstanceExtensions(&count);
        require(extensions != nullptr, "GLFW names no Vulkan surface extensions for this window system");
        for (uint32_t i = 0; i < count; ++i) options.instance_extensions.emplace_back(extensions[i]);
        options.device_extensions.emplace_back(VK_KHR_SWAPCHAIN_EXTENSION_NAME);
        options.graphics = true;
        return options;
    }

    void update_title() {
        const auto& shape = textures_->layout().shape;
        const std::string title = cat(options_.title, " - ", mesh_name_, " - J=", shape.lobes, " K=", shape.modes, " - ",
                                      swapchain_.extent.width, "x", swapchain_.extent.height, " - exposure ",
                                      scene_.exposure, " - ", fps_text(), " FPS");
        glfwSetWindowTitle(window_.get(), title.c_str());
    }

    std::string fps_text() const {
        char text[32];
        std::snprintf(text, sizeof text, "%.1f", fps_);
        return text;
    }

    void switch_mesh() {
        const auto name = kBuiltinMeshes.at(std::size_t(input_.mesh_requested));
        input_.mesh_requested = -1;
        vkDeviceWaitIdle(ctx_.device());
        mesh_.reset();
        mesh_.emplace(ctx_, load_mesh(name));
        mesh_name_ = std::string(name);
        accumulated_ = 0;
    }

    void create_swapchain() {
        const VkDevice device = ctx_.device();
        int width = 0, height = 0;
        glfwGetFramebufferSize(window_.get(), &width, &height);
        while (width == 0 || height == 0) {  // minimised: nothing to draw into
            glfwWaitEvents();
            glfwGetFramebufferSize(window_.get(), &width, &height);
        }
        vkDeviceWaitIdle(device);
        VkSurfaceCapabilitiesKHR caps{};
        vk::check(vkGetPhysicalDeviceSurfaceCapabilitiesKHR(ctx_.physical_device(), surface_->get(), &caps),
                  "vkGetPhysicalDeviceSurfaceCapabilitiesKHR");
        VkExtent2D extent = caps.currentExtent;
        if (extent.width == UINT32_MAX) {
            extent.width = std::clamp(uint32_t(width), caps.minImageExtent.width, caps.maxImageExtent.width);
            extent.height = std::clamp(uint32_t(height), caps.minImageExtent.height, caps.maxImageExtent.height);
        }
        screenshots_supported_ = (caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_SRC_BIT) != 0;
        VkSwapchainCreateInfoKHR info{};
        info.sType = VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR;
        info.surface = surface_->get();
        info.minImageCount = caps.maxImageCount == 0 ? caps.minImageCount + 1 : std::min(caps.minImageCount + 1, caps.maxImageCount);
        info.imageFormat = format_.format;
        info.imageColorSpace = format_.colorSpace;
        info.imageExtent = extent;
        info.imageArrayLayers = 1;
        info.imageUsage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | (screenshots_supported_ ? VK_IMAGE_USAGE_TRANSFER_SRC_BIT : 0);
        info.imageSharingMode = VK_SHARING_MODE_EXCLUSIVE;
        info.preTransform = caps.currentTransform;
        info.compositeAlpha = VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR;
        info.presentMode = choose_present_mode(ctx_.physical_device(), surface_->get(), options_.vsync);
        info.clipped = VK_TRUE;
        info.oldSwapchain = swapchain_.swapchain.get();
        VkSwapchainKHR handle = VK_NULL_HANDLE;
        vk::check(vkCreateSwapchainKHR(device, &info, nullptr, &handle), "vkCreateSwapchainKHR (", extent.width, "x",
                  extent.height, ")");
        Swapchain next;
        next.swapchain = OwnedSwapchain(device, handle);
        next.extent = extent;
        uint32_t count = 0;
        vk::check(vkGetSwapchainImagesKHR(device, handle, &count, nullptr), "vkGetSwapchainImagesKHR");
        next.images.resize(count);
        vk::check(vkGetSwapchainImagesKHR(device, handle, &count, next.images.data()), "vkGetSwapchainImagesKHR");
        ImageSpec depth;
        depth.extent = extent;
        depth.format = Renderer::kDepthFormat;
        depth.usage = VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT;
        depth.aspect = VK_IMAGE_ASPECT_DEPTH_BIT;
        next.depth.emplace(ctx_, depth, "window depth buffer");
        for (VkImage image : next.images) {
            VkImageViewCreateInfo view{};
            view.sType = VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO;
            view.image = image;
            view.viewType = VK_IMAGE_VIEW_TYPE_2D;
            view.format = format_.format;
            view.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
            VkImageView v = VK_NULL_HANDLE;
            vk::check(vkCreateImageView(device, &view, nullptr, &v), "vkCreateImageView (swapchain)");
            next.views.emplace_back(device, v);
            next.framebuffers.push_back(make_framebuffer(device, renderer_->render_pass(), v, next.depth->view(), extent));
            next.rendered.push_back(make_semaphore(device));
        }
        readback_.emplace(ctx_, VkDeviceSize{extent.width} * extent.height * 4, "screenshot read-back",
                          VkBufferUsageFlags{0});
        destroy(swapchain_);  // the old one goes after the new one was made from it
        swapchain_ = std::move(next);
        input_.resized = false;
        accumulated_ = 0;
    }

    // A wait for the device that runs past the context's fence timeout is an error (VK_TIMEOUT), not a hang.
    uint64_t timeout_ns() const {
        return uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(options_.context.fence_timeout).count());
    }

    // Views and framebuffers before the swapchain whose images they show.
    static void destroy(Swapchain& s) {
        s.framebuffers.clear();
        s.views.clear();
        s.depth.reset();
        s.rendered.clear();
        s.images.clear();
        s.swapchain.reset();
    }

    // Draws and presents one frame in slot f; returns false when the swapchain had to be rebuilt first.
    bool draw(uint32_t f, const std::filesystem::path& screenshot) {
        const VkDevice device = ctx_.device();
        const VkFence fence = in_flight_[f].get();
        vk::check(vkWaitForFences(device, 1, &fence, VK_TRUE, timeout_ns()), "vkWaitForFences (frame)");
        if (input_.resized) {
            create_swapchain();
            return false;
        }
        uint32_t image = 0;
        const VkResult acquired =
            vkAcquireNextImageKHR(device, swapchain_.swapchain.get(), timeout_ns(), acquired_[f].get(), VK_NULL_HANDLE, &image);
        if (acquired == VK_ERROR_OUT_OF_DATE_KHR) {
            create_swapchain();
            return false;
        }
        if (acquired != VK_SUBOPTIMAL_KHR) vk::check(acquired, "vkAcquireNextImageKHR");
        vk::check(vkResetFences(device, 1, &fence), "vkResetFences");

        const VkCommandBuffer cmd = commands_[f];
        vk::check(vkResetCommandBuffer(cmd, 0), "vkResetCommandBuffer");
        VkCommandBufferBeginInfo begin{};
        begin.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
        begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
        vk::check(vkBeginCommandBuffer(cmd, &begin), "vkBeginCommandBuffer (frame)");
        // A progressive view averages its frames while nothing changes (window.h).
        if (scene_ != accumulated_scene_) accumulated_ = 0;
        const VkFramebuffer framebuffer = swapchain_.framebuffers[image].get();
        if (renderer_->progressive() && accumulated_ >= kProgressiveFrames) {
            renderer_->record_resolve(cmd, framebuffer, swapchain_.extent);
        } else {
            renderer_->record_scene(cmd, framebuffer, swapchain_.extent, *mesh_, scene_, {accumulated_, drawn_});
            accumulated_scene_ = scene_;
            ++accumulated_;
            ++drawn_;
        }
        const bool shoot = !screenshot.empty() && screenshots_supported_;
        if (shoot) {
            const VkImage target = swapchain_.images[image];
            transition(cmd, target, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL,
                       VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT, VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT,
                       VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_READ_BIT);
            VkBufferImageCopy region{};
            region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
            region.imageExtent = {swapchain_.extent.width, swapchain_.extent.height, 1};
            vkCmdCopyImageToBuffer(cmd, target, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, readback_->handle(), 1, &region);
            transition(cmd, target, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR,
                       VK_PIPELINE_STAGE_TRANSFER_BIT, 0, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, 0);
            vk::barrier(cmd, vk::Stage::transfer, vk::Stage::host);
        }
        vk::check(vkEndCommandBuffer(cmd), "vkEndCommandBuffer (frame)");

        const VkSemaphore wait = acquired_[f].get(), signal = swapchain_.rendered[image].get();
        const VkPipelineStageFlags wait_stage = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
        VkSubmitInfo submit{};
        submit.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
        submit.waitSemaphoreCount = 1;
        submit.pWaitSemaphores = &wait;
        submit.pWaitDstStageMask = &wait_stage;
        submit.commandBufferCount = 1;
        submit.pCommandBuffers = &cmd;
        submit.signalSemaphoreCount = 1;
        submit.pSignalSemaphores = &signal;
        vk::check(vkQueueSubmit(ctx_.queue(), 1, &submit, fence), "vkQueueSubmit (frame)");

        VkPresentInfoKHR present{};
        present.sType = VK_STRUCTURE_TYPE_PRESENT_INFO_KHR;
        present.waitSemaphoreCount = 1;
        present.pWaitSemaphores = &signal;
        present.swapchainCount = 1;
        const VkSwapchainKHR swapchain = swapchain_.swapchain.get();
        present.pSwapchains = &swapchain;
        present.pImageIndices = &image;
        const VkResult presented = vkQueuePresentKHR(ctx_.queue(), &present);
        if (presented == VK_ERROR_OUT_OF_DATE_KHR || presented == VK_SUBOPTIMAL_KHR) input_.resized = true;
        else vk::check(presented, "vkQueuePresentKHR");

        if (!screenshot.empty()) {
            if (!shoot) {
                std::fprintf(stderr, "btf-client view: this surface's images cannot be read back; no screenshot\n");
            } else {
                vk::check(vkWaitForFences(device, 1, &fence, VK_TRUE, timeout_ns()), "vkWaitForFences (screenshot)");
                save_screenshot(screenshot);
            }
        }
        return true;
    }

    void save_screenshot(const std::filesystem::path& file) const {
        const VkExtent2D e = swapchain_.extent;
        const auto bytes = readback_->download_vector<uint8_t>(std::size_t{e.width} * e.height * 4);
        RenderedImage image{e.width, e.height, std::vector<float>(bytes.size())};
        const bool bgra = format_.format == VK_FORMAT_B8G8R8A8_UNORM;
        for (std::size_t i = 0; i < bytes.size(); i += 4)
            for (std::size_t c = 0; c < 4; ++c) image.rgba[i + c] = float(bytes[i + (bgra && c < 3 ? 2 - c : c)]) / 255.0f;
        write_image(file, image);
        std::printf("screenshot %s (%ux%u)\n", file.string().c_str(), e.width, e.height);
    }

    WindowOptions options_;
    SceneSettings scene_;
    InputState input_;
    vk::Context ctx_;  // first in, last out: everything below is made from it
    std::unique_ptr<GLFWwindow, WindowDeleter> window_;
    std::optional<Surface> surface_;
    VkSurfaceFormatKHR format_{};
    std::optional<ModelTextures> textures_;
    std::optional<Renderer> renderer_;
    std::optional<GpuMesh> mesh_;
    std::string mesh_name_;
    OwnedCommandPool pool_;
    std::array<VkCommandBuffer, kFramesInFlight> commands_{};
    std::array<OwnedSemaphore, kFramesInFlight> acquired_;
    std::array<OwnedFence, kFramesInFlight> in_flight_;
    Swapchain swapchain_;
    std::optional<vk::Buffer> readback_;
    bool screenshots_supported_ = false;
    double fps_ = 0;
    uint64_t screenshots_ = 0;
    uint32_t accumulated_ = 0;        // frames in the progressive average
    uint32_t drawn_ = 0;              // frames drawn: the tap numbers' sequence (renderer.h, ProgressiveFrame)
    SceneSettings accumulated_scene_;  // the scene they show
};

}  // namespace

int run_window(const ModelFile& model, const Mesh& mesh, const SceneSettings& scene, const WindowOptions& options) {
    GlfwSession glfw;
    Viewer viewer(model, mesh, scene, options);
    return viewer.run();
}

}  // namespace btf::viewer
