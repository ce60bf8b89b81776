# btf_warnings: the warning set every target of the project links (INTERFACE, no sources).
add_library(btf_warnings INTERFACE)
target_compile_options(btf_warnings INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast
                                 -Wcast-align -Woverloaded-virtual -Wconversion -Wsign-conversion
                                 -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough>)
if(BTF_WERROR)
  target_compile_options(btf_warnings INTERFACE $<$<CXX_COMPILER_ID:GNU,Clang>:-Werror>)
endif()
