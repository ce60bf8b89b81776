# btf-server, the fitting service (server/README.md). btf_server holds everything but main(), so that
# tests could link it; only http.cpp and http_connections.cpp include httplib.h and only sqlite.cpp sqlite3.h.
# cpp-httplib's pkg-config flags carry the defines its Debian build was made with (OpenSSL, zlib,
# brotli support): they change its classes' layout, so every user of httplib.h must take them.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET GLOBAL sqlite3)
find_package(OpenSSL REQUIRED)

# proto/openapi.yaml, embedded at build time and served at GET /v1/openapi.yaml.
set(openapi_source "${PROJECT_SOURCE_DIR}/proto/openapi.yaml")
set(openapi_header "${CMAKE_CURRENT_BINARY_DIR}/generated/openapi_yaml.h")
add_custom_command(
  OUTPUT "${openapi_header}"
  COMMAND "${CMAKE_COMMAND}" -DINPUT=${openapi_source} -DOUTPUT=${openapi_header} -DNAME=openapi_yaml
          -P "${PROJECT_SOURCE_DIR}/cmake/EmbedFile.cmake"
  DEPENDS "${openapi_source}" "${PROJECT_SOURCE_DIR}/cmake/EmbedFile.cmake"
  COMMENT "Embedding proto/openapi.yaml"
  VERBATIM)

# The dashboard's files (server/web/), built into the server: its pages need nothing beside it.
file(GLOB web_assets CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/web/*")
list(SORT web_assets)
set(web_header "${CMAKE_CURRENT_BINARY_DIR}/generated/web_assets.h")
add_custom_command(
  OUTPUT "${web_header}"
  COMMAND "${CMAKE_COMMAND}" "-DINPUTS=${web_assets}" -DOUTPUT=${web_header} -P "${PROJECT_SOURCE_DIR}/cmake/EmbedWebAssets.cmake"
  DEPENDS ${web_assets} "${PROJECT_SOURCE_DIR}/cmake/EmbedWebAssets.cmake"
  COMMENT "Embedding the dashboard (server/web/)"
  VERBATIM)

add_library(btf_server STATIC api.cpp digest.cpp http.cpp http_connections.cpp job_events.cpp retention.cpp sessions.cpp sqlite.cpp state.cpp
            token.cpp web.cpp worker.cpp "${openapi_header}" "${web_header}")
target_include_directories(btf_server PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}" PRIVATE "${CMAKE_CURRENT_BINARY_DIR}/generated")
target_link_libraries(btf_server PUBLIC btf_run btf_export btf_fit_option_table nlohmann_json::nlohmann_json
                      PRIVATE btf_warnings PkgConfig::HTTPLIB PkgConfig::SQLITE3 OpenSSL::Crypto)

add_executable(btf-server btf-server.cpp)
target_link_libraries(btf-server PRIVATE btf_server btf_run btf_command_line btf_base btf_warnings Threads::Threads)
