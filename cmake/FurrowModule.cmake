# furrow_module(<name> SOURCES <src>... [PUBLIC <deps>...] [PRIVATE <deps>...])
# One module: the static library furrow_<name>, its alias furrow::<name> (exported under that
# name for find_package(furrow)), its public headers in include/, the project's warnings, and
# its install rules.
function(furrow_module name)
  cmake_parse_arguments(M "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  add_library(furrow_${name} ${M_SOURCES})
  add_library(furrow::${name} ALIAS furrow_${name})
  set_target_properties(furrow_${name} PROPERTIES EXPORT_NAME ${name})
  target_include_directories(furrow_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(furrow_${name} PUBLIC ${M_PUBLIC} PRIVATE ${M_PRIVATE})
  target_compile_features(furrow_${name} PUBLIC cxx_std_20)
  furrow_target_warnings(furrow_${name})
  install(TARGETS furrow_${name} EXPORT furrowTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()
