# lod: geometry clipmaps fed from pager tiles (CPU data, no GL).
furrow_module(lod SOURCES src/clipmap.cpp PUBLIC furrow::streaming)
