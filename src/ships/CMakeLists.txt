# ships: hulls (closed meshes through assimp, MODEL.md 3.4's conventions) and their hydrostatics
# by exact clipping at the water plane: equilibrium, GM, the GZ curve, IMO criteria.
furrow_module(ships SOURCES src/hull.cpp src/hydrostatics.cpp src/motion.cpp src/seed_motion.cpp src/voyage.cpp PUBLIC furrow::mesh furrow::ocean)
