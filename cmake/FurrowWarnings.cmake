# furrow_target_warnings(<target>): the project's warning set, as errors unless FURROW_WERROR=OFF.
function(furrow_target_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
    -Woverloaded-virtual -Wconversion -Wsign-conversion -Wnull-dereference -Wdouble-promotion
    -Wformat=2 -Wimplicit-fallthrough)
  if(CMAKE_UNITY_BUILD AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # A batch includes its sources, so g++ takes a source's own anonymous-namespace types in its
    # classes for a header's (a false -Wsubobject-linkage).
    target_compile_options(${target} PRIVATE -Wno-subobject-linkage)
  endif()
  if(FURROW_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
