# Concatenates files into one, each under a line naming it, for shader text that leaves the project
# whole (btf-export's standalone GLSL: the shared shader sources after each other, no #include):
#   cmake -DINPUTS=<a|b|c> -DOUTPUT=<file> -P ConcatFiles.cmake
string(REPLACE "|" ";" inputs "${INPUTS}")
set(text "")
foreach(input IN LISTS inputs)
  get_filename_component(name "${input}" NAME)
  file(READ "${input}" body)
  string(APPEND text "// ---- ${name} ----\n${body}\n")
endforeach()
file(WRITE "${OUTPUT}" "${text}")
