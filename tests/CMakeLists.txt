find_package(GTest REQUIRED)
include(GoogleTest)
add_subdirectory(unit)
add_subdirectory(gl)
if(FURROW_BUILD_BENCH)
  add_subdirectory(bench)
endif()
# Always: the fuzz entry points' regression runners build with any compiler; the libFuzzer
# targets themselves only with FURROW_FUZZ=ON.
add_subdirectory(fuzz)
