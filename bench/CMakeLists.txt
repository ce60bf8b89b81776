# Benchmarks: programs that print numbers and ratios measured side by side in one run. They are not
# tests and have no thresholds.
file(GLOB bench_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp")
foreach(src IN LISTS bench_sources)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  target_link_libraries(${name} PRIVATE btf_compute btf_warnings)
endforeach()
