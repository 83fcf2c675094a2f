#pragma once
// The layers a world holds in these tests: terrain-db's own and the tracks layer, registered as
// the furrow program registers them.

#include "furrow/terrain_db/layer_registry.h"
#include "furrow/tracks/track_tile.h"

namespace furrow::test {

inline const tdb::LayerRegistry& world_layers() {
  static const tdb::LayerRegistry registry = [] {
    tdb::LayerRegistry r = tdb::LayerRegistry::core();
    (void)tracks::register_tracks_layer(r);
    return r;
  }();
  return registry;
}

}  // namespace furrow::test
