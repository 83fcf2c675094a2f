# render: headless OpenGL 4.5 through EGL, the clipmap terrain renderer, PNG frames and plots.
find_package(OpenGL REQUIRED COMPONENTS EGL OpenGL)
find_package(PNG REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# Shaders are baked into the binary at build time (and can be overridden with $FURROW_SHADER_DIR).
set(FURROW_SHADERS terrain.vert terrain.frag mesh.vert track.vert stitch.geom dust.vert dust.frag sea.vert sea.frag object.vert object.frag)
set(baked ${CMAKE_CURRENT_BINARY_DIR}/baked_shaders.cpp)
set(shader_files)
foreach(s ${FURROW_SHADERS})
  list(APPEND shader_files ${PROJECT_SOURCE_DIR}/shaders/${s})
endforeach()
string(REPLACE ";" "," shader_names "${FURROW_SHADERS}")
add_custom_command(OUTPUT ${baked}
  COMMAND ${CMAKE_COMMAND} -DOUT=${baked} -DDIR=${PROJECT_SOURCE_DIR}/shaders -DNAMES=${shader_names}
          -P ${PROJECT_SOURCE_DIR}/cmake/BakeShaders.cmake
  DEPENDS ${shader_files} ${PROJECT_SOURCE_DIR}/cmake/BakeShaders.cmake
  COMMENT "Baking shaders")

furrow_module(render
  SOURCES src/context.cpp src/image.cpp src/terrain_renderer.cpp src/track_mesh.cpp src/stitch_gs.cpp src/mesh_view.cpp ${baked}
  PUBLIC furrow::lod furrow::mesh
  PRIVATE OpenGL::EGL OpenGL::OpenGL PNG::PNG Eigen3::Eigen)
