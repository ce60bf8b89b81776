# btf-client's job commands (job_commands.h). Thin: the fit option table, cpp-httplib's client (only
# http_client.cpp includes httplib.h, with the pkg-config flags of Debian's build: server/CMakeLists.txt
# defines PkgConfig::HTTPLIB), btf_base (durable files), nlohmann-json, libzip to pack a dataset folder, OpenSSL for SHA-256.
# None of the fitter, no Vulkan.
find_package(OpenSSL REQUIRED)
add_library(btf_client_jobs STATIC job_commands.cpp client_config.cpp dataset_archive.cpp event_stream.cpp file_digest.cpp
            http_client.cpp progress_line.cpp)
target_include_directories(btf_client_jobs PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/..")
target_link_libraries(btf_client_jobs PRIVATE btf_base btf_command_line btf_fit_option_table nlohmann_json::nlohmann_json PkgConfig::HTTPLIB PkgConfig::LIBZIP
                      OpenSSL::Crypto btf_warnings)
