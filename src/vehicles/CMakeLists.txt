# vehicles: specs, presets, routes and the fixed-step simulation on the paged surface.
furrow_module(vehicles SOURCES src/vehicle.cpp PUBLIC furrow::terramechanics furrow::streaming)
