# Warning sets every target links (INTERFACE targets, no sources):
#   btf_warnings       the library and the programs: everything below plus the conversion warnings
#   btf_test_warnings  tests: the same without -Wconversion and friends, which in test code (literal
#                      arithmetic on sizes and expected values) flag noise rather than bugs
add_library(btf_test_warnings INTERFACE)
target_compile_options(btf_test_warnings INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align
                                 -Woverloaded-virtual -Wformat=2 -Wimplicit-fallthrough -Wno-format-truncation>)
add_library(btf_warnings INTERFACE)
target_link_libraries(btf_warnings INTERFACE btf_test_warnings)
target_compile_options(btf_warnings INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wold-style-cast -Wconversion -Wsign-conversion -Wdouble-promotion -Wformat-truncation>)
if(BTF_WERROR)
  target_compile_options(btf_test_warnings INTERFACE $<$<CXX_COMPILER_ID:GNU,Clang>:-Werror>)
endif()
