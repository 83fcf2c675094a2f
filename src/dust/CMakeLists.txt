# dust: AP-42 emission by size class, Lagrangian parcels that settle and drift, the plume's
# concentration in OctoMap octrees per region (with .bt/.ot snapshots and line-of-sight queries),
# and the settled deposit as the world's dust layer, fed by a drive's wheel hooks.
find_package(octomap REQUIRED)
furrow_module(dust SOURCES src/emission.cpp src/octree.cpp src/plume.cpp src/dust_tile.cpp src/deposit.cpp src/drive_dust.cpp
  PUBLIC furrow::vehicles furrow::streaming furrow::terramechanics octomap octomath)

