cmake_minimum_required(VERSION 3.25)
project(furrow VERSION 0.1.0 LANGUAGES CXX)

# furrow: very large deformable terrains. See ../shared/docs/ARCHITECTURE.md for the layout:
# terrain-db <- streaming <- lod <- src modules <- tools. Dependencies point one way only.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(FURROW_BUILD_TESTS "Build the unit tests" ON)
option(FURROW_BUILD_BENCH "Build the Google Benchmark targets" ON)
option(FURROW_FUZZ "Build libFuzzer targets (requires clang)" OFF)
option(FURROW_WERROR "Treat warnings as errors" ON)
# Each target's sources compiled in batches of 8 (one translation unit each): a header such as
# CLI11 (its validators are objects every including unit compiles again: 100 KB of code, 7 s of
# g++ -O2) or gtest is then parsed and compiled once a batch, not once a file. Six of the
# program's command files took 90 s alone and 32 s as one unit. Names at file scope must
# therefore be unique within a target (or the file marked SKIP_UNITY_BUILD_INCLUSION).
option(FURROW_UNITY_BUILD "Compile each target's sources in batches (faster cold builds)" ON)
set(CMAKE_UNITY_BUILD ${FURROW_UNITY_BUILD})  # this option decides, whatever CMAKE_UNITY_BUILD says
set(CMAKE_UNITY_BUILD_BATCH_SIZE 8)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

include(GNUInstallDirs)
include(cmake/FurrowWarnings.cmake)
include(cmake/FurrowModule.cmake)

find_package(SQLite3 REQUIRED)
find_package(PostgreSQL REQUIRED)  # libpq: worlds that many hosts share
find_package(zstd CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(terrain-db)
add_subdirectory(streaming)
add_subdirectory(lod)
add_subdirectory(src)
add_subdirectory(tools)

if(FURROW_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# --- installable package: find_package(furrow) -> furrow::terrain_db, ...
include(CMakePackageConfigHelpers)
install(EXPORT furrowTargets NAMESPACE furrow:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/furrow)
configure_package_config_file(cmake/furrowConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/furrowConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/furrow)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/furrowConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/furrowConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/furrowConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/furrow)
