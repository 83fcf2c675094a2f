# furrow_target_warnings(<target>): the project's warning set, as errors unless FURROW_WERROR=OFF.
function(furrow_target_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
    -Woverloaded-virtual -Wconversion -Wsign-conversion -Wnull-dereference -Wdouble-promotion
    -Wformat=2 -Wimplicit-fallthrough)
  if(FURROW_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
