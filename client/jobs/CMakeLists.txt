add_library(btf_client_jobs STATIC job_commands.cpp)
target_include_directories(btf_client_jobs PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/..")
target_link_libraries(btf_client_jobs PRIVATE btf_warnings)
