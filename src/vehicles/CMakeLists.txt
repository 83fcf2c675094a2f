# vehicles: specs, presets, routes, the fixed-step simulation on the paged surface, and the
# trail writer that lays their tracks into the world's tracks layer.
furrow_module(vehicles SOURCES src/vehicle.cpp src/trail.cpp src/drive.cpp PUBLIC furrow::terramechanics furrow::streaming furrow::tracks)
