// furrow demo: the main job end to end on a small synthetic world. Each part of furrow that
// works adds its step here, so the demo always shows everything that works.

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <cmath>
#include <fstream>
#include <optional>
#include <tuple>

#include "commands.h"
#include "furrow/dust/deposit.h"
#include "furrow/dust/octree.h"
#include "furrow/render/context.h"
#include "furrow/render/image.h"
#include "furrow/render/mesh_view.h"
#include "furrow/tracks/track_tile.h"
#include "flythrough.h"
#include "furrow/preprocess/raster.h"
#include "furrow/preprocess/synth.h"
#include "furrow/terrain_db/verify.h"
#include "furrow/tracks/tile_export.h"
#include "progress.h"

namespace furrow::cli {

using nlohmann::json;

void add_demo_command(CLI::App& app, Outcome& outcome) {
  struct Args {
    std::string out = "demo-out";
    std::uint32_t size = 2049;
    double spacing = 4.0;
    std::uint64_t seed = 7;
    std::uint32_t frames = 90;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("demo", "The main job end to end on a small synthetic world");
  cmd->add_option("--out", a->out, "Output folder")->capture_default_str();
  cmd->add_option("--size", a->size, "World samples per side")->capture_default_str();
  cmd->add_option("--spacing", a->spacing, "Sample spacing [m]")->capture_default_str();
  cmd->add_option("--seed", a->seed, "Random seed")->capture_default_str();
  cmd->add_option("--frames", a->frames, "Frames of the flythrough")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print the report as JSON");
  cmd->callback([a, &outcome] {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::create_directories(a->out, ec);
    if (ec) return void(outcome.exit_code = fail("cannot create " + a->out + ": " + ec.message()));
    const fs::path dir(a->out);
    const fs::path world = dir / "world.furrow";
    json report;
    auto step = [&](const char* what) {
      if (!a->json) std::printf("== %s\n", what);
      std::fflush(stdout);
    };
    using clock = std::chrono::steady_clock;

    step("synthesising the world");
    pre::SynthParams p;
    p.size = a->size;
    p.spacing_m = a->spacing;
    p.seed = a->seed;
    pre::SynthOptions so;
    so.overwrite = true;
    Progress bar("synth");
    so.progress = [&](std::uint64_t d, std::uint64_t t) { bar.update(d, t); };
    auto synth = pre::synth_world(world, p, so);
    bar.finish();
    if (!synth) return void(outcome.exit_code = fail(synth.error()));
    report["synth_seconds"] = synth->seconds;

    Error err;
    json info = world_info_json(world.string(), &err);
    if (info.is_null()) return void(outcome.exit_code = fail(err));
    report["info"] = info;
    if (!a->json)
      std::printf("   %u x %u samples at %.3g m (%.1f km across), %u levels, %llu terrain / %llu ocean / %llu coast tiles, %.1f MB\n",
                  info["width"].get<unsigned>(), info["height"].get<unsigned>(), info["spacing_m"].get<double>(),
                  info["extent_m"][0].get<double>() / 1000, info["levels"].get<unsigned>(),
                  info["tiles"]["terrain"].get<unsigned long long>(), info["tiles"]["ocean"].get<unsigned long long>(),
                  info["tiles"]["coast"].get<unsigned long long>(), info["file_bytes"].get<double>() / 1e6);

    step("verifying every tile");
    const auto tv = clock::now();
    tdb::VerifyOptions vo;
    vo.layers = &world_layers();
    auto verified = tdb::verify_world(world, vo);
    if (!verified) return void(outcome.exit_code = fail(verified.error()));
    report["verify"] = {{"ok", verified->ok}, {"tiles_checked", verified->tiles_checked}, {"errors", verified->errors},
                        {"seconds", std::chrono::duration<double>(clock::now() - tv).count()}};
    if (!verified->ok) return void(outcome.exit_code = fail("verify failed: " + verified->errors.front()));
    if (!a->json) std::printf("   ok, %llu tiles\n", static_cast<unsigned long long>(verified->tiles_checked));

    step("exporting a GeoTIFF and a shaded relief");
    const fs::path tif = dir / "world.tif", png = dir / "relief.png";
    if (auto s = pre::export_geotiff(world, tif); !s) return void(outcome.exit_code = fail(s.error()));
    if (auto s = pre::write_relief_png(world, png); !s) return void(outcome.exit_code = fail(s.error()));
    report["geotiff"] = tif.string();
    report["pictures"] = {png.string()};
    if (!a->json) std::printf("   %s\n   %s\n", tif.c_str(), png.c_str());

    step("flying over it: streaming, clipmap, EGL rendering (and a brute-force comparison)");
    FlyOptions fly;
    fly.db = world.string();
    fly.path = "orbit";
    fly.frames = a->frames;
    fly.speed_mps = 150;
    fly.width = 640;
    fly.height = 360;
    fly.n = 127;
    fly.out = (dir / "fly").string();
    fly.frames_to_write = 3;
    fly.brute_max_triangles = 2'000'000;
    fly.progress = !a->json;
    auto flown = run_flythrough(fly);
    if (!flown) return void(outcome.exit_code = fail(flown.error()));
    report["fly"] = *flown;
    if (!a->json) {
      std::printf("   %u frames at %.2f fps, %.0f triangles per frame, CPU update p50 %.2f ms\n", fly.frames,
                  (*flown)["fps"].get<double>(), (*flown)["triangles_p50"].get<double>(), (*flown)["cpu_update_ms_p50"].get<double>());
      for (const auto& f : (*flown)["frames_written"]) std::printf("   %s\n", f.get<std::string>().c_str());
      if (flown->contains("plot")) std::printf("   %s\n", (*flown)["plot"].get<std::string>().c_str());
    }
    for (const auto& f : (*flown)["frames_written"]) report["pictures"].push_back(f);
    if (flown->contains("plot")) report["pictures"].push_back((*flown)["plot"]);

    // Vehicles on three soils, on the rigid wheel's traction (MODEL.md 1.2): a 6 x 6 truck around a
    // loop in 0.3 m of snow over frozen ground, a six-wheel rover on a random walk over grass, and
    // a car on wet clay that cannot pull itself through (it slows, spins its wheels and stops: the
    // report says where and why); their tracks stored, the tiles read back and compared, close
    // and far pictures of the trails.
    step("driving: a truck in snow, a rover on grass, a car in mud; tracks stitched into the tiles and stored");
    json drives = json::array();
    for (const auto& [vehicle, soil, route, km] :
         {std::tuple{"truck", "snow", "loop", 1.5}, std::tuple{"rover", "grass", "random", 1.0}, std::tuple{"car", "mud", "loop", 1.0}}) {
      DriveArgs d;
      d.db = world.string();
      d.vehicle = vehicle;
      d.soil = soil;
      d.route = route;
      d.km = km;
      d.seed = a->seed;
      d.json = true;  // quiet: the demo prints its own lines
      auto r = drive(d);
      if (!r) return void(outcome.exit_code = fail(r.error()));
      if (!a->json) {
        std::printf("   %s on %s: %.2f km, %llu wheel steps (%.0f/s), mean slip %.0f %%, %zu tiles, %.1f kB of tracks\n", vehicle, soil,
                    (*r)["km"].get<double>(), (*r)["wheel_steps"].get<unsigned long long>(), (*r)["wheel_steps_per_s"].get<double>(),
                    100 * (*r)["slip_mean"].get<double>(), (*r)["tile_hashes"].size(), (*r)["track_bytes"].get<double>() / 1e3);
        for (const auto& st : (*r)["stuck"])
          std::printf("   %s stuck after %.0f m at (%.0f, %.0f): %s\n", vehicle, 1000 * st["km"].get<double>(), st["position_m"][0].get<double>(),
                      st["position_m"][1].get<double>(), st["cause"].get<std::string>().c_str());
      }
      drives.push_back(*r);
    }
    report["drives"] = drives;
    // Read every tracks tile back: the same bytes as the drives wrote, and the layer verifies.
    {
      auto db = tdb::TerrainDb::open(world);
      if (!db) return void(outcome.exit_code = fail(db.error()));
      std::size_t same = 0, differ = 0;
      json last = json::object();
      for (const auto& d : drives)
        for (const auto& [k, v] : d["tile_hashes"].items()) last[k] = v;
      for (const auto& [k, v] : last.items()) {
        auto id = tdb::parse_tile_id(k);
        auto blob = id ? db->read_blob(tdb::Layer::kTracks, *id) : Result<std::vector<std::uint8_t>>(id.error());
        (blob && tracks::blob_hash_hex(*blob) == v.get<std::string>() ? same : differ)++;
      }
      report["tracks_read_back"] = {{"tiles", last.size()}, {"identical", same}, {"different", differ}};
      if (differ > 0) return void(outcome.exit_code = fail("tracks read back differently from what was written"));
      if (!a->json) std::printf("   read back: %zu tiles, all identical to what was written\n", same);
      auto v2 = tdb::verify_world(world, vo);
      if (!v2 || !v2->ok) return void(outcome.exit_code = fail("verify after driving failed"));
      // Every tracks tile exports: its surface as 32-bit floats in the tile's frame (glTF, and
      // OBJ/PLY/STL without --world-origin) and as doubles placed in the world (OBJ/PLY with
      // it) is a height field; the tile the trails cross most is written as glTF.
      {
        step("exporting: every tracks tile's mesh checked as the files hold it; the busiest as glTF");
        std::size_t checked = 0;
        std::optional<tracks::TileSurface> busiest;
        for (const auto& [k, v] : last.items()) {
          auto id = tdb::parse_tile_id(k);
          if (!id) return void(outcome.exit_code = fail(id.error()));
          auto surface = tracks::read_tile_surface(*db, *id);
          if (!surface) return void(outcome.exit_code = fail(surface.error()));
          for (auto [precision, placed] : {std::pair{tracks::MeshPrecision::kLocalFloat, false}, std::pair{tracks::MeshPrecision::kWorldDouble, true}})
            if (auto st = tracks::check_as_held(*surface, precision, placed, false); !st) return void(outcome.exit_code = fail(st.error()));
          ++checked;
          if (!busiest || surface->stitched_triangles() > busiest->stitched_triangles()) busiest = std::move(*surface);
        }
        json exports = {{"tiles", last.size()}, {"checked", checked}};
        if (busiest) {
          const fs::path glb = dir / "tracks_tile.glb";
          auto w = tracks::write_tile_surface(*busiest, glb.string(), true, false);
          if (!w) return void(outcome.exit_code = fail(w.error()));
          exports["glb"] = glb.string();
          exports["glb_tile"] = busiest->id.to_string();
          exports["glb_triangles"] = w->triangles;
          if (!a->json) std::printf("   %zu tiles export as written; %s: tile %s, %llu triangles\n", checked, glb.c_str(),
                                    busiest->id.to_string().c_str(), static_cast<unsigned long long>(w->triangles));
        }
        report["exports"] = exports;
      }
      // Pictures: close views of a rut in each soil, and a far view of the first trail.
      auto ctx = render::GlContext::create_headless();
      if (!ctx) return void(outcome.exit_code = fail(ctx.error()));
      int shot = 0;
      for (const auto& d : drives) {
        if (d["tile_hashes"].empty()) continue;
        // The tile the trail crosses most.
        std::optional<tracks::TrackTile> tile;
        tdb::TileId id{};
        for (const auto& [key, hash] : d["tile_hashes"].items()) {
          auto at = tdb::parse_tile_id(key);
          if (!at) continue;
          auto b = db->read_blob(tdb::Layer::kTracks, *at);
          if (!b) continue;
          auto t = tracks::decode_track_tile(*b);
          if (t && (!tile || t->patches.size() > tile->patches.size())) tile = std::move(*t), id = *at;
        }
        auto h = db->read_height(id);
        if (!tile || !h || tile->mesh.vertices.empty()) continue;
        const std::vector<float> heights = tracks::tile_heights_m(*h);
        const tracks::TileMesh refined = tracks::tile_mesh(*tile, heights);
        const tracks::TriMesh& full = refined.mesh;
        std::vector<std::uint8_t> labels(full.triangles.size(), 0);
        for (std::size_t t = 0; t < labels.size(); ++t) labels[t] = refined.label[t] == 2;
        // Focus: the patch vertex nearest the tile's centre.
        const double cx = tile->origin_x + tile->cells * tile->spacing_m / 2, cy = tile->origin_y + tile->cells * tile->spacing_m / 2;
        tracks::Vec3 f = tile->mesh.vertices.front();
        double best = 1e300;
        for (std::size_t t = 0; t < tile->mesh.triangles.size(); ++t) {
          if (!tile->is_patch[t]) continue;
          const tracks::Vec3& v = tile->mesh.vertices[tile->mesh.triangles[t][0]];
          const double dd = std::hypot(v.x - cx, v.y - cy);
          if (dd < best) best = dd, f = v;
        }
        std::vector<float> xyz;
        for (const auto& v : full.vertices) xyz.insert(xyz.end(), {static_cast<float>(v.x - f.x), static_cast<float>(v.y - f.y), static_cast<float>(v.z - f.z)});
        std::vector<std::uint32_t> idx;
        for (const auto& t : full.triangles) idx.insert(idx.end(), t.begin(), t.end());
        for (bool close : {true}) {
          render::MeshView view;
          view.width = 960;
          view.height = 600;
          view.distance_m = close ? 7 : 220;
          view.pitch_deg = close ? 30 : 55;
          view.z_exaggeration = close ? 2 : 1;
          view.wireframe = close;
          auto img = render::render_mesh_view(xyz, idx, labels, view);
          if (!img) return void(outcome.exit_code = fail(img.error()));
          const fs::path out = dir / (std::string("tracks_close_") + d["soil"].get<std::string>() + ".png");
          if (auto st = render::write_png(out, *img); !st) return void(outcome.exit_code = fail(st.error()));
          report["pictures"].push_back(out.string());
          if (!a->json) std::printf("   %s\n", out.c_str());
          ++shot;
        }
      }
    }
    // The far view: the clipmap beside the truck's loop, the trail shaded from the relief layer
    // (every pyramid level holds the deepest rut in each sample's footprint).
    {
      FlyOptions far;
      far.db = world.string();
      far.path = "trail";
      far.frames = 24;
      far.speed_mps = 10;
      far.width = 960;
      far.height = 600;
      far.out = (dir / "trail").string();
      far.frames_to_write = 1;
      far.brute_force = false;
      far.progress = false;
      auto r = run_flythrough(far);
      if (!r) return void(outcome.exit_code = fail(r.error()));
      if ((*r)["relief_tiles_applied"].get<std::uint64_t>() == 0) return void(outcome.exit_code = fail("the far view found no track relief"));
      if (!(*r)["frames_written"].empty()) {
        const fs::path out = dir / "tracks_far_snow.png";
        std::error_code copy_ec;
        fs::copy_file((*r)["frames_written"][0].get<std::string>(), out, fs::copy_options::overwrite_existing, copy_ec);
        if (copy_ec) return void(outcome.exit_code = fail("cannot write " + out.string() + ": " + copy_ec.message()));
        report["pictures"].push_back(out.string());
        if (!a->json) std::printf("   %s (the trail from far away, %llu relief tiles)\n", out.c_str(),
                                  static_cast<unsigned long long>((*r)["relief_tiles_applied"].get<std::uint64_t>()));
      }
    }
    // Dust (MODEL.md 1.5): a truck on 0.2 m of sand over firm ground at 15 m/s in a 3 m/s wind,
    // the plume in OctoMap octrees with snapshots, the deposit in the dust layer; pictures of the
    // plume in the flythrough, of a snapshot's octree, and of the deposit along the ruts.
    {
      step("dust: a truck on sand at 15 m/s in a wind; the plume in OctoMap, the deposit in the dust layer");
      DriveArgs d;
      d.db = world.string();
      d.vehicle = "truck";
      d.soil = "sand@0.2";
      d.speed_mps = 15;
      d.km = 1.0;
      d.seed = a->seed;
      d.json = true;
      d.dust = true;
      d.wind = "3,1";
      d.dust_out = (dir / "dust").string();
      d.dust_snapshot_s = 20;
      auto r = drive(d);
      if (!r) return void(outcome.exit_code = fail(r.error()));
      const double km = (*r)["km"].get<double>();
      json dust = {{"km", km},
                   {"emitted_kg", (*r)["dust_emitted_kg"]},
                   {"emitted_kg_per_km_by_class", json::object()},
                   {"airborne_kg", (*r)["dust_airborne_kg"]},
                   {"settled_kg", (*r)["dust_settled_kg"]},
                   {"escaped_kg", (*r)["dust_escaped_kg"]},
                   {"mass_balance_error", (*r)["dust_mass_balance_error"]},
                   {"peak_voxels", (*r)["dust_peak_voxels"]},
                   {"peak_bytes", (*r)["dust_peak_bytes"]},
                   {"snapshots", (*r)["dust_snapshots"].size()}};
      for (const auto& [k, v] : (*r)["dust_emitted_kg_by_class"].items()) dust["emitted_kg_per_km_by_class"][k] = km > 0 ? v.get<double>() / km : 0.0;
      if (!a->json)
        std::printf("   %.2f km: %.2f kg emitted (PM10 %.3f kg/km, PM30 %.3f kg/km), %.2f kg settled, %.2f kg airborne, %.2f kg escaped;"
                    " balance error %.1e; peak %llu voxels, %.1f kB of octree; %zu snapshots\n",
                    km, (*r)["dust_emitted_kg"].get<double>(), dust["emitted_kg_per_km_by_class"]["pm10"].get<double>(),
                    dust["emitted_kg_per_km_by_class"]["pm30"].get<double>(), (*r)["dust_settled_kg"].get<double>(),
                    (*r)["dust_airborne_kg"].get<double>(), (*r)["dust_escaped_kg"].get<double>(), (*r)["dust_mass_balance_error"].get<double>(),
                    static_cast<unsigned long long>((*r)["dust_peak_voxels"].get<std::uint64_t>()), (*r)["dust_peak_bytes"].get<double>() / 1e3,
                    (*r)["dust_snapshots"].size());
      // The octree of the snapshot with the most voxels, as cubes.
      auto ctx = render::GlContext::create_headless();
      if (!ctx) return void(outcome.exit_code = fail(ctx.error()));
      std::optional<dust::Snapshot> best;
      for (const auto& snap : (*r)["dust_snapshots"]) {
        auto s = dust::read_ot(snap["path_ot"].get<std::string>());
        if (!s) return void(outcome.exit_code = fail(s.error()));
        if (!best || s->tree->getNumLeafNodes() > best->tree->getNumLeafNodes()) best = std::move(*s);
      }
      if (best && best->tree->getNumLeafNodes() > 0) {
        std::vector<float> xyz;
        std::vector<std::uint32_t> idx;
        std::vector<std::uint8_t> labels;
        double cx = 0, cy = 0, cz = 0, n = 0;
        const double res = best->tree->getResolution();
        for (auto it = best->tree->begin_leafs(); it != best->tree->end_leafs(); ++it) {
          if (!best->tree->isNodeOccupied(*it)) continue;
          const auto c = it.getCoordinate();
          cx += static_cast<double>(c.x()), cy += static_cast<double>(c.y()), cz += static_cast<double>(c.z()), ++n;
        }
        if (n > 0) {
          cx /= n, cy /= n, cz /= n;
          const float h = static_cast<float>(res * 0.45);
          for (auto it = best->tree->begin_leafs(); it != best->tree->end_leafs(); ++it) {
            if (!best->tree->isNodeOccupied(*it)) continue;
            const auto c = it.getCoordinate();
            const float x = static_cast<float>(static_cast<double>(c.x()) - cx), y = static_cast<float>(static_cast<double>(c.y()) - cy),
                        z = static_cast<float>(static_cast<double>(c.z()) - cz);
            const auto base = static_cast<std::uint32_t>(xyz.size() / 3);
            for (int k = 0; k < 8; ++k) xyz.insert(xyz.end(), {x + ((k & 1) ? h : -h), y + ((k & 2) ? h : -h), z + ((k & 4) ? h : -h)});
            // Twelve triangles, counter-clockwise seen from outside.
            static const std::uint32_t faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                                       {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
            for (const auto& f : faces) idx.insert(idx.end(), {base + f[0], base + f[1], base + f[2]});
            for (int t = 0; t < 12; ++t) labels.push_back(1);
          }
          render::MeshView view;
          view.width = 960;
          view.height = 600;
          view.distance_m = 120;
          view.pitch_deg = 35;
          view.wireframe = false;
          auto img = render::render_mesh_view(xyz, idx, labels, view);
          if (!img) return void(outcome.exit_code = fail(img.error()));
          const fs::path out = dir / "dust_octree.png";
          if (auto st = render::write_png(out, *img); !st) return void(outcome.exit_code = fail(st.error()));
          report["pictures"].push_back(out.string());
          dust["octree_picture_voxels"] = n;
          if (!a->json) std::printf("   %s (%.0f occupied voxels of the snapshot at %.0f s)\n", out.c_str(), n, best->frame.time_s);
        }
      }
      // The deposit: the dust tile with the most mass, as a picture of g/m^2 per cell (log scale).
      {
        auto db = tdb::TerrainDb::open(world);
        if (!db) return void(outcome.exit_code = fail(db.error()));
        std::optional<dust::DustTile> most;
        tdb::TileId most_id{};
        double most_g = 0, total_g = 0;
        const double area = db->meta().spacing_x_m * db->meta().spacing_y_m;
        auto st = db->for_each_tile(tdb::Layer::kDust, 0u, [&](const tdb::TileInfo& tile_info) -> Status {
          auto blob = db->read_blob(tdb::Layer::kDust, tile_info.id);
          if (!blob) return blob.error();
          auto t = dust::decode_dust_tile(*blob);
          if (!t) return t.error();
          const double g = t->total_grams(area);
          total_g += g;
          if (g > most_g) most_g = g, most = std::move(*t), most_id = tile_info.id;
          return Status::Ok();
        });
        if (!st) return void(outcome.exit_code = fail(st.error()));
        dust["deposit_kg"] = total_g / 1e3;
        if (most) {
          float peak = 0;
          for (float v : most->grams_m2) peak = std::max(peak, v);
          render::Image img;
          const std::uint32_t scale = 3;
          img.width = most->cells_x * scale;
          img.height = most->cells_y * scale;
          img.rgb.assign(std::size_t{img.width} * img.height * 3, 0);
          for (std::uint32_t y = 0; y < img.height; ++y)
            for (std::uint32_t x = 0; x < img.width; ++x) {
              const std::uint32_t i = x / scale, j = most->cells_y - 1 - y / scale;  // north up
              const double g = static_cast<double>(most->grams_m2[std::size_t{j} * most->cells_x + i]);
              // 1e-4 of the peak .. the peak, on a log scale, from dark to the colour of sand.
              const double t = g > 0 ? std::clamp(1 + std::log10(g / static_cast<double>(peak)) / 4, 0.0, 1.0) : 0.0;
              std::uint8_t* px = &img.rgb[(std::size_t{y} * img.width + x) * 3];
              px[0] = static_cast<std::uint8_t>(30 + 200 * t);
              px[1] = static_cast<std::uint8_t>(30 + 170 * t);
              px[2] = static_cast<std::uint8_t>(40 + 100 * t);
            }
          const fs::path out = dir / "dust_deposit.png";
          if (auto w = render::write_png(out, img); !w) return void(outcome.exit_code = fail(w.error()));
          report["pictures"].push_back(out.string());
          dust["deposit_picture_tile"] = most_id.to_string();
          dust["deposit_peak_g_m2"] = peak;
          dust["deposit_peak_um"] = static_cast<double>(peak) * 1e-3 / most->density_kg_m3 * 1e6;
          if (!a->json)
            std::printf("   %s (tile %s: the deposit along the ruts, at most %.3g g/m^2 = %.3g um; %.2f kg settled in the world)\n", out.c_str(),
                        most_id.to_string().c_str(), static_cast<double>(peak), dust["deposit_peak_um"].get<double>(), total_g / 1e3);
        }
      }
      // The plume in the flythrough: a truck on sand ahead of the camera, its dust over the terrain.
      FlyOptions fly_dust;
      fly_dust.db = world.string();
      fly_dust.path = "trail";
      fly_dust.dust = true;
      fly_dust.dust_speed_mps = 15;
      fly_dust.wind_x_mps = 3;
      fly_dust.wind_y_mps = 1;
      fly_dust.fps = 10;
      fly_dust.frames = 80;
      fly_dust.width = 960;
      fly_dust.height = 600;
      fly_dust.out = (dir / "dust_fly").string();
      fly_dust.frames_to_write = 1;
      fly_dust.brute_force = false;
      fly_dust.progress = false;
      auto flown_dust = run_flythrough(fly_dust);
      if (!flown_dust) return void(outcome.exit_code = fail(flown_dust.error()));
      dust["fly"] = (*flown_dust)["dust"];
      if (!(*flown_dust)["frames_written"].empty()) {
        const fs::path out = dir / "dust_plume.png";
        std::error_code copy_ec;
        fs::copy_file((*flown_dust)["frames_written"][0].get<std::string>(), out, fs::copy_options::overwrite_existing, copy_ec);
        if (copy_ec) return void(outcome.exit_code = fail("cannot write " + out.string() + ": " + copy_ec.message()));
        report["pictures"].push_back(out.string());
        if (!a->json) std::printf("   %s (the plume behind a truck, %.0f voxels drawn)\n", out.c_str(), (*flown_dust)["dust"]["voxels_drawn_max"].get<double>());
      }
      report["dust"] = dust;
    }
    report["peak_rss_bytes"] = peak_rss_bytes();
    const fs::path report_path = dir / "report.json";
    std::ofstream(report_path) << report.dump(2) << "\n";
    if (a->json) print_json(report);
    else std::printf("== report: %s\n", report_path.c_str());
  });
}

}  // namespace furrow::cli
