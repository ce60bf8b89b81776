# Every compute kernel of the project, and its variants. Each has a double-precision CPU twin in
# compute/ that the tests compare it with. Also btf-export's HLSL, translated from the same evaluation.
find_program(SPIRV_CROSS spirv-cross REQUIRED)
file(GLOB shader_includes CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.glsl" "${CMAKE_CURRENT_SOURCE_DIR}/*.h")
set(hlsl_headers "")

# Per-texel weighted sum of squared differences between data (fp16 or fp32) and a reconstruction,
# reduced in a workgroup tree. CPU twin: compute/kernels/texel_error.h.
btf_shader_variant(texel_sse_f32 texel_sse.comp DEFINES DATA_FP16=0)
btf_shader_variant(texel_sse_f16 texel_sse.comp DEFINES DATA_FP16=1)

# One correction sub-pass of the appearance-space synthesis, in integers. CPU twin (bit for bit):
# compute/kernels/texture_correction.h.
btf_shader_variant(texture_correction texture_correction.comp)

# The SRBF objective and gradient (CPU twin: srbf_objective in compute/model/srbf_model.cpp) and the
# reconstruction (twin: srbf_predict), for every mode count K and reparameterization family; the
# objective also per data precision, in two organisations (srbf_objective: a sample chunk's work shared
# through shared memory, for GPUs; srbf_objective_lanes: per-lane accumulators, for CPU devices).
# The Gram kernel gives the amplitudes' normal equations for variable projection (twin: srbf_gram), in
# the same two organisations (srbf_gram, srbf_gram_lanes).
# Names: srbf_objective[_lanes]_k<K>_<linear|mirror>_<f32|f16>, srbf_gram[_lanes[_unrolled]]_k<K>_<family>_<f32|f16> (unrolled: J <= 32),
# srbf_reconstruct_k<K>_<linear|mirror> (compute/kernels/srbf_kernels.cpp builds them the same way).
foreach(modes RANGE 1 4)
  foreach(family linear mirror)
    if(family STREQUAL "linear")
      set(reparam 0)
    else()
      set(reparam 1)
    endif()
    btf_shader_variant(srbf_reconstruct_k${modes}_${family} srbf_reconstruct.comp DEFINES MODES=${modes} REPARAM=${reparam})
    btf_shader_variant(srbf_objective_k${modes}_${family}_f32 srbf_objective.comp
                       DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=0)
    btf_shader_variant(srbf_objective_k${modes}_${family}_f16 srbf_objective.comp
                       DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=1)
    btf_shader_variant(srbf_gram_k${modes}_${family}_f32 srbf_gram.comp DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=0)
    btf_shader_variant(srbf_gram_k${modes}_${family}_f16 srbf_gram.comp DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=1)
    btf_shader_variant(srbf_gram_lanes_k${modes}_${family}_f32 srbf_gram_lanes.comp DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=0)
    btf_shader_variant(srbf_gram_lanes_k${modes}_${family}_f16 srbf_gram_lanes.comp DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=1)
    btf_shader_variant(srbf_gram_lanes_unrolled_k${modes}_${family}_f32 srbf_gram_lanes.comp
                       DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=0 GRAM_UNROLLED=1)
    btf_shader_variant(srbf_gram_lanes_unrolled_k${modes}_${family}_f16 srbf_gram_lanes.comp
                       DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=1 GRAM_UNROLLED=1)
    btf_shader_variant(srbf_objective_lanes_k${modes}_${family}_f32 srbf_objective_lanes.comp
                       DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=0)
    btf_shader_variant(srbf_objective_lanes_k${modes}_${family}_f16 srbf_objective_lanes.comp
                       DEFINES MODES=${modes} REPARAM=${reparam} DATA_FP16=1)
    # The viewer's material shader evaluates the model with srbf_common.glsl's functions, per K and
    # family as the kernels (its own group: embedded into btf_viewer_shaders below).
    btf_shader_variant(srbf_material_k${modes}_${family} srbf_material.frag GROUP viewer DEFINES MODES=${modes} REPARAM=${reparam})
    # btf-export's HLSL (compute/export): srbf_model_entry.frag, the same evaluation, compiled by glslang
    # and translated by SPIRV-Cross (Debian's spirv-cross), embedded as generated/btf/<variant>_hlsl.h.
    set(variant "srbf_model_k${modes}_${family}")
    set(hlsl_spv "${PROJECT_BINARY_DIR}/generated/hlsl/${variant}.spv")
    set(hlsl "${PROJECT_BINARY_DIR}/generated/hlsl/${variant}.hlsl")
    set(hlsl_header "${PROJECT_BINARY_DIR}/generated/btf/${variant}_hlsl.h")
    add_custom_command(
      OUTPUT "${hlsl_header}"
      COMMAND "${CMAKE_COMMAND}" -E make_directory "${PROJECT_BINARY_DIR}/generated/hlsl"
      COMMAND Vulkan::glslangValidator -V --target-env vulkan1.1 -DMODES=${modes} -DREPARAM=${reparam} -S frag -o "${hlsl_spv}"
              "${CMAKE_CURRENT_SOURCE_DIR}/srbf_model_entry.frag"
      COMMAND "${SPIRV_CROSS}" "${hlsl_spv}" --hlsl --shader-model 50 --output "${hlsl}"
      COMMAND "${CMAKE_COMMAND}" -DINPUT=${hlsl} -DOUTPUT=${hlsl_header} -DNAME=${variant}_hlsl -P "${PROJECT_SOURCE_DIR}/cmake/EmbedFile.cmake"
      DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/srbf_model_entry.frag" ${shader_includes} "${PROJECT_SOURCE_DIR}/cmake/EmbedFile.cmake"
      COMMENT "HLSL ${variant} (glslang, SPIRV-Cross)"
      VERBATIM)
    list(APPEND hlsl_headers "${hlsl_header}")
  endforeach()
endforeach()
add_custom_target(btf_export_hlsl DEPENDS ${hlsl_headers})

btf_embed_shaders(btf_shaders)

# The viewer's shaders (client/viewer), a library of their own (GROUP viewer) so that the client links
# none of the fitter's kernels; srbf_material_k<K>_<linear|mirror> is registered in the loop above.
btf_shader_variant(viewer_mesh_vert viewer_mesh.vert GROUP viewer)
btf_shader_variant(viewer_texel_space_vert viewer_texel_space.vert GROUP viewer)
btf_shader_variant(viewer_light_frag viewer_light.frag GROUP viewer)
btf_shader_variant(viewer_resolve_frag viewer_resolve.frag GROUP viewer)
btf_embed_shaders(btf_viewer_shaders GROUP viewer)
