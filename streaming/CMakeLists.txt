# streaming: the quadtree tile pager (cache under a byte budget, priorities, workers, write-back).
furrow_module(streaming SOURCES src/pager.cpp src/layer_loaders.cpp PUBLIC furrow::terrain_db Threads::Threads)
