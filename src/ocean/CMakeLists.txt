# ocean: sea spectra, dispersion at any depth, and wave fields (regular and irregular) that the
# renderer and the ships evaluate alike (MODEL.md 3.2).
furrow_module(ocean SOURCES src/waves.cpp src/sea_map.cpp src/paged_sea.cpp src/surface_mesh.cpp src/wave_kernel.cpp src/ocean_tile.cpp src/ocean_loader.cpp PUBLIC furrow::streaming)
# The sums over wave components vectorise (glibc's libmvec cos and exp) only under fast math; the
# kernel sees nothing but a validated field's finite constants (src/wave_kernel.h).
set_source_files_properties(src/wave_kernel.cpp PROPERTIES COMPILE_OPTIONS "-O3;-ffast-math")
