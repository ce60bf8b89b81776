# btf_compute: the fitting library. The CLI, the server and the benchmarks all link it; none of them
# re-implements one of its steps.
file(GLOB compute_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp" "${CMAKE_CURRENT_SOURCE_DIR}/vk/*.cpp")
add_library(btf_compute STATIC ${compute_sources})
target_include_directories(btf_compute PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}/shaders")
target_compile_features(btf_compute PUBLIC cxx_std_20)
target_compile_definitions(btf_compute PUBLIC GLM_FORCE_XYZW_ONLY)
target_link_libraries(btf_compute
  PUBLIC Vulkan::Vulkan glm::glm Imath::Imath nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE btf_warnings btf_shaders OpenImageIO::OpenImageIO PkgConfig::LIBZIP PkgConfig::XXHASH)
