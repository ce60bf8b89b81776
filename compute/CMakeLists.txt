# btf_compute: the fitting library. The CLI, the server and the benchmarks all link it; none of them
# re-implements one of its steps.
file(GLOB compute_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp" "${CMAKE_CURRENT_SOURCE_DIR}/vk/*.cpp")

# btf_base: what every program shares, standard library and POSIX only: durable files
# (durable_file.h), the error type (error.h, header only) and the version (version.h, from the header
# the top-level btf_version_header target generates).
set(base_sources durable_file.cpp version.cpp)
list(TRANSFORM base_sources PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/")
list(REMOVE_ITEM compute_sources ${base_sources})
add_library(btf_base STATIC ${base_sources})
add_dependencies(btf_base btf_version_header)
target_include_directories(btf_base PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}" PRIVATE "${PROJECT_BINARY_DIR}/generated")
target_compile_features(btf_base PUBLIC cxx_std_20)
target_link_libraries(btf_base PRIVATE btf_warnings)

# btf_model_io: the model file format and the model's CPU evaluation, without Vulkan or the fitter,
# so that viewers and users' tools link it alone.
set(model_io_sources model_file.cpp model_filter.cpp srbf_model.cpp directions.cpp)
list(TRANSFORM model_io_sources PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/")
list(REMOVE_ITEM compute_sources ${model_io_sources})
add_library(btf_model_io STATIC ${model_io_sources})
target_include_directories(btf_model_io PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}/shaders")
target_compile_features(btf_model_io PUBLIC cxx_std_20)
target_compile_definitions(btf_model_io PUBLIC GLM_FORCE_XYZW_ONLY)
target_link_libraries(btf_model_io PUBLIC btf_base glm::glm Imath::Imath nlohmann_json::nlohmann_json
                      PRIVATE btf_warnings PkgConfig::XXHASH)

# btf_vulkan: the Vulkan context, buffers, compute pipelines and command submission (compute/vk/), which
# the fitter computes with and the viewer renders with. ComputePipeline::embedded needs the fitter's
# kernels: vk/embedded_pipeline.cpp stays in btf_compute.
set(vulkan_sources vk/vulkan.cpp vk/device_objects.cpp)
list(TRANSFORM vulkan_sources PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/")
list(REMOVE_ITEM compute_sources ${vulkan_sources})
add_library(btf_vulkan STATIC ${vulkan_sources} resources.cpp)
list(REMOVE_ITEM compute_sources "${CMAKE_CURRENT_SOURCE_DIR}/resources.cpp")
target_include_directories(btf_vulkan PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_compile_features(btf_vulkan PUBLIC cxx_std_20)
target_link_libraries(btf_vulkan PUBLIC Vulkan::Vulkan Threads::Threads PRIVATE btf_warnings)

# btf_fit_option_table: the fit options (flags, JSON keys, ranges, help), one table for btf-fit, the
# server and btf-client; standard library only, so that the thin client links it alone. btf_compute
# passes it on, so that btf-fit and the server have it with the library.
set(fit_option_table_sources "${CMAKE_CURRENT_SOURCE_DIR}/fit_option_table.cpp")
list(REMOVE_ITEM compute_sources ${fit_option_table_sources})
add_library(btf_fit_option_table STATIC ${fit_option_table_sources})
target_include_directories(btf_fit_option_table PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}/shaders")
target_compile_features(btf_fit_option_table PUBLIC cxx_std_20)
target_link_libraries(btf_fit_option_table PRIVATE btf_warnings)

add_library(btf_compute STATIC ${compute_sources})
target_include_directories(btf_compute PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}/shaders")
target_compile_features(btf_compute PUBLIC cxx_std_20)
target_compile_definitions(btf_compute PUBLIC GLM_FORCE_XYZW_ONLY)
target_link_libraries(btf_compute
  PUBLIC btf_model_io btf_vulkan btf_fit_option_table Vulkan::Vulkan glm::glm Imath::Imath nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE btf_warnings btf_shaders Eigen3::Eigen OpenImageIO::OpenImageIO PkgConfig::LIBZIP PkgConfig::XXHASH)
