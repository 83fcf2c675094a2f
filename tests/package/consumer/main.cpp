// Opens a world with the installed furrow::terrain_db and streams a tile with furrow::streaming.
#include <cstdio>

#include "furrow/streaming/pager.h"
#include "furrow/terrain_db/database.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  auto db = furrow::tdb::TerrainDb::open(argv[1]);
  if (!db) {
    std::fprintf(stderr, "%s\n", db.error().message.c_str());
    return 1;
  }
  auto pager = furrow::stream::Pager::open(argv[1]);
  if (!pager) return 1;
  auto h = (*pager)->height_at(10, 10, 0);
  std::printf("%u x %u, height %.2f\n", db->meta().width, db->meta().height, h ? h->height_m : -1.0);
  return h ? 0 : 1;
}
