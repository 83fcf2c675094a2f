// furrow demo: the main job end to end on a small synthetic world. Each part of furrow that
// works adds its step here, so the demo always shows everything that works.

#include <chrono>
#include <filesystem>
#include <cmath>
#include <fstream>
#include <optional>
#include <tuple>

#include "commands.h"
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
    report["peak_rss_bytes"] = peak_rss_bytes();
    const fs::path report_path = dir / "report.json";
    std::ofstream(report_path) << report.dump(2) << "\n";
    if (a->json) print_json(report);
    else std::printf("== report: %s\n", report_path.c_str());
  });
}

}  // namespace furrow::cli
