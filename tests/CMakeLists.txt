# One gtest executable per *_test.cpp. Files named *_slow_test.cpp get the ctest label "slow", the
# others "fast" (ctest -L fast for the quick loop). Tests that need the shared real data find it
# through BTF_SHARED_DATA (default: ../shared/data beside the checkout) and skip, saying so, without it.
include(GoogleTest)
# Ceres: numeric and automatic differentiation to check the analytic gradients.
find_package(Ceres CONFIG REQUIRED)
set(BTF_SHARED_DATA_DEFAULT "${PROJECT_SOURCE_DIR}/../shared/data")
set(BTF_SHARED_TOOLS_DEFAULT "${PROJECT_SOURCE_DIR}/../shared/tools")

add_library(btf_test_support STATIC test_support.cpp ubo2014_writer.cpp)
target_link_libraries(btf_test_support PUBLIC btf_compute GTest::gtest OpenImageIO::OpenImageIO Ceres::ceres PkgConfig::XXHASH PRIVATE btf_test_warnings PkgConfig::LIBZIP Imath::Imath)
target_compile_definitions(btf_test_support PRIVATE
  BTF_SHARED_DATA_DEFAULT="${BTF_SHARED_DATA_DEFAULT}"
  BTF_SHARED_TOOLS_DEFAULT="${BTF_SHARED_TOOLS_DEFAULT}"
  BTF_CLI_DIR="${PROJECT_BINARY_DIR}/cli")
get_property(btf_cli_targets GLOBAL PROPERTY BTF_CLI_TARGETS)

file(GLOB test_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp")

# The end-to-end tests of the server and the client start the real btf-server and talk HTTP to it with
# cpp-httplib's client (with the flags of its Debian build: server/CMakeLists.txt).
find_package(OpenSSL REQUIRED)
add_library(btf_server_test_support STATIC server_process.cpp)
target_link_libraries(btf_server_test_support PUBLIC GTest::gtest nlohmann_json::nlohmann_json PkgConfig::HTTPLIB
                      PRIVATE btf_test_warnings OpenSSL::Crypto)
target_compile_definitions(btf_server_test_support PUBLIC BTF_SERVER_BINARY="$<TARGET_FILE:btf-server>")
add_dependencies(btf_server_test_support btf-server)
foreach(src IN LISTS test_sources)
  get_filename_component(name "${src}" NAME_WE)
  add_executable(${name} "${src}")
  target_link_libraries(${name} PRIVATE btf_test_support btf_compute btf_test_warnings GTest::gtest_main)
  if(btf_cli_targets)
    add_dependencies(${name} ${btf_cli_targets})  # tests run the commands as a user would
  endif()
  # COST: see the end of this file. The slow executables' tests take 30-100 s each; the kernels'
  # tests compile a pipeline per shape in the driver, minutes in all on a fresh machine.
  if(name MATCHES "_slow_test$")
    set(label slow)
    set(cost 60)
  else()
    set(label fast)
    set(cost 0)
  endif()
  if(name STREQUAL "srbf_kernels_test")
    set(cost 40)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${label} TIMEOUT 900 COST ${cost}
                       ENVIRONMENT "BTF_VALIDATION=1")
endforeach()

if(TARGET server_test)
  target_link_libraries(server_test PRIVATE btf_server_test_support PkgConfig::SQLITE3)
endif()
if(TARGET dashboard_test)
  target_link_libraries(dashboard_test PRIVATE btf_server_test_support)
endif()
# Schemathesis (from PyPI, in a virtual environment made once in the build folder) against
# proto/openapi.yaml and the running server; skipped (77) where PyPI cannot be reached.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME ServerApi.Schemathesis
         COMMAND "${Python3_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/schemathesis_check.py" --server "$<TARGET_FILE:btf-server>"
                 --synth "$<TARGET_FILE:btf-synth>" --schema "${PROJECT_SOURCE_DIR}/proto/openapi.yaml"
                 --venv "${CMAKE_BINARY_DIR}/schemathesis-venv")
set_tests_properties(ServerApi.Schemathesis PROPERTIES LABELS slow TIMEOUT 900 SKIP_RETURN_CODE 77)
# The dashboard in a real browser: headless Chromium through Selenium (Debian's chromium,
# chromium-driver, python3-selenium) against the real server; screenshots of each step in the build
# folder. Skipped (77) where Chromium or its driver is not installed. Debian's own interpreter, whose
# packages (python3-selenium, -numpy, -pil) it uses, wherever another python3 comes first on PATH.
find_program(BTF_SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT BTF_SYSTEM_PYTHON3)
  set(BTF_SYSTEM_PYTHON3 "${Python3_EXECUTABLE}")
endif()
add_test(NAME Dashboard.InAHeadlessBrowser
         COMMAND "${BTF_SYSTEM_PYTHON3}" "${CMAKE_CURRENT_SOURCE_DIR}/dashboard_check.py" --server "$<TARGET_FILE:btf-server>"
                 --client "$<TARGET_FILE:btf-client>" --synth "${PROJECT_BINARY_DIR}/cli/btf-synth"
                 --texture "${PROJECT_BINARY_DIR}/cli/btf-texture" --screenshots "${CMAKE_BINARY_DIR}/dashboard-screenshots")
set_tests_properties(Dashboard.InAHeadlessBrowser PROPERTIES LABELS fast TIMEOUT 900 SKIP_RETURN_CODE 77)

# The Python package (python/): installed with pip into a virtual environment made once in the build
# folder (pinned numpy, xxhash, pytest, Mitsuba 3 from PyPI; skipped, 77, where PyPI cannot be reached),
# its tests run against the C++ reader's twin values (btf_test_model_eval), a real btf-server and the
# viewer's renders (btf-client).
add_executable(btf_test_model_eval tools/model_eval.cpp)
target_link_libraries(btf_test_model_eval PRIVATE btf_model_io btf_test_warnings)
add_test(NAME PythonPackage.Tests
         COMMAND "${Python3_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/python_package_check.py" --package "${PROJECT_SOURCE_DIR}/python"
                 --venv "${CMAKE_BINARY_DIR}/python-venv" --cli-dir "${PROJECT_BINARY_DIR}/cli" --server "$<TARGET_FILE:btf-server>"
                 --model-eval "$<TARGET_FILE:btf_test_model_eval>" --client "$<TARGET_FILE:btf-client>")
set_tests_properties(PythonPackage.Tests PROPERTIES LABELS slow TIMEOUT 900 SKIP_RETURN_CODE 77)

# The UBO2014 .btf reader against an independent one, btf-extractor (PyPI, pinned, built in a virtual
# environment made once in the build folder; skipped, 77, where PyPI cannot be reached), on files that
# tests/ubo2014_writer.h writes in the real layout.
add_executable(btf_test_ubo2014_files tools/ubo2014_files.cpp)
target_link_libraries(btf_test_ubo2014_files PRIVATE btf_test_support btf_test_warnings)
target_include_directories(btf_test_ubo2014_files PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
add_test(NAME Ubo2014.CrossCheckWithBtfExtractor
         COMMAND "${Python3_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/ubo2014_crosscheck.py"
                 --files-tool "$<TARGET_FILE:btf_test_ubo2014_files>" --venv "${CMAKE_BINARY_DIR}/btf-extractor-venv"
                 --work "${CMAKE_BINARY_DIR}/ubo2014-crosscheck")
set_tests_properties(Ubo2014.CrossCheckWithBtfExtractor PROPERTIES LABELS fast TIMEOUT 900 SKIP_RETURN_CODE 77)

# The GPU check (bench/gpu-check.sh) in its quick mode on this machine's device, so that it is known to
# run end to end before a GPU is at hand.
add_test(NAME GpuCheck.QuickModeRunsEveryStep
         COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/gpu_check_test.sh" "${PROJECT_SOURCE_DIR}/bench/gpu-check.sh" "${PROJECT_BINARY_DIR}"
                 "${CMAKE_BINARY_DIR}/gpu-check-quick.md")
set_tests_properties(GpuCheck.QuickModeRunsEveryStep PROPERTIES LABELS slow TIMEOUT 900)

if(TARGET job_events_test)
  target_link_libraries(job_events_test PRIVATE btf_server)
endif()
if(TARGET server_connections_test)
  target_link_libraries(server_connections_test PRIVATE btf_server_test_support)
endif()
if(TARGET server_load_slow_test)
  target_link_libraries(server_load_slow_test PRIVATE btf_server_test_support)
endif()
# The shipped reverse-proxy configuration (docker/nginx.conf) in front of the real server.
if(TARGET proxy_slow_test)
  target_link_libraries(proxy_slow_test PRIVATE btf_server_test_support)
  target_compile_definitions(proxy_slow_test PRIVATE BTF_NGINX_CONF="${PROJECT_SOURCE_DIR}/docker/nginx.conf")
endif()

# btf-client's end-to-end tests run the client binary against the real server; they also check the fit
# option table against the server's parser (btf_server) and proto/openapi.yaml, and the client's
# event-stream parser (btf_client_jobs).
if(TARGET client_test)
  target_link_libraries(client_test PRIVATE btf_server_test_support btf_server btf_client_jobs)
  target_compile_definitions(client_test PRIVATE BTF_CLIENT_BINARY="$<TARGET_FILE:btf-client>"
                             BTF_OPENAPI_FILE="${PROJECT_SOURCE_DIR}/proto/openapi.yaml")
  add_dependencies(client_test btf-client)
endif()

# Cluster scale (docs/CLUSTER.md). Slurm.ShardedFit starts a real single-node Slurm cluster in a temporary
# folder (tests/slurm/cluster.py) and checks that a 4-way sharded fit through scripts/btf-slurm-fit equals
# btf-fit's byte for byte, also after a shard is killed mid-run; skipped (77) without slurm-wlm and munge,
# without root, or without btf-shard. Kubernetes.Manifests parses what scripts/btf-k8s-manifests writes.
add_test(NAME Slurm.ShardedFit
         COMMAND "${Python3_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/slurm/sharded_fit_test.py"
                 --cli-dir "${PROJECT_BINARY_DIR}/cli")
set_tests_properties(Slurm.ShardedFit PROPERTIES LABELS slow TIMEOUT 600 SKIP_RETURN_CODE 77)
# The library layering of docs/ARCHITECTURE.md, on the sources' includes.
add_test(NAME Architecture.IncludesFollowTheLayering COMMAND "${Python3_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/layering_check.py" "${PROJECT_SOURCE_DIR}")
set_tests_properties(Architecture.IncludesFollowTheLayering PROPERTIES LABELS fast TIMEOUT 60)
add_test(NAME Kubernetes.Manifests COMMAND "${Python3_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/k8s/manifests_test.py")
set_tests_properties(Kubernetes.Manifests PROPERTIES LABELS fast TIMEOUT 60 SKIP_RETURN_CODE 77)

# The viewer's tests link its library (client/viewer) beside the fitting library they compare it
# with, and run btf-client as a user would (viewer_window_test under Xvfb).
foreach(viewer_test viewer_render_test viewer_window_test viewer_mesh_test viewer_fetch_test)
  if(TARGET ${viewer_test})
    target_link_libraries(${viewer_test} PRIVATE btf_viewer)
    target_compile_definitions(${viewer_test} PRIVATE BTF_CLIENT_BINARY="$<TARGET_FILE:btf-client>")
    add_dependencies(${viewer_test} btf-client)
  endif()
endforeach()
# The export's test runs the standalone shader it writes in a compute harness over the viewer's textures.
if(TARGET model_export_test)
  target_link_libraries(model_export_test PRIVATE btf_viewer)
  target_compile_definitions(model_export_test PRIVATE BTF_GLSLANG="$<TARGET_FILE:Vulkan::glslangValidator>")
endif()
if(TARGET viewer_fetch_test)
  target_link_libraries(viewer_fetch_test PRIVATE btf_client_viewer PkgConfig::HTTPLIB)
endif()

# The benchmark driver's smoke test runs btf-bench (bench/) on its smoke matrix and checks the baselines'
# arithmetic (btf_bench_support).
if(TARGET bench_smoke_test AND TARGET btf-bench)
  target_link_libraries(bench_smoke_test PRIVATE btf_bench_support)
  target_compile_definitions(bench_smoke_test PRIVATE BTF_BENCH_BINARY="$<TARGET_FILE:btf-bench>")
  add_dependencies(bench_smoke_test btf-bench)
endif()

# The dataset readers and the HTTP request handling under libFuzzer (tests/fuzz/run.sh: built with
# clang and ASan beside this build, each target a fixed, seeded number of inputs over its seed corpus:
# the same on every machine); skipped, saying so, where clang's libFuzzer is absent.
add_test(NAME Fuzz.DatasetReadersAndHttpRequests
         COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run.sh" "${PROJECT_SOURCE_DIR}" "${CMAKE_CURRENT_BINARY_DIR}/fuzz")
set_tests_properties(Fuzz.DatasetReadersAndHttpRequests PROPERTIES LABELS slow SKIP_RETURN_CODE 77 TIMEOUT 900)

# ctest -j starts the costliest tests first. Without a record of earlier runs (a fresh clone, as in
# CI) it goes by COST, here the seconds each took on a 2-core machine (2026-12-18); otherwise the
# longest ones, defined last, started last and ran alone while the other slot stood idle (the fuzz
# run, 224 s, ended 3 minutes after every other test). A build folder's later runs use its record.
foreach(cost_test IN ITEMS Fuzz.DatasetReadersAndHttpRequests:224 GpuCheck.QuickModeRunsEveryStep:150 Slurm.ShardedFit:75
                           ServerApi.Schemathesis:65 PythonPackage.Tests:49 Dashboard.InAHeadlessBrowser:40
                           Ubo2014.CrossCheckWithBtfExtractor:35)
  string(REPLACE ":" ";" cost_pair "${cost_test}")
  list(GET cost_pair 0 test_name)
  list(GET cost_pair 1 test_cost)
  if(TEST ${test_name})
    set_tests_properties(${test_name} PROPERTIES COST ${test_cost})
  endif()
endforeach()
