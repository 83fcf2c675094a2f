# ocean: sea spectra, dispersion at any depth, and wave fields (regular and irregular) that the
# renderer and the ships evaluate alike (MODEL.md 3.2).
furrow_module(ocean SOURCES src/waves.cpp src/sea_map.cpp src/paged_sea.cpp src/surface_mesh.cpp src/ocean_tile.cpp src/ocean_loader.cpp PUBLIC furrow::streaming)
