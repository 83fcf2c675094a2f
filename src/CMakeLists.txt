# The world model: each part is its own module and target.
add_subdirectory(mesh)
add_subdirectory(render)
add_subdirectory(terramechanics)
add_subdirectory(tracks)
add_subdirectory(vehicles)
add_subdirectory(dust)
add_subdirectory(ships)
add_subdirectory(ocean)
