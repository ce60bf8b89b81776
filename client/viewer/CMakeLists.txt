add_library(btf_client_viewer STATIC viewer_commands.cpp)
target_include_directories(btf_client_viewer PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/..")
target_link_libraries(btf_client_viewer PRIVATE btf_warnings)
