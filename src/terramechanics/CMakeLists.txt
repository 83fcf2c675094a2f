# terramechanics: soils (Bekker-Wong), sinkage, multi-pass, rut profile, rims. No dependencies
# beyond terrain-db's Result.
furrow_module(terramechanics SOURCES src/soil.cpp src/soil_map.cpp src/sinkage.cpp src/wheel.cpp PUBLIC furrow::terrain_db)
