# The local commands. Each is a thin front end over the library's fit run (btf_run, and what it links:
# data, fit, report) with option parsing, progress and errors; btf-synth also links the generator.
file(GLOB cli_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/btf-*.cpp")
foreach(src IN LISTS cli_sources)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}" cli_common.cpp)
  target_link_libraries(${name} PRIVATE btf_run btf_command_line btf_base btf_warnings)
  set_property(GLOBAL APPEND PROPERTY BTF_CLI_TARGETS ${name})
endforeach()
target_link_libraries(btf-synth PRIVATE btf_synth)
target_link_libraries(btf-export PRIVATE btf_export)
target_link_libraries(btf-texture PRIVATE btf_texture btf_image)
