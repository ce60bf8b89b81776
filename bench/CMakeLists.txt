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

# The reference solvers of the per-texel fit (DESIGN.md section 4): Ceres' L-BFGS over a tile and
# its Levenberg-Marquardt per texel, against the fitter's batched L-BFGS.
find_package(Ceres CONFIG REQUIRED)
target_link_libraries(bench_solvers PRIVATE Ceres::ceres)

# The viewer's frame rates: the viewer library, not the fitter.
add_executable(bench_viewer bench_viewer.cpp)
target_link_libraries(bench_viewer PRIVATE btf_viewer btf_command_line btf_warnings)

# btf-bench: the benchmark matrix driver (run time against error, the factorisation baselines at equal
# size, scaling, stress; bench/matrices/*.json) and its report (plot_results.py: plots and RESULTS.md).
# Its helpers are not named bench_*.cpp, so the glob above leaves them alone; the baselines use
# Eigen's SVD (index arithmetic: the test warning set, like the native rival).
add_library(btf_bench_support STATIC baselines.cpp datasets.cpp)
target_include_directories(btf_bench_support PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(btf_bench_support PUBLIC btf_compute PRIVATE Eigen3::Eigen btf_test_warnings)
target_compile_options(btf_bench_support PRIVATE -O3)
execute_process(COMMAND git -C "${PROJECT_SOURCE_DIR}" rev-parse --short=12 HEAD OUTPUT_VARIABLE btf_bench_commit
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT btf_bench_commit)
  set(btf_bench_commit "unknown")
endif()
add_executable(btf-bench btf-bench.cpp)
target_link_libraries(btf-bench PRIVATE btf_bench_support btf_compute OpenMP::OpenMP_CXX btf_warnings)
target_compile_definitions(btf-bench PRIVATE
  BTF_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BTF_BENCH_CONFIGURED_COMMIT="${btf_bench_commit}"
  BTF_BENCH_MATRIX_DIR="${CMAKE_CURRENT_SOURCE_DIR}/matrices"
  BTF_BENCH_PLOT_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/plot_results.py"
  BTF_SHARED_DATA_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/data"
  BTF_SHARED_TOOLS_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/tools")
