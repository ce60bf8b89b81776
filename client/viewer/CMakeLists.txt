# The viewer and headless renderer of btf-client (client/README.md, "Viewer"). btf_viewer is the
# renderer, the meshes and the window, without command-line handling, so that tests and the benchmark
# link it; it needs the model file reader (btf_model_io) and the Vulkan context (btf_vulkan), never
# the fitter (btf_compute).
find_package(glfw3 3.3 CONFIG REQUIRED)

add_library(btf_viewer STATIC gpu.cpp mesh.cpp obj_reader.cpp renderer.cpp offscreen.cpp camera.cpp window.cpp)
target_include_directories(btf_viewer PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(btf_viewer PUBLIC btf_model_io btf_vulkan btf_image btf_texture_map glm::glm
                      PRIVATE btf_warnings btf_viewer_shaders OpenImageIO::OpenImageIO glfw)

# --model-url fetches through cpp-httplib, with the flags of its Debian build (server/CMakeLists.txt).
add_library(btf_client_viewer STATIC viewer_commands.cpp model_fetch.cpp)
target_include_directories(btf_client_viewer PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/..")
target_link_libraries(btf_client_viewer PUBLIC btf_viewer btf_client_jobs PRIVATE btf_command_line btf_warnings)
