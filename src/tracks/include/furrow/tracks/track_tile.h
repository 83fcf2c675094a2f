#pragma once
// One tile of the `tracks` layer (format v4; v1 to v3 are read too): the patches laid in the tile, which
// are the source of truth (a later pass over the tile merges with them, the deeper rut winning),
// those of them the mesh leaves out (near copies of deeper ones, patches dropped as degenerate:
// kept, so that the tile stays a function of every patch laid in it), and the mesh they stitch
// into the tile's terrain, which is what height queries, exports and
// renderers read. At resolutions finer than kCoarseEdge_m the stored mesh is the stitch at
// kCoarseEdge_m and the header holds the resolution; tile_mesh refines it, deterministically and
// exactly, when read (a coarse mesh and its subdivision rule, as a subdivision surface stores its
// control mesh): storage and the drive's stitching cost do not grow with the resolution.
//
// Blob, v4: the blob envelope (terrain_db/envelope.h, layer kTracks) with a 30-byte layer header
// (the resolution in 0.1 mm (0: the mesh is final), cells, spacing, origin) and a zstd payload
// holding the patches (quantised to millimetres and tenths of a millimetre, with the Froehlich
// section's parameters and the ground state each leaves), the patches set aside (v4; the same
// records) and the mesh (positions on a 2^-16 m
// grid relative to the tile's south-west corner, heights in 0.1 mm, triangles, which of the
// tile's grid triangles the mesh replaces). v3 is v4 without the patches set aside; v1 and v2
// (a 48-byte header of their own, magic "FTRK") are still read. Old tiles re-encode as they were. Encoding is deterministic: equal tiles give
// equal bytes.

#include <array>
#include <map>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/height_codec.h"
#include "furrow/terrain_db/layer_registry.h"
#include "furrow/tracks/stitch.h"

namespace furrow::tracks {

inline constexpr std::uint16_t kTrackTileVersion = 4;
// Resolutions finer than this are stored as a mesh stitched at this edge length plus the
// resolution; readers refine it (tile_mesh). Coarser ones are stored as stitched.
inline constexpr double kCoarseEdge_m = 0.5;
// The longest edge that carries a tread's lugs (Tread::chevron's, 5 cm apart): refinements
// coarser than this leave the tread out of the mesh (it would only alias), for a renderer to
// draw as a normal map (tread_points).
inline constexpr double kTreadEdge_m = 0.025;
// The most passes a patch's ground state records (more are stored as this many).
inline constexpr std::uint32_t kMaxGroundPasses = 1'000'000;

// A patch as stored: the whole quad (it may reach into neighbouring tiles, which store it too)
// and its rut, parametrically.
struct TrackPatch {
  PatchQuad quad;                 // world metres; back-left, back-right, front-right, front-left
  double depth_m = 0;             // rut depth at the centre
  double rim_height_m = 0;        // each rim's crest
  double rim_fraction = 0.2;      // each rim's share of the quad's width
  double distance_along_m = 0;    // tread phase
  double groove_m = 0;            // tread groove depth (0: smooth)
  bool taper_back = true, taper_front = true;
  // v3: the rut's cross-section is the Froehlich profile of the contact (MODEL.md 1.3,
  // tracks::make_cross_section) with the soil's concentration factor nu and the contact's
  // half-length over the tire width (the profile's shape depends on nothing else), and the rims
  // are terramechanics' (terra::rim_height_at). froehlich_nu 0: the v1/v2 section (a sin^0.7 rut
  // with sine rims), as those tiles were laid.
  double froehlich_nu = 0;        // [-], stored in tenths
  double contact_aspect = 0;      // contact half-length / tire width [-], stored in thousandths
  // v3: the ground state the patch leaves under its rut (terra::GroundState), so that the next
  // pass over it continues the two-layer, multi-pass law (terra::apply_pass) where it stopped.
  double ground_max_pressure_pa = 0;  // stored in 10 Pa
  double ground_virgin_sinkage_m = 0; // stored in 0.1 mm
  double ground_sinkage_m = 0;        // plastic sinkage before debris refill, 0.1 mm
  std::uint32_t ground_passes = 0;
};

// The displacement field of a stored patch (what stitch() samples).
PatchField track_field(const TrackPatch& patch);

// Rounds a patch to what the blob stores (so that a mesh stitched from it is the stored one).
TrackPatch quantise(const TrackPatch& patch, double tile_origin_x, double tile_origin_y);

struct TrackTile {
  double origin_x = 0, origin_y = 0;  // the tile's south-west corner [m]
  double spacing_m = 1;               // grid spacing
  std::uint32_t cells = 256;          // cells per side
  std::vector<TrackPatch> patches;  // those the mesh holds, in the canonical order
  // v4: the rest of the tile's patch set, in the canonical order: the near copies of deeper
  // patches build_track_tile left out and those it dropped (below). Readers of the surface
  // ignore them (the mesh does); whoever adds patches to the tile builds from patches and
  // set_aside together (all_patches), so that which are left out is decided on the whole set
  // and a merge's result does not depend on the order of writes.
  std::vector<TrackPatch> set_aside;
  // The stitched mesh of the cells the patches cut: vertices in world metres, triangles, and
  // which triangles lie under the patches; `replaced` lists the tile's grid triangles (2 per
  // cell, index 2 * (row * cells + column) + {0 south-east, 1 north-west}) that it replaces.
  TriMesh mesh;
  std::vector<std::uint8_t> is_patch;
  std::vector<std::uint32_t> replaced;
  // Counts of the last build, not stored (the patches are, in set_aside): patches
  // build_track_tile dropped because, laid within a millimetre of an older pass, they left a
  // mesh that rounding turns over (at most 16 and one per 16 patches of the tile; else the tile
  // fails), and the near copies of deeper patches it left out (near_copies). drop_excess_m: the
  // most a dropped patch would have changed the surface the others make [m] (sampled on its
  // quad: 0 for one another pass covers, its rut's depth where it leaves a gap).
  std::uint32_t patches_dropped = 0;
  double drop_excess_m = 0;
  std::uint32_t patches_near_copies = 0;
  // The patch meshes' longest edge [m] when the stored mesh is coarser than the tile's resolution
  // (format v2): tile_mesh bisects its patch triangles down to it. 0: the stored mesh is final.
  double refine_m = 0;
  std::uint16_t version = kTrackTileVersion;  // as read (a v1 tile re-encodes as v1)
};

// A tile's whole mesh and what each triangle is: 0 the grid's (untouched), 1 terrain the tracks
// cut (a stitched remainder), 2 under the patches.
struct TileMesh {
  TriMesh mesh;
  std::vector<std::uint8_t> label;
  // Patch edges refinement left longer than the resolution: no split point along them keeps the
  // mesh float-safe (a sliver of the stitched mesh lies along each). Rare; reported by db mesh.
  std::uint32_t edges_left_long = 0;
};
// The tread under each of the mesh's vertices (world metres, as tile_mesh gives them): the
// patch whose cut is deepest there (as "deeper wins" combines them) and where the vertex lies in
// its tread (PatchField::tread_at); weight 0 where no tread prints. Empty when no patch of the
// tile has a tread.
std::vector<TreadPoint> tread_points(const TrackTile& tile, const TriMesh& mesh);

// The grid's untouched triangles, the stored ones, and (refine and refine_m > 0) the patch
// triangles bisected along their longest edges (Rivara's LEPP) until none is longer than
// refine_m: the same mesh from the same blob, every time, and valid whenever the stored mesh is
// (bisection at exact dyadic points cannot turn a triangle over), float-safe too (positions
// relative to the tile's south-west corner rounded to 32-bit floats stay a height field: each
// split point is chosen so, and an edge with none is left long, edges_left_long). New vertices
// lie on the surface: terrain plus the patches' combined displacement, terrain alone on the seam.
// Empty when heights are not (cells + 1)^2 samples. refine_edge_m above the tile's resolution:
// refined only to that (a renderer's level of detail; the tread left out above kTreadEdge_m, and
// the stored mesh as it is from kCoarseEdge_m up).
TileMesh tile_mesh(const TrackTile& tile, std::span<const float> heights, bool refine = true, double refine_edge_m = 0);

// The longest patch edge wanted at a point (x, y) of the tile, in the coordinates tile_mesh gives
// (the world frame's metres) [m].
using EdgeField = std::function<double(double x, double y)>;

// The same refinement graded by place (a renderer's level of detail inside a tile: fine near the
// camera, the stored mesh far from it): a patch triangle is bisected while its longest edge is
// over edge_at at its centroid, clamped to [the tile's resolution, kCoarseEdge_m] (a tile-border
// edge while it is over edge_at at its midpoint). LEPP keeps the mesh conforming wherever the
// grade changes (a bisection across a longest edge splits the triangle beyond it too), so the
// result is valid and float-safe as tile_mesh's is, and the same for the same field. The tread is
// left to a normal map (tread_points) at every edge length. A tile stored final, or a field that
// wants nothing finer than the stored mesh (or is not finite): the stored mesh as it is. The
// tile-border edges are halved while over the field at their midpoints, but a longest-edge path
// may end on one and split it elsewhere: a neighbouring tile matches the border's points only
// under a uniform refinement (a renderer hangs skirts there).
TileMesh graded_tile_mesh(const TrackTile& tile, std::span<const float> heights, const EdgeField& edge_at);

// Stitches the patches into the tile (heights: (cells + 1)^2 samples, row-major from the south)
// and keeps only what differs from the plain grid; positions are rounded to what the blob
// stores and the tile is checked (check_track_tile's check) after rounding. Near copies
// (near_copies) are left out first. Where the check fails even with coarser merges, at every
// place it failed the patch there that adds least to the surface the others make is dropped and
// the tile stitched again (patches_dropped counts them, drop_excess_m says what they held).
// Patches left out or dropped go to set_aside: `patches` is the tile's whole set (a stored
// tile's all_patches and whatever is added), and the tile is a function of that set.
// Fails when a patch is bad or dropping does not help: such a tile is not stored. max_edge_m is
// the patch meshes' resolution (see kCoarseEdge_m). The stitch works on the cells around the
// patches only; whole_grid stitches the whole tile's grid instead, which makes the same tile,
// byte for byte, in more time and memory (the reference the part is tested against). blob, where
// given, gets the tile's encoding, which the build made to check it (encode_track_tile's bytes).
Result<TrackTile> build_track_tile(std::span<const float> heights, std::uint32_t cells, double spacing_m, double origin_x,
                                   double origin_y, std::vector<TrackPatch> patches, double max_edge_m, bool whole_grid = false,
                                   std::vector<std::uint8_t>* blob = nullptr);

// The tile's whole patch set: patches and set_aside, in the canonical order.
std::vector<TrackPatch> all_patches(const TrackTile& tile);

// The canonical order of a tile's patches and their identity (every stored field equal):
// build_track_tile sorts a tile's patches so and keeps one of equal patches, so that a tile is a
// function of its patch set.
bool patch_less(const TrackPatch& a, const TrackPatch& b);
bool same_patch(const TrackPatch& a, const TrackPatch& b);

// Near copies: a patch is a near copy of another that ranks above it (the deeper rut, then the
// higher rim, then the later in the canonical order) when each of its corners lies within
// kCopyShift_m of the other's, its tread phase too, its depth and rim are within kCopyDepth_m of
// the other's, its section's shape within a few of its stored steps (the contact's aspect within
// kCopyAspect, the rims' share within kCopyRimFraction, the soil's nu the same) and its tapers
// and tread are the other's: its surface is the other's moved by about kCopyShift_m and at most
// kCopyDepth_m higher (measured on three hosts' 1,183 copies in a 2 km tile: at most 2.4 mm
// apart where they stand, 0.3 mm once moved by up to 2 mm). Hosts sharing a server that drive
// one route lay such copies (SynChrono's same-node case); where two copies' edges lie a
// millimetre apart they make slivers no rounding keeps, and the tile would drop patch after
// patch. build_track_tile leaves near copies wholly inside the tile out before it stitches
// (patches_near_copies counts them; one that crosses the border is kept, as the neighbouring
// tile keeps it) and keeps them in the tile's set_aside; a copy of a patch it drops comes back
// (else the gap a dropped patch leaves would stay for good: every later pass there would be a
// copy). Which are left out depends on the set alone (a chain of copies, each within the
// bounds of the next and not of the last, leaves all but the first out, whatever order they
// came in). A mask over `patches`.
inline constexpr double kCopyShift_m = 2e-3;
inline constexpr double kCopyDepth_m = 5e-4;
inline constexpr double kCopyAspect = 0.01, kCopyRimFraction = 2.0 / 255;
std::vector<std::uint8_t> near_copies(std::span<const TrackPatch> patches);

// The merge of a tracks tile already stored with one being written, when writers did not see
// each other's patches (hosts sharing a server): the tile of the union of their patch sets.
// The sets are each tile's patches and set_aside. When one set holds the other, that tile's
// bytes as they are (no stitching); else the union is stitched again (heights: the tile's
// terrain; max_edge_m: the writer's resolution). The result depends on the union alone:
// merging is commutative, associative and idempotent (patches left out or dropped stay in the
// set, so a later merge decides on every patch).
struct TrackMerge {
  std::vector<std::uint8_t> blob;
  bool merged = false;               // stitched from the union (neither set held the other)
  std::uint32_t patches_dropped = 0;
  double drop_excess_m = 0;
  std::uint32_t patches_near_copies = 0;
};
Result<TrackMerge> merge_track_tiles(std::span<const std::uint8_t> stored, std::span<const std::uint8_t> incoming,
                                     std::span<const float> heights, double max_edge_m);

std::vector<std::uint8_t> encode_track_tile(const TrackTile& tile);
// Whether encode_track_tile(tile) is `blob`: for an envelope (v3 and later), its version, layer
// header and raw payload are compared (what the compressed frame is a function of, its checksum
// checked), without compressing again; older tiles are encoded and compared byte for byte.
bool encodes_as(const TrackTile& tile, std::span<const std::uint8_t> blob);

// The track_patches layer (format v1): a tile's patches that a host sharing a server published
// at a heartbeat and no tracks tile holds yet (TrailWriter::commit_open). Stitching a tile is
// costly; publishing its new patches is not, so hosts see each other's ruts every heartbeat and
// the tracks tile is stitched when the vehicles leave it. The blob: the envelope (layer
// kTrackPatches) with the tracks v3 layer header and patch records, no mesh; the patches in
// their canonical order, each once. Only the set and the tile's geometry of `tile` are stored.
inline constexpr std::uint16_t kPatchSetVersion = 1;
std::vector<std::uint8_t> encode_patch_set(const TrackTile& tile);
Result<TrackTile> decode_patch_set(std::span<const std::uint8_t> blob);
// The merge rules of the track_patches layer (TileWrite::merge): the union of two published
// sets; and a stored set less the patches a tracks tile now holds (empty: the row goes).
Result<std::vector<std::uint8_t>> merge_patch_sets(std::span<const std::uint8_t> stored, std::span<const std::uint8_t> incoming);
Result<std::vector<std::uint8_t>> remove_stitched(std::span<const std::uint8_t> stored, std::vector<TrackPatch> stitched);
// Checks every byte (header CRC, zstd checksum, counts, indices); kUnsupported for a newer version.
Result<TrackTile> decode_track_tile(std::span<const std::uint8_t> blob);

// tile_mesh(tile, heights).mesh.
TriMesh full_tile_mesh(const TrackTile& tile, std::span<const float> heights);

// Checks a stored tile against its terrain: the stored mesh with the untouched grid is a valid
// height field with the tile's border (check_height_field), so is the refined mesh of a v2 tile,
// both also with positions relative to the tile's south-west corner as 32-bit floats (float-safe:
// what db mesh exports and a renderer uploads), and re-encoding gives the same bytes. The stored
// mesh is checked with the grid cells beside the triangles it replaces, against those cells'
// border: the rest is the plain grid, so the tile is valid where that part is.
Status check_track_tile(std::span<const std::uint8_t> blob, std::span<const float> heights);

// Height of the tracked surface at (x, y) inside the tile: from the stored mesh where it covers
// the point, else from the terrain grid. false when (x, y) is outside the tile.
bool track_height_at(const TrackTile& tile, std::span<const float> heights, double x, double y, double& z);

// Whether a position is exactly one of the tile's grid points, and which (column i, row j).
bool grid_point(const TrackTile& tile, double x, double y, std::uint32_t& i, std::uint32_t& j);

// A height tile's samples in metres, as the functions above take them.
std::vector<float> tile_heights_m(const tdb::HeightTile& tile);

// Registers the tracks layer's codec (decode, check_track_tile against the tile's height tile,
// describe) with a layer registry: what verify_world and `furrow db info` walk.
Status register_tracks_layer(tdb::LayerRegistry& registry);

// The surface at a local point (x, y) [m], tracks included: the stitched (and refined) mesh of
// the level-0 tile's tracks where it covers the point, else the terrain (TerrainDb::height_at).
// What `furrow height` prints. Fails on a damaged tile (points outside the world: as height_at).
struct SurfaceHeight {
  double height_m = 0;          // the surface, tracks included
  double terrain_height_m = 0;  // the terrain as imported
  bool on_tracks = false;       // the tile under the point has tracks (its mesh answered)
};
Result<SurfaceHeight> surface_height(tdb::TerrainDb& db, double x_m, double y_m);

// What the tracks do to the height samples of one pyramid level (`furrow db export --with-tracks`
// burns them into a GeoTIFF): at level 0, the stitched surface minus the terrain at every grid
// point the stored meshes move; at a coarser level, each sample takes the combined displacement
// (deeper wins) of the level-0 grid points nearest it, so a trail narrower than the spacing stays
// visible. Keyed by the level's tiles, sample (i, j) within the tile; a sample on a tile edge is
// listed in both tiles. Fails on a level the world lacks, a damaged tile, or a world without tracks.
struct SampleDisplacement {
  std::uint32_t i = 0, j = 0;  // sample within the level tile
  double displacement_m = 0;   // added to the stored height [m]
};
Result<std::map<tdb::TileId, std::vector<SampleDisplacement>>> level_displacements(tdb::TerrainDb& db, std::uint32_t level);

// A stable 64-bit hash of a blob (FNV-1a), as hex, for tile_hashes.
std::string blob_hash_hex(std::span<const std::uint8_t> blob);

}  // namespace furrow::tracks
