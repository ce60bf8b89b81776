# The fitting library, one folder per link unit (docs/ARCHITECTURE.md has the map). Every library's
# headers are included by folder ("fit/fitter.h", "model/model_file.h") from this folder, and a
# library includes only its own folder and the folders of the libraries it links: the arrows point
# down this file.
function(btf_library name folder)
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp")
  add_library(${name} STATIC ${sources})
  target_include_directories(${name} PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
  target_compile_features(${name} PUBLIC cxx_std_20)
  target_link_libraries(${name} PRIVATE btf_warnings)
endfunction()

# base/: what every program shares, standard library and POSIX only: the error type (error.h),
# durable files, parsing numbers, job states, one parallel loop, the process's resources, and the
# version (from the header the top-level btf_version_header target generates).
btf_library(btf_base base)
add_dependencies(btf_base btf_version_header)
target_include_directories(btf_base PRIVATE "${PROJECT_BINARY_DIR}/generated")

# model/: the model file format, directions and the SRBF model's CPU evaluation in double (the
# shaders' twin), the viewer's filtering twin; no Vulkan, no fitter, so that viewers and users' tools
# link it alone.
btf_library(btf_model_io model)
target_include_directories(btf_model_io PUBLIC "${PROJECT_SOURCE_DIR}/shaders")  # srbf_layout.h
target_compile_definitions(btf_model_io PUBLIC GLM_FORCE_XYZW_ONLY)
target_link_libraries(btf_model_io PUBLIC btf_base glm::glm Imath::Imath nlohmann_json::nlohmann_json PRIVATE PkgConfig::XXHASH)

# vk/: the Vulkan context, buffers, compute pipelines and command submission, which the fitter
# computes with and the viewer renders with. ComputePipeline::embedded is the kernels' (kernels/).
btf_library(btf_vulkan vk)
target_link_libraries(btf_vulkan PUBLIC btf_base Vulkan::Vulkan Threads::Threads)

# options/: the fit options (flags, JSON keys, ranges, help), one table for btf-fit, the server and
# btf-client; standard library and base/ only, so that the thin client links it alone.
btf_library(btf_fit_option_table options)
target_include_directories(btf_fit_option_table PUBLIC "${PROJECT_SOURCE_DIR}/shaders")  # srbf_layout.h's limits
target_link_libraries(btf_fit_option_table PRIVATE btf_base)

# command_line/: every program's command line (CLI11 behind one header): one way to take options, one
# layout of --help, one wording of refusals and exit statuses (run_main), the fit options' flags.
# No fitter, no Vulkan, no images, so that the thin client links it.
find_package(CLI11 REQUIRED)
btf_library(btf_command_line command_line)
target_link_libraries(btf_command_line PUBLIC btf_base nlohmann_json::nlohmann_json PRIVATE btf_fit_option_table CLI11::CLI11)

# image/: float images and their files through OpenImageIO (reading with the size and format checks
# every reader needs, writing durably): the datasets' and the reports' images and the viewer's renders.
btf_library(btf_image image)
target_link_libraries(btf_image PUBLIC btf_base PRIVATE OpenImageIO::OpenImageIO)

# export/: a model as files other tools read (btf-export): OpenEXR layers with their mip levels, a JSON
# description, the standalone GLSL, which is the viewer's own shader text (shaders/srbf_layout.h,
# srbf_common.glsl, srbf_material_eval.glsl, srbf_point_light.glsl, srgb_encode.glsl, srbf_texture_map.glsl) concatenated
# here at build time and embedded, and HLSL translated from the same text.
set(standalone_sources "${PROJECT_SOURCE_DIR}/shaders/srbf_layout.h" "${PROJECT_SOURCE_DIR}/shaders/srbf_common.glsl"
                       "${PROJECT_SOURCE_DIR}/shaders/srbf_material_eval.glsl" "${PROJECT_SOURCE_DIR}/shaders/srbf_point_light.glsl"
                       "${PROJECT_SOURCE_DIR}/shaders/srgb_encode.glsl" "${PROJECT_SOURCE_DIR}/shaders/srbf_texture_map.glsl")
string(REPLACE ";" "|" standalone_inputs "${standalone_sources}")  # one argument through add_custom_command
set(standalone_glsl "${PROJECT_BINARY_DIR}/generated/srbf_model_standalone.glsl")
set(standalone_header "${PROJECT_BINARY_DIR}/generated/btf/srbf_model_standalone_glsl.h")
add_custom_command(
  OUTPUT "${standalone_glsl}" "${standalone_header}"
  COMMAND "${CMAKE_COMMAND}" "-DINPUTS=${standalone_inputs}" -DOUTPUT=${standalone_glsl} -P "${PROJECT_SOURCE_DIR}/cmake/ConcatFiles.cmake"
  COMMAND "${CMAKE_COMMAND}" -DINPUT=${standalone_glsl} -DOUTPUT=${standalone_header} -DNAME=srbf_model_standalone_glsl
          -P "${PROJECT_SOURCE_DIR}/cmake/EmbedFile.cmake"
  DEPENDS ${standalone_sources} "${PROJECT_SOURCE_DIR}/cmake/ConcatFiles.cmake" "${PROJECT_SOURCE_DIR}/cmake/EmbedFile.cmake"
  COMMENT "Standalone GLSL for btf-export"
  VERBATIM)
btf_library(btf_export export)
target_sources(btf_export PRIVATE "${standalone_header}")
add_dependencies(btf_export btf_export_hlsl)  # shaders/CMakeLists.txt: the HLSL translations
target_include_directories(btf_export PRIVATE "${PROJECT_BINARY_DIR}/generated" "${PROJECT_SOURCE_DIR}/shaders")
target_link_libraries(btf_export PUBLIC btf_model_io btf_texture_map PRIVATE OpenImageIO::OpenImageIO PkgConfig::LIBZIP Imath::Imath)

# data/: datasets (Bonn folders and zips, manifests, UBO2014 .btf files: Eigen multiplies their
# factors), the Lanczos-3 pyramid, level stores, the scene's weights.
btf_library(btf_data data)
target_link_libraries(btf_data PUBLIC btf_model_io btf_image PRIVATE OpenImageIO::OpenImageIO PkgConfig::LIBZIP PkgConfig::XXHASH Imath::Imath Eigen3::Eigen)

# kernels/: the compute shaders as the fitter calls them (the SRBF objective, texel_sse) and the
# embedded SPIR-V behind ComputePipeline::embedded.
btf_library(btf_kernels kernels)
target_link_libraries(btf_kernels PUBLIC btf_model_io btf_vulkan PRIVATE btf_shaders Imath::Imath)

# fit/: the fitter: EM start, batched L-BFGS, objectives, checkpoints, sample subsets, the settings.
btf_library(btf_fit fit)
target_link_libraries(btf_fit PUBLIC btf_data btf_kernels btf_fit_option_table PRIVATE Eigen3::Eigen PkgConfig::XXHASH)

# report/: the fit's report and the rendered error (what the viewer shows).
btf_library(btf_report report)
target_link_libraries(btf_report PUBLIC btf_fit PRIVATE OpenImageIO::OpenImageIO)

# run/: the one fit run that btf-fit, the server's worker, btf-shard and btf-bench call.
btf_library(btf_run run)
target_link_libraries(btf_run PUBLIC btf_report)

# synth/: the synthetic BTF generator (btf-synth, benchmarks, tests); nothing else links it.
btf_library(btf_synth synth)
target_link_libraries(btf_synth PUBLIC btf_data PRIVATE OpenImageIO::OpenImageIO)

# texture_map/: the index map a synthesized surface is, its file (OpenEXR by OpenImageIO) and the
# lookup through it that renderers make; apart from the synthesis so that the viewer links it alone.
btf_library(btf_texture_map texture_map)
target_link_libraries(btf_texture_map PUBLIC btf_model_io PRIVATE OpenImageIO::OpenImageIO)

# texture/: surfaces larger than the sample, appearance-space synthesis over a model (btf-texture);
# PCA by Eigen, the k-coherence search by nanoflann's k-d tree, the correction passes by the kernels'
# texture correction (on the CPU or in Vulkan).
find_package(nanoflann REQUIRED)
btf_library(btf_texture texture)
target_link_libraries(btf_texture PUBLIC btf_model_io btf_data btf_texture_map btf_kernels PRIVATE Eigen3::Eigen nanoflann::nanoflann)

# btf_compute: every library above, for the tests and the benchmarks.
add_library(btf_compute INTERFACE)
target_link_libraries(btf_compute INTERFACE btf_run btf_synth btf_command_line btf_export btf_texture)
