# The local commands. Each is a thin front end over btf_compute: option parsing, progress, errors.
file(GLOB cli_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/btf-*.cpp")
foreach(src IN LISTS cli_sources)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}" cli_common.cpp)
  target_link_libraries(${name} PRIVATE btf_compute btf_base btf_warnings OpenImageIO::OpenImageIO)
  set_property(GLOBAL APPEND PROPERTY BTF_CLI_TARGETS ${name})
endforeach()
