# A project outside furrow that finds the installed package and links its modules.
cmake_minimum_required(VERSION 3.25)
project(furrow_consumer LANGUAGES CXX)
find_package(furrow REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE furrow::terrain_db furrow::streaming)
