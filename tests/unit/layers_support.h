#pragma once
// The layers a world holds in these tests: terrain-db's own, the tracks layer and (where the
// binary links the dust module) the dust layer, registered as the furrow program registers them.

#include "furrow/terrain_db/layer_registry.h"
#include "furrow/tracks/track_tile.h"
#ifdef FURROW_TESTS_KNOW_DUST
#include "furrow/dust/deposit.h"
#include "furrow/ocean/ocean_tile.h"
#endif

namespace furrow::test {

inline const tdb::LayerRegistry& world_layers() {
  static const tdb::LayerRegistry registry = [] {
    tdb::LayerRegistry r = tdb::LayerRegistry::core();
    (void)tracks::register_tracks_layer(r);
#ifdef FURROW_TESTS_KNOW_DUST
    (void)dust::register_dust_layer(r);  // the binaries that link the dust and ocean modules
    (void)ocean::register_ocean_layer(r);
#endif
    return r;
  }();
  return registry;
}

}  // namespace furrow::test
