# A project outside furrow that finds the installed package and links two of its modules. The
# package must not look for what those modules do not need: run_consumer.sh configures this with
# CGAL, GDAL, assimp and OpenGL made unfindable.
cmake_minimum_required(VERSION 3.25)
project(furrow_consumer LANGUAGES CXX)
find_package(furrow REQUIRED COMPONENTS terrain_db streaming)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE furrow::terrain_db furrow::streaming)
