# Every compute kernel of the project, and its variants. Each has a double-precision CPU twin in
# compute/ that the tests compare it with.

# Per-texel weighted sum of squared differences between data (fp16 or fp32) and a reconstruction,
# reduced in a workgroup tree. CPU twin: compute/texel_error.h.
btf_shader_variant(texel_sse_f32 texel_sse.comp DEFINES DATA_FP16=0)
btf_shader_variant(texel_sse_f16 texel_sse.comp DEFINES DATA_FP16=1)

btf_embed_shaders(btf_shaders)
