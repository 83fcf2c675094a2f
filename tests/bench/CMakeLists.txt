# furrow_bench: decode throughput against the raw decode limit (SQLite read + zstd alone),
# encode and synth throughput. tests/bench/run_benchmarks.sh builds and runs these and the
# end-to-end figures. None is a test: they are not in the default build (the test command's
# build skips them; bench_stitch.cpp's CGAL alone compiles for 73 s on 2 cores).
find_package(benchmark REQUIRED)

add_executable(furrow_bench EXCLUDE_FROM_ALL bench_decode.cpp)
# zstd directly: the baseline loop decompresses the blobs' payload itself.
target_link_libraries(furrow_bench PRIVATE furrow::terrain_db furrow::preprocess benchmark::benchmark
                                           zstd::libzstd_shared)
furrow_target_warnings(furrow_bench)

# furrow_bench_stitch: the stitcher against CGAL's Boolean cut of the same trail (one CGAL TU).
find_package(CGAL REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)
add_executable(furrow_bench_stitch EXCLUDE_FROM_ALL bench_stitch.cpp)
target_link_libraries(furrow_bench_stitch PRIVATE furrow::tracks CGAL::CGAL nlohmann_json::nlohmann_json)

# furrow_bench_dust: the plume's octree updates against OctoMap's insertPointCloud of the same
# points, and line-of-sight rays per second.
add_executable(furrow_bench_dust EXCLUDE_FROM_ALL bench_dust.cpp)
target_link_libraries(furrow_bench_dust PRIVATE furrow::dust benchmark::benchmark)
furrow_target_warnings(furrow_bench_dust)

# furrow_bench_ships: ships per core at 50 Hz, a 2,000-triangle hull in a 60-component JONSWAP sea
# against the same step in calm water.
add_executable(furrow_bench_ships EXCLUDE_FROM_ALL bench_ships.cpp)
target_link_libraries(furrow_bench_ships PRIVATE furrow::ships benchmark::benchmark)
furrow_target_warnings(furrow_bench_ships)
