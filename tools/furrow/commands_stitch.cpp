// furrow stitch TERRAIN.obj QUADS.json OUT.obj: the CPU stitcher on its own, on any triangle mesh
// that is a height field over the xy-plane (see src/tracks/include/furrow/tracks/stitch.h).

#include <chrono>
#include <filesystem>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>

#include "commands.h"
#include "furrow/render/context.h"
#include "furrow/render/image.h"
#include "furrow/render/mesh_view.h"
#include "furrow/tracks/mesh_check.h"
#include "furrow/tracks/mesh_io.h"
#include "furrow/tracks/stitch.h"

namespace furrow::cli {
namespace {

struct StitchArgs {
  std::string terrain, quads, out, check = "fast", picture;
  double picture_z = 1;
  double resolution_m = 0.05;
  bool json = false, clip = false;
};

Result<std::vector<std::pair<tracks::PatchQuad, double>>> read_quads(const std::string& path) {
  if (auto st = check_input_file(path, true); !st) return make_error(st.error().code, "cannot read quads " + st.error().message);
  std::ifstream f(path);
  if (!f) return make_error(ErrorCode::kIo, "cannot read quads " + path + ": " + std::strerror(errno));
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

// Loops of a border given as directed edges (each vertex once in, once out).
std::size_t border_loops(const std::vector<tracks::Segment2>& border) {
  std::map<std::pair<double, double>, std::pair<double, double>> next;
  for (const auto& s : border) next[{s.a.x, s.a.y}] = {s.b.x, s.b.y};
  std::size_t loops = 0;
  while (!next.empty()) {
    auto at = next.begin()->first;
    for (std::size_t guard = 0; guard <= border.size(); ++guard) {
      auto it = next.find(at);
      if (it == next.end()) break;
      at = it->second;
      next.erase(it);
    }
    ++loops;
  }
  return loops;
}

int run_stitch(const StitchArgs& a) {
  if (!(a.resolution_m > 0) || !std::isfinite(a.resolution_m) || a.resolution_m > 1e4)
    return fail("--resolution must be a positive length in metres");
  if (a.check != "fast" && a.check != "cgal" && a.check != "none") return fail("--check must be fast, cgal or none");
  if (!(a.picture_z > 0) || !std::isfinite(a.picture_z) || a.picture_z > 1000) return fail("--picture-z-scale must be positive");
  if (tracks::exporter_for(a.out).empty()) return fail("cannot write '" + a.out + "': use .obj, .ply, .gltf, .glb or .stl");
  {
    std::error_code ec;
    for (const std::string& in : {a.terrain, a.quads})
      if (std::filesystem::equivalent(a.out, in, ec)) return fail(a.out + " is an input of this command: name another file to write");
  }
  auto terrain = tracks::read_mesh(a.terrain);
  if (!terrain) return fail(terrain.error());
  auto quads = read_quads(a.quads);
  if (!quads) return fail(quads.error());
  std::vector<tracks::PatchField> fields;
  fields.reserve(quads->size());
  std::vector<tracks::Patch> patches;
  patches.reserve(quads->size());
  // Quads that continue each other (one's front edge is the next one's back edge) form a chain:
  // the rut runs on through the shared edge instead of tapering to the surface at every quad.
  std::map<std::array<double, 4>, std::size_t> back_edges;
  for (std::size_t i = 0; i < quads->size(); ++i) {
    const auto& c = (*quads)[i].first.corners;
    back_edges.emplace(std::array<double, 4>{c[0].x, c[0].y, c[1].x, c[1].y}, i);
  }
  std::vector<tracks::PatchOptions> opts(quads->size());
  for (std::size_t i = 0; i < quads->size(); ++i) {
    const auto& c = (*quads)[i].first.corners;
    auto it = back_edges.find({c[3].x, c[3].y, c[2].x, c[2].y});
    if (it != back_edges.end() && it->second != i) opts[i].taper_front = false, opts[it->second].taper_back = false;
  }
  for (std::size_t i = 0; i < quads->size(); ++i) fields.push_back(tracks::plain_rut_field((*quads)[i].first, (*quads)[i].second, opts[i]));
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
    v.x = tracks::float_rounded(v.x);
    v.y = tracks::float_rounded(v.y);
    v.z = tracks::float_rounded(v.z);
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
      rep = tracks::cgal_check(written, area, tracks::check_height_field(*terrain, border).ok ? border_loops(border) : 0);
    }
    check_ms = 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();
    if (!rep.ok) return fail("the stitched mesh failed the " + a.check + " check: " + rep.message);
    check_result = "passed";
  }
  if (auto st = tracks::write_mesh(written, a.out); !st) return fail(st.error());
  if (!a.picture.empty()) {
    // The quads' neighbourhood, from above at an angle, in wireframe over the shaded mesh.
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (const auto& [q, d] : *quads)
      for (const auto& c : q.corners) x0 = std::min(x0, c.x), y0 = std::min(y0, c.y), x1 = std::max(x1, c.x), y1 = std::max(y1, c.y);
    if (quads->empty()) x0 = y0 = 0, x1 = y1 = 1;
    const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
    const double cz = r->mesh.vertices.empty() ? 0 : r->mesh.vertices[0].z;
    std::vector<float> xyz;
    xyz.reserve(r->mesh.vertices.size() * 3);
    double zsum = 0;
    std::size_t zn = 0;
    for (const auto& v : r->mesh.vertices) {
      xyz.insert(xyz.end(), {static_cast<float>(v.x - cx), static_cast<float>(v.y - cy), static_cast<float>(v.z - cz)});
      if (v.x >= x0 && v.x <= x1 && v.y >= y0 && v.y <= y1) zsum += v.z - cz, ++zn;
    }
    std::vector<std::uint32_t> idx;
    idx.reserve(r->mesh.triangles.size() * 3);
    for (const auto& t : r->mesh.triangles) idx.insert(idx.end(), t.begin(), t.end());
    render::MeshView view;
    view.focus_z = zn ? zsum / static_cast<double>(zn) : 0;
    view.distance_m = std::max(1.0, 0.75 * std::hypot(x1 - x0, y1 - y0));
    view.z_exaggeration = a.picture_z;
    auto ctx = render::GlContext::create_headless();
    if (!ctx) return fail("cannot draw --picture: " + ctx.error().message);
    auto img = render::render_mesh_view(xyz, idx, r->is_patch, view);
    if (!img) return fail("cannot draw --picture: " + img.error().message);
    if (auto st = render::write_png(a.picture, *img); !st) return fail(st.error());
  }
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
  cmd->add_option("--picture", a->picture, "Also draw the stitched quads' neighbourhood in wireframe to this PNG (EGL)");
  cmd->add_option("--picture-z-scale", a->picture_z, "Vertical exaggeration of the picture")->capture_default_str();
  cmd->add_flag("--clip", a->clip, "Cut quads at the mesh's border instead of refusing them");
  cmd->add_flag("--json", a->json, "Print figures as JSON");
  cmd->callback([a, &outcome] { outcome.exit_code = run_stitch(*a); });
}

}  // namespace furrow::cli
