# Benchmarks: programs that print numbers and ratios measured side by side in one run. They are not
# tests and have no thresholds.
file(GLOB bench_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp")
list(REMOVE_ITEM bench_sources "${CMAKE_CURRENT_SOURCE_DIR}/bench_viewer.cpp")  # below
foreach(src IN LISTS bench_sources)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  target_link_libraries(${name} PRIVATE btf_compute btf_warnings)
endforeach()

# The native rival of the SRBF objective kernel: optimised as well as the compiler can for this CPU
# (-O3 -march=native, OpenMP SIMD and threads; -ffast-math for vectorised expf, the same relaxed
# precision as GLSL's exp).
find_package(OpenMP REQUIRED COMPONENTS CXX)
add_library(btf_native_srbf STATIC native_srbf.cpp)
# Index arithmetic over SoA arrays: the test warning set (no -Wconversion), like the test code.
target_link_libraries(btf_native_srbf PUBLIC btf_compute OpenMP::OpenMP_CXX PRIVATE btf_test_warnings)
target_compile_options(btf_native_srbf PRIVATE -O3 -march=native -ffast-math)
target_link_libraries(bench_objective PRIVATE btf_native_srbf)

# The viewer's frame rates: the viewer library, not the fitter.
add_executable(bench_viewer bench_viewer.cpp)
target_link_libraries(bench_viewer PRIVATE btf_viewer btf_warnings)
