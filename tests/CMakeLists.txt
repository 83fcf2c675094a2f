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

# The installed package works for a consumer: find_package(furrow) and link its targets.
add_test(NAME package.find_package_consumer
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/run_consumer.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(package.find_package_consumer PROPERTIES TIMEOUT 300 LABELS package)
