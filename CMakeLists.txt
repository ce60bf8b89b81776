cmake_minimum_required(VERSION 3.25)
project(btf VERSION 0.1.0 DESCRIPTION "BTF fitting service: multivariate SRBF models fitted in Vulkan compute"
        LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(BTF_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
set(BTF_SANITIZE "" CACHE STRING "Sanitizers to build with: address, undefined, address,undefined or thread")
option(BTF_BUILD_TESTS "Build the test suite" ON)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(Warnings)
include(Sanitizers)
include(Shaders)

# Every dependency is a Debian 12 package (scripts/install-deps.sh installs them).
find_package(Vulkan 1.3 REQUIRED COMPONENTS glslangValidator)
find_package(OpenImageIO CONFIG REQUIRED)
# Debian 12's OpenImageIO config names /usr/include/opencv4 even where OpenCV is not installed (OIIO
# uses none of its headers here); drop include folders that do not exist rather than pull in OpenCV.
get_target_property(oiio_includes OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
list(FILTER oiio_includes EXCLUDE REGEX "opencv")
set_target_properties(OpenImageIO::OpenImageIO PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${oiio_includes}")
find_package(Imath CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)

find_package(glm CONFIG REQUIRED)
find_package(Eigen3 3.3 CONFIG REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)

# The version and commit every program prints (--version) and every model, report and /health records
# (compute/base/version.h, in btf_base): the header rewritten at every build when the commit changed.
set(btf_version_file "${PROJECT_BINARY_DIR}/generated/btf_version.h")
add_custom_target(btf_version_header
  COMMAND "${CMAKE_COMMAND}" -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${btf_version_file} -DVERSION=${PROJECT_VERSION}
          -P "${PROJECT_SOURCE_DIR}/cmake/Version.cmake"
  BYPRODUCTS "${btf_version_file}" VERBATIM)

add_subdirectory(shaders)
add_subdirectory(compute)
add_subdirectory(cli)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(bench)

if(BTF_BUILD_TESTS)
  enable_testing()
  find_package(GTest CONFIG REQUIRED)
  add_subdirectory(tests)
endif()
