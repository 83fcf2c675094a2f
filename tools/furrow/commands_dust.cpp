// furrow dust SNAPSHOT.ot...: concentration at a point and line of sight through the dust
// snapshots `furrow drive --dust --dust-out DIR` writes (one file per region; give every region
// a query may cross).

#include <cmath>
#include <filesystem>
#include <cstdio>
#include <limits>

#include "commands.h"
#include "furrow/dust/plume.h"

namespace furrow::cli {
namespace {

Result<dust::Vec3d> parse_point(const std::string& text, const char* what) {
  dust::Vec3d p;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &p.x, &p.y, &p.z, &tail) != 3 || !std::isfinite(p.x) || !std::isfinite(p.y) ||
      !std::isfinite(p.z))
    return invalid(std::string(what) + " must be X,Y,Z in metres (the world's local frame), not '" + text.substr(0, 60) + "'");
  return p;
}

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

Result<std::pair<double, double>> parse_wind(const std::string& text) {
  double vx = 0, vy = 0;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%lf,%lf%c", &vx, &vy, &tail) != 2 || !std::isfinite(vx) || !std::isfinite(vy))
    return invalid("--wind must be VX,VY in m/s, not '" + text.substr(0, 60) + "'");
  if (std::hypot(vx, vy) > 60) return invalid("--wind must be at most 60 m/s");
  return std::pair{vx, vy};
}

void add_dust_command(CLI::App& app, Outcome& outcome) {
  struct Args {
    std::vector<std::string> snapshots;
    std::string at, los;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("dust", "Concentration and line of sight through dust snapshots (.ot) written by drive --dust");
  cmd->add_option("SNAPSHOT", a->snapshots, "Snapshot .ot files (one per region; a query may cross several)")->required();
  cmd->add_option("--at", a->at, "X,Y,Z: the concentration there [mg/m^3]");
  cmd->add_option("--los", a->los, "X1,Y1,Z1:X2,Y2,Z2: optical depth, transmittance and visibility along the segment");
  cmd->add_flag("--json", a->json, "Print as JSON");
  cmd->callback([a, &outcome] {
    auto run = [&]() -> Result<nlohmann::json> {
      if (a->at.empty() == a->los.empty()) return invalid("give one of --at X,Y,Z or --los X1,Y1,Z1:X2,Y2,Z2");
      std::vector<dust::Snapshot> snaps;
      std::vector<dust::TreeView> views;
      for (const auto& path : a->snapshots) {
        // A .bt: checked, then sent to its .ot (the occupancy file holds no concentrations).
        if (std::filesystem::path(path).extension() == ".bt") {
          if (auto frame = dust::check_bt(path); !frame) return frame.error();
          return invalid(path + " holds occupancy only (a .bt): concentrations are in the .ot written beside it");
        }
        auto s = dust::read_ot(path);
        if (!s) return s.error();
        snaps.push_back(std::move(*s));
      }
      if (snaps.empty()) return invalid("give a snapshot");
      const double time_s = snaps[0].frame.time_s;
      for (const auto& s : snaps) {
        if (s.frame.time_s != time_s) return invalid("the snapshots are of different times (" + number(time_s) + " and " + number(s.frame.time_s) + " s)");
        views.push_back({s.tree.get(), {s.frame.origin_x, s.frame.origin_y, s.frame.origin_z}, s.frame.block_m});
      }
      // Each place once: a region given twice (the same file, or a copy) counted its dust twice.
      for (std::size_t i = 0; i < snaps.size(); ++i)
        for (std::size_t k = 0; k < i; ++k) {
          const auto &f = snaps[i].frame, &g = snaps[k].frame;
          const double reach = 0.5 * (f.block_m + g.block_m);
          if (std::abs(f.origin_x - g.origin_x) < reach && std::abs(f.origin_y - g.origin_y) < reach)
            return invalid(a->snapshots[k] + " and " + a->snapshots[i] + " cover the same ground (the same region twice?): give each region once");
        }
      nlohmann::json j = {{"time_s", time_s}, {"snapshots", a->snapshots.size()}};
      if (!a->at.empty()) {
        auto p = parse_point(a->at, "--at");
        if (!p) return p.error();
        bool inside = false;
        const dust::DustNode* n = dust::voxel_at(views, *p, &inside);
        if (!inside) return invalid("point (" + a->at + ") is outside every snapshot's region");
        j["point_m"] = {p->x, p->y, p->z};
        j["concentration_mg_m3"] = n ? static_cast<double>(n->concentration_mg_m3()) : 0.0;
        j["extinction_per_m"] = n ? static_cast<double>(n->extinction_per_m()) : 0.0;
        j["occupied"] = n ? snaps[0].tree->isNodeOccupied(n) : false;
        return j;
      }
      const auto colon = a->los.find(':');
      if (colon == std::string::npos) return invalid("--los must be X1,Y1,Z1:X2,Y2,Z2");
      auto p1 = parse_point(a->los.substr(0, colon), "--los start");
      if (!p1) return p1.error();
      auto p2 = parse_point(a->los.substr(colon + 1), "--los end");
      if (!p2) return p2.error();
      for (const dust::Vec3d& p : {*p1, *p2})
        if (!dust::view_at(views, p.x, p.y)) return invalid("point (" + std::to_string(p.x) + ", " + std::to_string(p.y) + ") is outside every snapshot's region");
      const dust::LineOfSight los = dust::line_of_sight(views, *p1, *p2);
      j["from_m"] = {p1->x, p1->y, p1->z};
      j["to_m"] = {p2->x, p2->y, p2->z};
      j["length_m"] = los.length_m;
      j["optical_depth"] = los.optical_depth;
      j["transmittance"] = los.transmittance;
      j["visibility_m"] = number_or_null(los.visibility_m);  // null: the segment is clear of dust
      return j;
    };
    auto j = run();
    if (!j) return void(outcome.exit_code = fail(j.error()));
    if (a->json) return print_json(*j);
    if (j->contains("concentration_mg_m3")) std::printf("%.6g mg/m^3\n", (*j)["concentration_mg_m3"].get<double>());
    else std::printf("optical depth %.6g, transmittance %.6g, visibility %s m\n", (*j)["optical_depth"].get<double>(),
                     (*j)["transmittance"].get<double>(), (*j)["visibility_m"].is_null() ? "unlimited" : std::to_string((*j)["visibility_m"].get<double>()).c_str());
  });
}

}  // namespace furrow::cli
