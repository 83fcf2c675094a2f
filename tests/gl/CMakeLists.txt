# GL tests: headless EGL on llvmpipe, small frames.
add_executable(furrow_gl_tests test_render.cpp test_stitch_gs.cpp)
target_link_libraries(furrow_gl_tests PRIVATE furrow::render furrow::ocean furrow::tracks furrow::vehicles furrow::lod furrow::preprocess GTest::gtest_main)
target_compile_definitions(furrow_gl_tests PRIVATE FURROW_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
furrow_target_warnings(furrow_gl_tests)
# Mesa's llvmpipe leaks its JIT allocations at exit (their stacks point into the unloaded
# driver): LeakSanitizer is off for the GL tests only; ASan and UBSan stay on.
gtest_discover_tests(furrow_gl_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS gl
  ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1")
