// furrow stitch TERRAIN.obj QUADS.json OUT.obj: the CPU stitcher on its own, on any triangle mesh
// that is a height field over the xy-plane (see src/tracks/include/furrow/tracks/stitch.h).

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>

#include "commands.h"
#include "furrow/tracks/mesh_check.h"
#include "furrow/tracks/mesh_io.h"
#include "furrow/tracks/stitch.h"

namespace furrow::cli {
namespace {

struct StitchArgs {
  std::string terrain, quads, out, check = "fast";
  double resolution_m = 0.05;
  bool json = false, clip = false;
};

Result<std::vector<std::pair<tracks::PatchQuad, double>>> read_quads(const std::string& path) {
  std::ifstream f(path);
  if (!f) return make_error(ErrorCode::kNotFound, "cannot read '" + path + "': no such file");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(f);
  } catch (const nlohmann::json::parse_error& e) {
    return make_error(ErrorCode::kCorrupt, "'" + path + "' is not valid JSON: " + e.what());
  }
  if (!j.is_object() || !j.contains("quads") || !j["quads"].is_array())
    return make_error(ErrorCode::kCorrupt, "'" + path + "' must be {\"quads\": [{\"corners\": [[x, y] x4], \"depth\": d}, ...]}");
  if (j["quads"].size() > 10'000'000) return make_error(ErrorCode::kInvalidArgument, "'" + path + "' holds more than 10 million quads");
  std::vector<std::pair<tracks::PatchQuad, double>> out;
  for (std::size_t i = 0; i < j["quads"].size(); ++i) {
    const auto& q = j["quads"][i];
    const std::string name = "quad " + std::to_string(i);
    if (!q.is_object() || !q.contains("corners") || !q["corners"].is_array() || q["corners"].size() != 4)
      return make_error(ErrorCode::kCorrupt, name + " must have \"corners\": four [x, y] pairs");
    if (!q.contains("depth") || !q["depth"].is_number())
      return make_error(ErrorCode::kCorrupt, name + " must have a numeric \"depth\" in metres");
    tracks::PatchQuad pq;
    for (std::size_t k = 0; k < 4; ++k) {
      const auto& c = q["corners"][k];
      if (!c.is_array() || c.size() != 2 || !c[0].is_number() || !c[1].is_number())
        return make_error(ErrorCode::kCorrupt, name + " corner " + std::to_string(k) + " must be [x, y]");
      pq.corners[k] = {c[0].get<double>(), c[1].get<double>()};
      if (!std::isfinite(pq.corners[k].x) || !std::isfinite(pq.corners[k].y))
        return make_error(ErrorCode::kInvalidArgument, name + " corner " + std::to_string(k) + " is not a finite number");
    }
    const double depth = q["depth"].get<double>();
    if (!std::isfinite(depth) || depth < 0 || depth > 100)
      return make_error(ErrorCode::kInvalidArgument, name + " depth must be between 0 and 100 m");
    if (tracks::signed_area(pq) < 0)
      return make_error(ErrorCode::kInvalidArgument, name + " is clockwise seen from above (corners must run counter-clockwise)");
    if (!tracks::is_convex_ccw(pq)) return make_error(ErrorCode::kInvalidArgument, name + " is not convex (or has three corners on a line)");
    out.emplace_back(pq, depth);
  }
  return out;
}

int run_stitch(const StitchArgs& a) {
  if (!(a.resolution_m > 0) || !std::isfinite(a.resolution_m) || a.resolution_m > 1e4)
    return fail("--resolution must be a positive length in metres");
  if (a.check != "fast" && a.check != "cgal" && a.check != "none") return fail("--check must be fast, cgal or none");
  if (tracks::exporter_for(a.out).empty()) return fail("cannot write '" + a.out + "': use .obj, .ply, .gltf, .glb or .stl");
  auto terrain = tracks::read_mesh(a.terrain);
  if (!terrain) return fail(terrain.error());
  auto quads = read_quads(a.quads);
  if (!quads) return fail(quads.error());
  std::vector<tracks::PatchField> fields;
  fields.reserve(quads->size());
  std::vector<tracks::Patch> patches;
  patches.reserve(quads->size());
  for (const auto& [q, depth] : *quads) fields.push_back(tracks::plain_rut_field(q, depth));
  for (const auto& f : fields) {
    tracks::Patch p;
    p.field = &f;
    p.polygon.resize(4);
    for (std::size_t k = 0; k < 4; ++k) p.polygon[k] = f.quad.corners[k];
    patches.push_back(std::move(p));
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto r = tracks::stitch(*terrain, patches, {a.resolution_m, a.clip});
  const double stitch_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!r) return fail(r.error().message.starts_with("patch ") ? "quad " + r.error().message.substr(6) : r.error().message);
  // What is written is 32-bit floats (assimp): check that mesh, not the double one.
  tracks::TriMesh written = r->mesh;
  for (auto& v : written.vertices) {
    v.x = static_cast<float>(v.x);
    v.y = static_cast<float>(v.y);
    v.z = static_cast<float>(v.z);
  }
  const auto border = tracks::border_edges(*terrain);
  double check_ms = 0;
  std::string check_result = "skipped";
  if (a.check != "none") {
    const auto c0 = std::chrono::steady_clock::now();
    tracks::MeshReport rep = tracks::check_height_field(written, border);
    if (rep.ok && a.check == "cgal") {
      double area = 0;
      for (const auto& s : border) area += 0.5 * (s.a.x * s.b.y - s.b.x * s.a.y);
      rep = tracks::cgal_check(written, area);
    }
    check_ms = 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();
    if (!rep.ok) return fail("the stitched mesh failed the " + a.check + " check: " + rep.message);
    check_result = "passed";
  }
  if (auto st = tracks::write_mesh(written, a.out); !st) return fail(st.error());
  const auto& s = r->stats;
  nlohmann::json j = {{"quads", s.patches},
                      {"triangles_in", s.triangles_in},
                      {"triangles_out", written.triangles.size()},
                      {"triangles_cut", s.triangles_cut},
                      {"patch_triangles", s.patch_triangles},
                      {"remainder_triangles", s.remainder_triangles},
                      {"seam_vertices", s.seam_vertices},
                      {"stitch_ms", stitch_s * 1e3},
                      {"quads_per_s", stitch_s > 0 ? static_cast<double>(s.patches) / stitch_s : 0.0},
                      {"check", a.check},
                      {"check_result", check_result},
                      {"check_ms", check_ms},
                      {"out", a.out}};
  if (a.json) {
    print_json(j);
  } else {
    std::printf("stitched %llu quads into %llu terrain triangles: %zu triangles (%llu in the patches) in %.1f ms; %s check %s\n",
                static_cast<unsigned long long>(s.patches), static_cast<unsigned long long>(s.triangles_in), written.triangles.size(),
                static_cast<unsigned long long>(s.patch_triangles), stitch_s * 1e3, a.check.c_str(), check_result.c_str());
  }
  return 0;
}

}  // namespace

void add_stitch_command(CLI::App& app, Outcome& outcome) {
  auto a = std::make_shared<StitchArgs>();
  CLI::App* cmd = app.add_subcommand("stitch", "Stitch track quads into a terrain mesh (CPU stitcher), write the whole mesh");
  cmd->add_option("TERRAIN", a->terrain, "Terrain mesh (OBJ, PLY, glTF...): a height field over the xy-plane")->required();
  cmd->add_option("QUADS", a->quads, "QUADS.json: {\"quads\": [{\"corners\": [[x,y] x4, counter-clockwise], \"depth\": m}]}")->required();
  cmd->add_option("OUT", a->out, "Output mesh: .obj, .ply, .gltf, .glb or .stl")->required();
  cmd->add_option("--resolution", a->resolution_m, "Longest edge in the patches [m]")->capture_default_str();
  cmd->add_option("--check", a->check, "Check before writing: fast (height-field proof), cgal (also CGAL's tests), none")
      ->capture_default_str();
  cmd->add_flag("--clip", a->clip, "Cut quads at the mesh's border instead of refusing them");
  cmd->add_flag("--json", a->json, "Print figures as JSON");
  cmd->callback([a, &outcome] { outcome.exit_code = run_stitch(*a); });
}

}  // namespace furrow::cli
