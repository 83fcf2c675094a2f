// The furrow program as scripts see it (ARCHITECTURE.md, the command-line contract): every
// subcommand has --help; --json prints the figures the issue names; bad input of every kind
// gives a non-zero exit, exactly one line on stderr, no crash, and a good world stays good.
//
// Runs the real binary (FURROW_BINARY) through /bin/sh with stdout and stderr in files.

#include <cpl_conv.h>
#include <gdal.h>
#include <ogr_srs_api.h>
#include <sqlite3.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "camera_path.h"
#include "export_support.h"
#include "layers_support.h"
#include "ramp_world.h"
#include "track_refusals.h"
#include "test_support.h"
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>
#include <cctype>
#include <cmath>
#include <numbers>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "furrow/render/image.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/terramechanics/wheel.h"
#include "furrow/ocean/ocean_tile.h"
#include "furrow/preprocess/synth.h"
#include "furrow/dust/deposit.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/height_codec.h"
#include "furrow/terrain_db/verify.h"
#include "furrow/tracks/mesh_check.h"
#include "furrow/tracks/mesh_io.h"
#include "furrow/tracks/tile_export.h"
#include "furrow/tracks/track_tile.h"
#include "pg_server.h"

#ifndef FURROW_BINARY
#error "FURROW_BINARY must name the furrow executable"
#endif

namespace {

namespace fs = std::filesystem;
using namespace furrow;
using nlohmann::json;

// ---- tolerances -------------------------------------------------------------------------------
constexpr double kTextHeightTol = 5e-5;  // `furrow height` prints %.4f
constexpr int kFirstSignalExit = 128;    // a shell reports death by signal N as 128 + N

// ---- temp directories and files ---------------------------------------------------------------
using furrow::test::TempDir;

std::string read_file(const fs::path& p) {
  std::error_code ec;
  const auto n = fs::file_size(p, ec);
  if (ec) return {};
  std::ifstream in(p, std::ios::binary);
  std::string s(static_cast<std::size_t>(n), '\0');
  in.read(s.data(), static_cast<std::streamsize>(s.size()));
  return s;
}

// A world file and its WAL, so a copy is the same world.
void copy_world(const fs::path& from, const fs::path& to) {
  fs::copy_file(from, to, fs::copy_options::overwrite_existing);
  if (fs::exists(from.string() + "-wal"))
    fs::copy_file(from.string() + "-wal", to.string() + "-wal", fs::copy_options::overwrite_existing);
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// ---- running the program ----------------------------------------------------------------------
struct RunResult {
  std::string command;
  int code = -1;  // exit status, or 128 + signal
  std::string out, err;
};

std::ostream& operator<<(std::ostream& os, const RunResult& r) {
  return os << "$ " << r.command << "\n  exit " << r.code << "\n  stdout: " << r.out.substr(0, 2000) << "\n  stderr: " << r.err;
}

RunResult run_shell(const std::string& command, const fs::path& dir) {
  static std::atomic<int> n{0};
  const int k = n++;
  const fs::path out = dir / ("stdout." + std::to_string(k)), err = dir / ("stderr." + std::to_string(k));
  const std::string full = command + " </dev/null >" + shell_quote(out.string()) + " 2>" + shell_quote(err.string());
  const int status = std::system(full.c_str());
  RunResult r;
  r.command = command;
  if (status != -1 && WIFEXITED(status)) r.code = WEXITSTATUS(status);
  else if (status != -1 && WIFSIGNALED(status)) r.code = kFirstSignalExit + WTERMSIG(status);
  r.out = read_file(out);
  r.err = read_file(err);
  std::error_code ec;
  fs::remove(out, ec);
  fs::remove(err, ec);
  return r;
}

RunResult furrow_cmd(const std::string& args, const fs::path& dir) { return run_shell(shell_quote(FURROW_BINARY) + " " + args, dir); }

// Commands that open a GL context: Mesa's llvmpipe leaks its JIT allocations at exit (their
// stacks point into the unloaded driver), so LeakSanitizer is off for these commands only.
RunResult furrow_gl_cmd(const std::string& args, const fs::path& dir) {
  return run_shell("ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 " + shell_quote(FURROW_BINARY) + " " + args, dir);
}

json parse_json(const RunResult& r) {
  json j = json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << "stdout is not one JSON object\n" << r;
  EXPECT_TRUE(j.is_object()) << r;
  return j;
}

::testing::AssertionResult one_line(const std::string& err) {
  if (err.empty()) return ::testing::AssertionFailure() << "stderr is empty";
  const auto lines = std::count(err.begin(), err.end(), '\n');
  if (lines != 1 || err.back() != '\n')
    return ::testing::AssertionFailure() << "stderr has " << lines << " line breaks, expected exactly one line:\n" << err;
  return ::testing::AssertionSuccess();
}

// A failure as the contract says: non-zero, not a crash, exactly one line on stderr.
::testing::AssertionResult clean_failure(const RunResult& r) {
  if (r.code == 0) return ::testing::AssertionFailure() << "succeeded\n" << r;
  if (r.code < 0 || r.code >= kFirstSignalExit) return ::testing::AssertionFailure() << "crashed or was killed\n" << r;
  if (auto ol = one_line(r.err); !ol) return ::testing::AssertionFailure() << ol.message() << "\n" << r;
  return ::testing::AssertionSuccess();
}

::testing::AssertionResult verifies(const fs::path& p) {
  tdb::VerifyOptions o;
  o.layers = &test::world_layers();
  auto r = tdb::verify_world(p, o);
  if (!r) return ::testing::AssertionFailure() << p << ": " << r.error().message;
  if (!r->ok) {
    auto f = ::testing::AssertionFailure() << p << " does not verify";
    for (const auto& e : r->errors) f << "\n  " << e;
    return f;
  }
  return ::testing::AssertionSuccess();
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::uint64_t tile_total(tdb::TerrainDb& db) {
  std::uint64_t total = 0;
  for (std::uint32_t l = 0; l < db.meta().levels; ++l) total += db.grid(l).tile_count();
  return total;
}

// A good 600 x 600 world made in-process, its bytes remembered so that each test can show it
// was left alone.
class Cli : public ::testing::Test {
 protected:
  static constexpr std::uint32_t kSize = 600;

  void SetUp() override {
    good_ = dir_ / "good.furrow";
    pre::SynthParams p;
    p.size = kSize;
    p.seed = 4;
    pre::SynthOptions o;
    o.threads = 2;
    auto r = pre::synth_world(good_, p, o);
    ASSERT_TRUE(r) << r.error().message;
    good_bytes_ = read_file(good_);
    ASSERT_FALSE(good_bytes_.empty());
  }

  void expect_good_untouched() {
    EXPECT_TRUE(read_file(good_) == good_bytes_) << "the good world's file changed";
    EXPECT_TRUE(verifies(good_));
  }

  RunResult furrow(const std::string& args) { return furrow_cmd(args, dir_.path()); }

  TempDir dir_;
  fs::path good_;
  std::string good_bytes_;
};

// =============================================================================================
// --help everywhere
// =============================================================================================

class Help : public ::testing::TestWithParam<const char*> {};

TEST_P(Help, ReturnsZeroAndPrintsUsage) {
  TempDir dir;
  const RunResult r = furrow_cmd(GetParam(), dir.path());
  EXPECT_EQ(r.code, 0) << r;
  EXPECT_NE(lower(r.out).find("usage"), std::string::npos) << r;
  EXPECT_TRUE(r.err.empty()) << r;
}

INSTANTIATE_TEST_SUITE_P(Table, Help,
                         ::testing::Values("--help", "db --help", "db synth --help", "db import --help", "db info --help",
                                           "db verify --help", "db export --help", "height --help", "demo --help",
                                           "fly --help", "stitch --help", "drive --help", "db soil --help", "db mesh --help"),
                         [](const auto& p) {
                           std::string n = p.param;
                           std::string out;
                           for (char c : n) out += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
                           return out;
                         });

// =============================================================================================
// figures as JSON
// =============================================================================================

void expect_info_keys(const json& j) {
  for (const char* key : {"width", "height", "spacing_m", "levels", "tile_size", "quantum_m", "sea_level_m", "tiles", "file_bytes"})
    EXPECT_TRUE(j.contains(key)) << "missing key " << key << " in " << j.dump();
  ASSERT_TRUE(j.contains("tiles") && j["tiles"].is_object()) << j.dump();
  for (const char* kind : {"terrain", "ocean", "coast"}) EXPECT_TRUE(j["tiles"].contains(kind)) << "tiles has no " << kind;
}

// The figures against the world itself.
void expect_info_matches(const json& j, const fs::path& path) {
  expect_info_keys(j);
  auto db = tdb::TerrainDb::open(path);
  ASSERT_TRUE(db) << db.error().message;
  const auto& m = db->meta();
  EXPECT_EQ(j["width"].get<std::uint32_t>(), m.width);
  EXPECT_EQ(j["height"].get<std::uint32_t>(), m.height);
  EXPECT_DOUBLE_EQ(j["spacing_m"].get<double>(), m.spacing_x_m);
  EXPECT_EQ(j["levels"].get<std::uint32_t>(), m.levels);
  EXPECT_EQ(j["tile_size"].get<std::uint32_t>(), m.tile_size);
  EXPECT_DOUBLE_EQ(j["quantum_m"].get<double>(), m.quantum_m);
  EXPECT_DOUBLE_EQ(j["sea_level_m"].get<double>(), m.sea_level_m);
  auto counts = db->count_tiles(tdb::Layer::kHeight);
  ASSERT_TRUE(counts);
  EXPECT_EQ(j["tiles"]["terrain"].get<std::uint64_t>(), counts->terrain);
  EXPECT_EQ(j["tiles"]["ocean"].get<std::uint64_t>(), counts->ocean);
  EXPECT_EQ(j["tiles"]["coast"].get<std::uint64_t>(), counts->coast);
  EXPECT_EQ(counts->total(), tile_total(*db));
  EXPECT_EQ(j["file_bytes"].get<std::uint64_t>(), fs::file_size(path));
}

struct SynthJsonCase {
  const char* name;
  const char* options;
  double spacing_m, sea_level_m;
};
void PrintTo(const SynthJsonCase& c, std::ostream* os) { *os << c.name; }

class SynthJson : public ::testing::TestWithParam<SynthJsonCase> {};

TEST_P(SynthJson, PrintsTheInfoFigures) {
  const SynthJsonCase& c = GetParam();
  TempDir dir;
  const fs::path out = dir / "s.furrow";
  const RunResult r = furrow_cmd("db synth " + shell_quote(out.string()) + " --size 600 --json " + c.options, dir.path());
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_TRUE(r.err.empty()) << r;
  const json j = parse_json(r);
  expect_info_matches(j, out);
  EXPECT_EQ(j["width"].get<int>(), 600);
  EXPECT_EQ(j["height"].get<int>(), 600);
  EXPECT_EQ(j["levels"].get<int>(), 3);  // 600 -> 300 -> 150 samples
  EXPECT_EQ(j["tile_size"].get<int>(), 256);
  EXPECT_DOUBLE_EQ(j["quantum_m"].get<double>(), 0.01);
  EXPECT_DOUBLE_EQ(j["spacing_m"].get<double>(), c.spacing_m);
  EXPECT_DOUBLE_EQ(j["sea_level_m"].get<double>(), c.sea_level_m);
  const auto& t = j["tiles"];
  EXPECT_EQ(t["terrain"].get<std::uint64_t>() + t["ocean"].get<std::uint64_t>() + t["coast"].get<std::uint64_t>(), 9u + 4u + 1u);
  EXPECT_TRUE(verifies(out));
}

INSTANTIATE_TEST_SUITE_P(Table, SynthJson,
                         ::testing::Values(SynthJsonCase{"defaults", "", 2.0, 0.0},
                                           SynthJsonCase{"options", "--spacing 4 --seed 3 --sea-level 5", 4.0, 5.0}),
                         [](const auto& p) { return std::string(p.param.name); });

TEST_F(Cli, InfoJsonHasTheFiguresWithTheWorldsValues) {
  const RunResult r = furrow("db info " + shell_quote(good_.string()) + " --json");
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_TRUE(r.err.empty()) << r;
  expect_info_matches(parse_json(r), good_);
  const RunResult text = furrow("db info " + shell_quote(good_.string()));
  EXPECT_EQ(text.code, 0) << text;
  EXPECT_NE(text.out.find("600 x 600"), std::string::npos) << text;
  expect_good_untouched();
}

TEST_F(Cli, VerifyJsonSaysOkAndCountsEveryTile) {
  const RunResult r = furrow("db verify " + shell_quote(good_.string()) + " --json");
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_TRUE(r.err.empty()) << r;
  const json j = parse_json(r);
  ASSERT_TRUE(j.contains("ok") && j.contains("tiles_checked") && j.contains("errors")) << j.dump();
  EXPECT_TRUE(j["ok"].get<bool>());
  auto db = tdb::TerrainDb::open(good_);
  ASSERT_TRUE(db);
  EXPECT_EQ(j["tiles_checked"].get<std::uint64_t>(), tile_total(*db));
  EXPECT_EQ(j["tiles_checked"].get<std::uint64_t>(), 14u);
  EXPECT_TRUE(j["errors"].is_array() && j["errors"].empty()) << j.dump();
}

TEST_F(Cli, HeightJsonIsTheDatabasesHeight) {
  auto db = tdb::TerrainDb::open(good_);
  ASSERT_TRUE(db);
  // Between samples (interpolated) and on a sample (exactly the stored sample).
  struct Point { double x, y; };
  for (const Point p : {Point{123.4, 567.8}, Point{1001.1, 13.7}, Point{0.0, 0.0}, Point{1198.0, 1198.0}}) {
    auto want = db->height_at(p.x, p.y);
    ASSERT_TRUE(want) << want.error().message;
    const std::string xy = std::to_string(p.x) + " " + std::to_string(p.y);
    const RunResult r = furrow("height " + shell_quote(good_.string()) + " " + xy + " --json");
    ASSERT_EQ(r.code, 0) << r;
    const json j = parse_json(r);
    ASSERT_TRUE(j.contains("height_m")) << j.dump();
    EXPECT_DOUBLE_EQ(j["height_m"].get<double>(), *want) << "at " << xy;
    const RunResult text = furrow("height " + shell_quote(good_.string()) + " " + xy);
    ASSERT_EQ(text.code, 0) << text;
    EXPECT_NEAR(std::stod(text.out), *want, kTextHeightTol) << text;
  }
  constexpr std::uint32_t kI = 300, kJ = 200;  // tile 0/1/0, local sample (44, 200)
  const double spacing = db->meta().spacing_x_m;
  auto tile = db->read_height({0, 1, 0});
  ASSERT_TRUE(tile);
  const double sample = tile->height_m(kI - 256, kJ);
  const RunResult r = furrow("height " + shell_quote(good_.string()) + " " + std::to_string(kI * spacing) + " " +
                       std::to_string(kJ * spacing) + " --json");
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_DOUBLE_EQ(parse_json(r)["height_m"].get<double>(), sample);
}

// =============================================================================================
// bad input, as a table
// =============================================================================================

// What is done to {bad} before the command runs.
enum class Damage { kNone, kMissing, kTruncatedHalf, kTruncated100, kVersion99, kVersion0, kForeignSqlite, kTextFile };

struct BadCliCase {
  const char* name;
  Damage damage;
  const char* args;          // {good}, {bad} and {dir} are replaced by quoted paths
  const char* stderr_has;    // a piece of the message ("" for any)
  const char* not_created;   // a file (under {dir}) the failed command must not leave, or ""
};
void PrintTo(const BadCliCase& c, std::ostream* os) { *os << c.name; }

void set_user_version(const fs::path& p, int version) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open_v2(p.c_str(), &db, SQLITE_OPEN_READWRITE, nullptr), SQLITE_OK);
  const std::string sql = "PRAGMA user_version=" + std::to_string(version);
  EXPECT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
  sqlite3_close(db);
}

void damage(Damage d, const fs::path& good, const fs::path& bad) {
  switch (d) {
    case Damage::kNone:
    case Damage::kMissing: return;
    case Damage::kTruncatedHalf:
    case Damage::kTruncated100:
      copy_world(good, bad);
      ASSERT_FALSE(fs::exists(bad.string() + "-wal") && fs::file_size(bad.string() + "-wal") > 0);
      fs::resize_file(bad, d == Damage::kTruncated100 ? 100 : fs::file_size(bad) / 2);
      return;
    case Damage::kVersion99:
    case Damage::kVersion0:
      copy_world(good, bad);
      set_user_version(bad, d == Damage::kVersion99 ? 99 : 0);
      return;
    case Damage::kForeignSqlite: {
      sqlite3* db = nullptr;
      ASSERT_EQ(sqlite3_open_v2(bad.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr), SQLITE_OK);
      EXPECT_EQ(sqlite3_exec(db, "CREATE TABLE notes(x TEXT); INSERT INTO notes VALUES('not a world')", nullptr, nullptr, nullptr),
                SQLITE_OK);
      sqlite3_close(db);
      return;
    }
    case Damage::kTextFile:
      std::ofstream(bad) << "this is not a raster\nnor a world\n";
      return;
  }
}

std::string substitute(std::string s, const std::string& key, const std::string& value) {
  for (std::size_t at; (at = s.find(key)) != std::string::npos;) s.replace(at, key.size(), value);
  return s;
}

const BadCliCase kBadCases[] = {
    // missing files
    {"missing_db_info", Damage::kMissing, "db info {bad}", "no such file", ""},
    {"missing_db_verify", Damage::kMissing, "db verify {bad} --json", "no such file", ""},
    {"missing_db_settle", Damage::kMissing, "db settle {bad} --json", "no such file", ""},
    {"truncated_half_settle", Damage::kTruncatedHalf, "db settle {bad}", "", ""},
    {"settle_resolution_zero", Damage::kNone, "db settle {good} --resolution 0", "--resolution", ""},
    {"missing_db_height", Damage::kMissing, "height {bad} 10 10", "no such file", ""},
    {"missing_db_export", Damage::kMissing, "db export {bad} {dir}/out.tif", "no such file", "out.tif"},
    {"missing_raster_import", Damage::kMissing, "db import {bad} {dir}/imp.furrow", "no such file", "imp.furrow"},
    {"directory_as_db", Damage::kNone, "db info {dir}", "not a regular file", ""},
    // damaged files
    {"truncated_half_info", Damage::kTruncatedHalf, "db info {bad}", "", ""},
    {"truncated_half_verify", Damage::kTruncatedHalf, "db verify {bad} --json", "", ""},
    {"truncated_half_height", Damage::kTruncatedHalf, "height {bad} 1100 1100", "", ""},
    {"truncated_half_export", Damage::kTruncatedHalf, "db export {bad} {dir}/out.tif", "", "out.tif"},
    {"truncated_100_info", Damage::kTruncated100, "db info {bad}", "", ""},
    {"truncated_100_verify", Damage::kTruncated100, "db verify {bad}", "", ""},
    {"truncated_100_height", Damage::kTruncated100, "height {bad} 10 10", "", ""},
    {"format_version_99_info", Damage::kVersion99, "db info {bad}", "format version", ""},
    {"format_version_99_verify", Damage::kVersion99, "db verify {bad} --json", "format version", ""},
    {"format_version_99_height", Damage::kVersion99, "height {bad} 10 10", "format version", ""},
    {"format_version_0_info", Damage::kVersion0, "db info {bad}", "format version", ""},
    {"foreign_sqlite_info", Damage::kForeignSqlite, "db info {bad}", "not a furrow world", ""},
    {"foreign_sqlite_verify", Damage::kForeignSqlite, "db verify {bad} --json", "not a furrow world", ""},
    {"text_file_info", Damage::kTextFile, "db info {bad}", "not a furrow world", ""},
    {"text_file_import", Damage::kTextFile, "db import {bad} {dir}/imp.furrow", "GDAL cannot read", "imp.furrow"},
    // absurd requests
    {"synth_size_million", Damage::kNone, "db synth {dir}/big.furrow --size 1000000", "--size", "big.furrow"},
    {"synth_size_overflow", Damage::kNone, "db synth {dir}/big.furrow --size 99999999999", "--size", "big.furrow"},
    {"synth_size_zero", Damage::kNone, "db synth {dir}/zero.furrow --size 0", "--size", "zero.furrow"},
    {"synth_size_one", Damage::kNone, "db synth {dir}/one.furrow --size 1", "--size", "one.furrow"},
    {"synth_size_negative", Damage::kNone, "db synth {dir}/neg.furrow --size -5", "--size", "neg.furrow"},
    {"synth_size_missing", Damage::kNone, "db synth {dir}/nosize.furrow", "--size", "nosize.furrow"},
    {"synth_spacing_negative", Damage::kNone, "db synth {dir}/s.furrow --size 65 --spacing -1", "--spacing", "s.furrow"},
    {"synth_spacing_zero", Damage::kNone, "db synth {dir}/s.furrow --size 65 --spacing 0", "--spacing", "s.furrow"},
    {"synth_spacing_nan", Damage::kNone, "db synth {dir}/s.furrow --size 65 --spacing nan", "--spacing", "s.furrow"},
    {"synth_spacing_inf", Damage::kNone, "db synth {dir}/s.furrow --size 65 --spacing inf", "--spacing", "s.furrow"},
    {"synth_sea_level_nan", Damage::kNone, "db synth {dir}/s.furrow --size 65 --sea-level nan", "sea level", "s.furrow"},
    {"synth_quantum_zero", Damage::kNone, "db synth {dir}/s.furrow --size 65 --quantum 0", "quantum", "s.furrow"},
    {"synth_quantum_tiny", Damage::kNone, "db synth {dir}/s.furrow --size 65 --quantum 1e-9", "got 1e-09", "s.furrow"},
    {"synth_spacing_absurdly_fine", Damage::kNone, "db synth {dir}/s.furrow --size 65 --spacing 1e-300", "spacing must be in [1e-6", "s.furrow"},
    {"synth_seed_negative", Damage::kNone, "db synth {dir}/s.furrow --size 65 --seed -1", "not negative", "s.furrow"},
    {"drive_vehicles_negative", Damage::kNone, "drive {good} --vehicles -2", "not negative", ""},
    {"drive_heartbeat_nan", Damage::kNone, "drive {good} --km 0.01 --heartbeat nan", "--heartbeat", ""},
    {"drive_presence_timeout_nan", Damage::kNone, "drive {good} --km 0.01 --presence-timeout nan", "--presence-timeout", ""},
    {"drive_presence_timeout_negative", Damage::kNone, "drive {good} --km 0.01 --presence-timeout -3", "--presence-timeout", ""},
    {"drive_keep_free_negative", Damage::kNone, "drive {good} --km 0.01 --keep-free-mb -1", "--keep-free-mb", ""},
    {"drive_keep_free_nan", Damage::kNone, "drive {good} --km 0.01 --keep-free-mb nan", "--keep-free-mb", ""},
    {"fly_tracks_range_nan", Damage::kNone, "fly {good} --no-render --frames 3 --tracks-range nan", "--tracks-range", ""},
    {"ship_folder_as_hull", Damage::kNone, "ship {dir} --mass 1000 --kg 1", "is a folder, not a file", ""},
    {"dust_folder_as_snapshot", Damage::kNone, "dust {dir} --at 1,2,3", "is a folder, not a file", ""},
    {"drive_folder_as_route", Damage::kNone, "drive {good} --route {dir} --km 0.01", "is a folder, not a file", ""},
    {"drive_soil_bad_layer_depth", Damage::kNone, "drive {good} --soil sand@-1 --km 0.01", "depth after '@'", ""},
    {"ship_feather_mass", Damage::kNone, "ship box:10x4x3 --mass 1e-300 --kg 1", "less than 0.01 %", ""},
    {"ship_mass_in_message", Damage::kNone, "ship box:10x4x3 --mass 1e300 --kg 1", "cannot float 1e+300 kg", ""},
    {"ship_wave_too_short", Damage::kNone, "ship box:100x20x10 --mass 10250000 --kg 4 --waves regular:1e-9:1", "period must be in [0.5", ""},
    {"ship_wave_breaking", Damage::kNone, "ship box:100x20x10 --mass 10250000 --kg 4 --waves regular:2:1", "steeper than waves break", ""},
    {"synth_over_existing", Damage::kNone, "db synth {good} --size 65", "already exists", ""},
    {"height_east_of_world", Damage::kNone, "height {good} 1e7 5", "outside the world", ""},
    {"height_south_of_world", Damage::kNone, "height {good} 5 -1", "outside the world", ""},
    {"height_nan", Damage::kNone, "height {good} nan 5", "outside the world", ""},
    {"height_not_a_number", Damage::kNone, "height {good} east 5", "", ""},
    // usage
    {"no_subcommand", Damage::kNone, "", "", ""},
    {"unknown_subcommand", Damage::kNone, "frobnicate", "", ""},
    {"unknown_db_subcommand", Damage::kNone, "db frobnicate {good}", "", ""},
    {"unknown_option", Damage::kNone, "db info {good} --frobnicate", "", ""},
    // export
    {"export_unwritable", Damage::kNone, "db export {good} /proc/forbidden.tif", "/proc/forbidden.tif", ""},
    {"export_level_beyond", Damage::kNone, "db export {good} {dir}/l.tif --level 3", "--level 3", "l.tif"},
    {"export_with_tracks", Damage::kNone, "db export {good} {dir}/t.tif --with-tracks", "tracks", "t.tif"},
    {"export_not_a_tif_name", Damage::kNone, "db export {good} {dir}/x.xyz", "name", "x.xyz"},
    // fly
    {"fly_missing_db", Damage::kMissing, "fly {bad} --no-render --frames 3", "no such file", ""},
    {"fly_truncated_db", Damage::kTruncated100, "fly {bad} --no-render --frames 3", "", ""},
    {"fly_bad_path", Damage::kNone, "fly {good} --no-render --frames 3 --path sideways", "--path", ""},
    {"fly_zero_cache", Damage::kNone, "fly {good} --no-render --frames 3 --cache-mb 0", "--cache-mb", ""},
    {"fly_bad_size", Damage::kNone, "fly {good} --frames 3 --size 640", "--size", ""},
    {"fly_zero_frames", Damage::kNone, "fly {good} --no-render --frames 0", "--frames", ""},
    {"fly_bad_n", Damage::kNone, "fly {good} --no-render --frames 3 --n 100", "--n", ""},
    {"fly_nan_speed", Damage::kNone, "fly {good} --no-render --frames 3 --speed nan", "--speed", ""},
    // drive --dust and furrow dust (nothing is written: the good world stays as it was)
    {"dust_wind_one_number", Damage::kNone, "drive {good} --km 0.01 --dust --wind 3", "--wind", ""},
    {"dust_wind_nan", Damage::kNone, "drive {good} --km 0.01 --dust --wind nan,1", "--wind", ""},
    {"dust_wind_gale", Damage::kNone, "drive {good} --km 0.01 --dust --wind 100,0", "--wind", ""},
    {"dust_wind_without_dust", Damage::kNone, "drive {good} --km 0.01 --wind 1,1", "need --dust", ""},
    {"dust_soil_without_parameters", Damage::kNone, "drive {good} --km 0.01 --dust --soil 'heavy clay, 25 % moisture'", "no dust parameters", ""},
    {"dust_out_is_a_file", Damage::kNone, "drive {good} --km 0.01 --dust --dust-out {good}", "not a directory", ""},
    {"dust_missing_snapshot", Damage::kNone, "dust {dir}/none.ot --at 1,2,3", "no such file", ""},
    {"dust_world_as_snapshot", Damage::kNone, "dust {good} --at 1,2,3", "not an OctoMap file", ""},
    {"dust_no_query", Damage::kNone, "dust {good}", "--at", ""},
    // furrow db sea
    {"sea_bad_spec", Damage::kNone, "db sea {good} --waves swell:1:2", "--waves", ""},
    {"sea_zero_period", Damage::kNone, "db sea {good} --waves pm:2:0", "period", ""},
    {"sea_bad_tile", Damage::kNone, "db sea {good} --waves pm:2:8 --tile 1/0/0", "level-0", ""},
    {"sea_missing_db", Damage::kMissing, "db sea {bad} --waves pm:2:8", "no such file", ""},
    {"sea_bad_current", Damage::kNone, "db sea {good} --waves pm:2:8 --current 1", "--current", ""},
    // furrow ship
    {"ship_unstable_kg", Damage::kNone, "ship box:100x20x10 --mass 10250000 --kg 12", "GM = -", ""},
    {"ship_cannot_float", Damage::kNone, "ship box:100x20x10 --mass 1e12 --kg 4", "cannot float", ""},
    {"ship_missing_hull", Damage::kNone, "ship {dir}/none.obj --mass 1000 --kg 1", "no such file", ""},
    {"ship_bad_box", Damage::kNone, "ship box:1x2 --mass 1000 --kg 1", "box:", ""},
    {"ship_negative_mass", Damage::kNone, "ship box:10x4x3 --mass -5 --kg 1", "--mass", ""},
    {"ship_bad_rotate", Damage::kNone, "ship box:10x4x3 --mass 5000 --kg 1 --rotate 90", "--rotate", ""},
    {"ship_world_as_hull", Damage::kNone, "ship {good} --mass 5000 --kg 1", "", ""},
};

class CliRejects : public Cli, public ::testing::WithParamInterface<BadCliCase> {};

TEST_P(CliRejects, WithOneLineAndNoCrashAndTheGoodWorldStaysGood) {
  const BadCliCase& c = GetParam();
  const fs::path bad = dir_ / "bad.furrow";
  damage(c.damage, good_, bad);
  std::string args = c.args;
  args = substitute(args, "{good}", shell_quote(good_.string()));
  args = substitute(args, "{bad}", shell_quote(bad.string()));
  args = substitute(args, "{dir}", dir_.path().string());
  const RunResult r = furrow(args);
  EXPECT_TRUE(clean_failure(r));
  EXPECT_NE(r.err.find(c.stderr_has), std::string::npos) << "stderr should mention \"" << c.stderr_has << "\"\n" << r;
  if (*c.not_created) {
    EXPECT_FALSE(fs::exists(dir_ / c.not_created)) << c.not_created << " was left behind\n" << r;
  }
  expect_good_untouched();
}

INSTANTIATE_TEST_SUITE_P(Table, CliRejects, ::testing::ValuesIn(kBadCases),
                         [](const auto& p) { return std::string(p.param.name); });

// =============================================================================================
// damage that only verify sees
// =============================================================================================

// Random bytes over the middle of the file: inside tile payloads, where only decoding notices.
TEST_F(Cli, VerifyNamesTheTileUnderOverwrittenBytes) {
  const fs::path bad = dir_ / "scribbled.furrow";
  copy_world(good_, bad);
  {
    // Bytes in the middle of a page that holds only blob payload (an overflow page of the tiles
    // table, found through SQLite's dbstat), never b-tree links: the file's layout varies with the
    // order synth's two threads commit tiles, and a scribbled leaf page reads as "malformed",
    // naming no tile (this test failed so once in a while when it took the file's middle page).
    constexpr std::size_t kBytes = 256;
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open_v2(bad.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
    sqlite3_stmt* st = nullptr;
    const char* sql =
        "SELECT pageno, (SELECT page_size FROM pragma_page_size) FROM dbstat WHERE name = 'tiles' AND pagetype = 'overflow' "
        "ORDER BY pageno LIMIT 1 OFFSET (SELECT count(*) / 2 FROM dbstat WHERE name = 'tiles' AND pagetype = 'overflow')";
    ASSERT_EQ(sqlite3_prepare_v2(db, sql, -1, &st, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
    ASSERT_EQ(sqlite3_step(st), SQLITE_ROW) << "no overflow page in the tiles table";
    const auto page = static_cast<std::size_t>(sqlite3_column_int64(st, 0)), page_size = static_cast<std::size_t>(sqlite3_column_int64(st, 1));
    sqlite3_finalize(st);
    sqlite3_close(db);
    ASSERT_FALSE(fs::exists(bad.string() + "-wal") && fs::file_size(bad.string() + "-wal") > 0);  // the page's bytes are the file's
    const std::size_t at = (page - 1) * page_size + page_size / 4;
    std::mt19937 rng(12345);
    std::string junk(kBytes, '\0');
    for (char& ch : junk) ch = static_cast<char>(rng() & 0xff);
    std::fstream f(bad, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(at));
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  const RunResult r = furrow("db verify " + shell_quote(bad.string()) + " --json");
  EXPECT_TRUE(clean_failure(r));
  const json j = parse_json(r);
  EXPECT_FALSE(j.value("ok", true));
  ASSERT_TRUE(j.contains("errors") && j["errors"].is_array() && !j["errors"].empty()) << r;
  for (const auto& e : j["errors"]) EXPECT_NE(e.get<std::string>().find("tile "), std::string::npos) << e;
  expect_good_untouched();
}

// Stores `id`'s blob with flipped payload bytes through the library, as if a writer had a bad day.
void corrupt_blob(const fs::path& world, tdb::TileId id) {
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db) << db.error().message;
  auto blob = db->read_blob(tdb::Layer::kHeight, id);
  ASSERT_TRUE(blob);
  auto info = db->tile_info(tdb::Layer::kHeight, id);
  ASSERT_TRUE(info);
  ASSERT_GT(blob->size(), tdb::kHeightHeaderBytes + 64);
  for (std::size_t k = tdb::kHeightHeaderBytes + 16; k < tdb::kHeightHeaderBytes + 24; ++k) (*blob)[k] ^= 0xff;
  const tdb::TileWrite w{tdb::Layer::kHeight, id, info->kind, info->min_m, info->max_m, *blob, {}};
  ASSERT_TRUE(db->write_tiles({&w, 1}));
}

TEST_F(Cli, VerifyNamesExactlyTheTileWithACorruptBlob) {
  const fs::path bad = dir_ / "blob.furrow";
  copy_world(good_, bad);
  const tdb::TileId victim{0, 1, 1};
  corrupt_blob(bad, victim);
  const std::string name = "height tile " + victim.to_string();
  const RunResult r = furrow("db verify " + shell_quote(bad.string()) + " --json");
  EXPECT_TRUE(clean_failure(r));
  const json j = parse_json(r);
  EXPECT_FALSE(j.value("ok", true));
  EXPECT_EQ(j.value("tiles_checked", std::uint64_t{0}), 14u);
  ASSERT_TRUE(j.contains("errors") && j["errors"].is_array() && !j["errors"].empty()) << r;
  for (const auto& e : j["errors"]) EXPECT_TRUE(e.get<std::string>().starts_with(name + ":")) << e << " does not name " << name;

  // The text report names it too, with the one line on stderr.
  const RunResult text = furrow("db verify " + shell_quote(bad.string()));
  EXPECT_TRUE(clean_failure(text));
  EXPECT_NE((text.out + text.err).find(name), std::string::npos) << text;

  // Reading a height inside it fails cleanly; outside it works.
  const double s = 2.0;  // spacing
  EXPECT_TRUE(clean_failure(furrow("height " + shell_quote(bad.string()) + " " + std::to_string(300 * s) + " " + std::to_string(300 * s))));
  EXPECT_EQ(furrow("height " + shell_quote(bad.string()) + " 10 10").code, 0);
  expect_good_untouched();
}

TEST_F(Cli, VerifyNamesEveryBadTileButKeepsStderrToOneLine) {
  const fs::path bad = dir_ / "blobs.furrow";
  copy_world(good_, bad);
  const std::vector<tdb::TileId> victims{{0, 0, 0}, {0, 2, 1}, {1, 1, 0}};
  for (const auto& id : victims) corrupt_blob(bad, id);
  const RunResult j = furrow("db verify " + shell_quote(bad.string()) + " --json");
  EXPECT_TRUE(clean_failure(j));
  const std::string errors = parse_json(j)["errors"].dump();
  const RunResult text = furrow("db verify " + shell_quote(bad.string()));
  EXPECT_TRUE(clean_failure(text));
  for (const auto& id : victims) {
    const std::string name = "height tile " + id.to_string();
    EXPECT_NE(errors.find(name), std::string::npos) << name << " missing from " << errors;
    EXPECT_NE((text.out + text.err).find(name), std::string::npos) << name << " missing from the text report\n" << text;
  }
  expect_good_untouched();
}

// A flight over damaged tiles draws their parents, prints its figures and exits non-zero with one
// line naming a tile (it exited 0: the failures were only in the JSON).
TEST_F(Cli, FlyOverDamagedTilesSaysSoInItsExit) {
  const fs::path bad = dir_ / "fly.furrow";
  copy_world(good_, bad);
  for (std::uint32_t y = 0; y < 3; ++y)
    for (std::uint32_t x = 0; x < 3; ++x) corrupt_blob(bad, {0, x, y});
  const std::string fly = "fly " + shell_quote(bad.string()) + " --no-render --path low --pacing --frames 90";
  const RunResult j = furrow(fly + " --json");
  EXPECT_TRUE(clean_failure(j));
  EXPECT_NE(j.err.find("could not be read"), std::string::npos) << j;
  EXPECT_NE(j.err.find("height tile 0/"), std::string::npos) << j;
  EXPECT_GT(parse_json(j)["tiles_failed"].get<int>(), 0) << j;  // the figures still come out
  const RunResult text = furrow(fly);
  EXPECT_TRUE(clean_failure(text));
  EXPECT_NE(text.out.find("frames"), std::string::npos) << text;
  EXPECT_EQ(furrow("fly " + shell_quote(good_.string()) + " --no-render --path low --pacing --frames 30").code, 0);
  expect_good_untouched();
}

// Commands that only read a world leave no -wal or -shm beside it (a read-only SQLite connection
// cannot remove them: readers open read-write where the file allows it, with query_only).
TEST_F(Cli, ReadingAWorldLeavesNoFilesBesideIt) {
  const fs::path w = dir_ / "read.furrow";
  copy_world(good_, w);
  const std::string before = read_file(w);
  for (const std::string& cmd : {"db info " + shell_quote(w.string()), "db verify " + shell_quote(w.string()),
                                 "height " + shell_quote(w.string()) + " 10 10", "fly " + shell_quote(w.string()) + " --no-render --frames 5"}) {
    ASSERT_EQ(furrow(cmd).code, 0) << cmd;
    for (const char* side : {"-wal", "-shm"}) EXPECT_FALSE(fs::exists(w.string() + side)) << cmd << " left " << side;
  }
  EXPECT_TRUE(read_file(w) == before) << "reading changed the world";
  expect_good_untouched();
}

// A drive whose loop crosses a tile that cannot be read stops before it starts, naming the tile,
// and writes nothing (the loop was planned around it as if it were sea, without a word).
TEST_F(Cli, DriveOverADamagedTileStopsBeforeItStarts) {
  const fs::path bad = dir_ / "drive.furrow";
  copy_world(good_, bad);
  corrupt_blob(bad, {0, 1, 1});
  const std::string before = read_file(bad);
  const RunResult r = furrow("drive " + shell_quote(bad.string()) + " --km 0.2 --soil sand");
  EXPECT_TRUE(clean_failure(r));
  EXPECT_NE(r.err.find("cannot plan the route"), std::string::npos) << r;
  EXPECT_NE(r.err.find("0/1/1"), std::string::npos) << r;
  EXPECT_TRUE(read_file(bad) == before) << "the failed drive changed the world";
  expect_good_untouched();
}

// =============================================================================================
// a full disk
// =============================================================================================

// An output that is an input, or not a regular file, is refused before anything is written: an
// export of a world over itself (it replaced the world with a GeoTIFF), an import over its own
// raster (with --force), a stitch over its terrain mesh, an export onto a device (the rename
// replaced /dev/null's node); absurd thread counts are usage errors (they aborted the program).
TEST_F(Cli, OutputsThatAreInputsOrNotFilesAreRefusedAndNothingIsLost) {
  const fs::path world = dir_ / "self.furrow";
  copy_world(good_, world);
  const std::string before = read_file(world);
  for (const std::string& out : std::vector<std::string>{world.string(), (dir_ / "." / "self.furrow").string()}) {
    const RunResult r = furrow("db export " + shell_quote(world.string()) + " " + shell_quote(out));
    EXPECT_TRUE(clean_failure(r)) << out;
    EXPECT_NE(r.err.find("input"), std::string::npos) << r;
    EXPECT_TRUE(read_file(world) == before) << "the world changed";
  }
  ASSERT_TRUE(furrow("db export " + shell_quote(world.string()) + " " + shell_quote((dir_ / "w.tif").string())).code == 0);
  const std::string tif = read_file(dir_ / "w.tif");
  {
    const RunResult r = furrow("db import " + shell_quote((dir_ / "w.tif").string()) + " " + shell_quote((dir_ / "w.tif").string()) + " --force");
    EXPECT_TRUE(clean_failure(r));
    EXPECT_TRUE(read_file(dir_ / "w.tif") == tif) << "the raster changed";
  }
  {
    const RunResult r = furrow("db export " + shell_quote(world.string()) + " /dev/null");
    EXPECT_TRUE(clean_failure(r));
    EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r;
    EXPECT_TRUE(fs::is_character_file("/dev/null"));
  }
  {
    ASSERT_TRUE(furrow("db mesh " + shell_quote(world.string()) + " 0/0/0 " + shell_quote((dir_ / "t.obj").string())).code == 0);
    std::ofstream(dir_ / "q.json") << R"({"quads": [{"corners": [[10, 10], [12, 10], [12, 11], [10, 11]], "depth": 0.05}]})";
    const std::string mesh = read_file(dir_ / "t.obj");
    const RunResult r = furrow("stitch " + shell_quote((dir_ / "t.obj").string()) + " " + shell_quote((dir_ / "q.json").string()) + " " +
                               shell_quote((dir_ / "t.obj").string()));
    EXPECT_TRUE(clean_failure(r));
    EXPECT_TRUE(read_file(dir_ / "t.obj") == mesh) << "the terrain mesh changed";
  }
  for (const char* cmd : {"db verify {w} --threads 99999", "db synth {d}/big.furrow --size 513 --threads 99999"}) {
    std::string c = cmd;
    c.replace(c.find('{'), 3, c.find("{w}") != std::string::npos ? shell_quote(world.string()) : shell_quote(dir_.path().string()));
    const RunResult r = furrow(c);
    EXPECT_EQ(r.code, 2) << r;  // a usage error, not an abort
  }
  EXPECT_FALSE(fs::exists(dir_ / "big.furrow.partial"));
  expect_good_untouched();
}

TEST_F(Cli, FullDiskIsOneLineAndExitOne) {
  const fs::path out = dir_ / "full.furrow";
  // 200 KiB of file size; the 600 x 600 world needs about 320 KiB. SIGXFSZ is ignored so that
  // write() returns EFBIG, as on a full disk.
  const std::string inner = "trap '' XFSZ; ulimit -f 200; exec " + shell_quote(FURROW_BINARY) + " db synth " +
                            shell_quote(out.string()) + " --size 600";
  const RunResult r = run_shell("bash -c " + shell_quote(inner), dir_.path());
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_TRUE(clean_failure(r));
  const std::string msg = lower(r.err);
  EXPECT_TRUE(msg.find("disk") != std::string::npos || msg.find("file size") != std::string::npos ||
              msg.find("too large") != std::string::npos)
      << "the message does not say the disk or file size is the problem\n" << r;
  // What it committed before the failure is a world that opens and verifies (incomplete).
  if (fs::exists(out)) {
    auto v = tdb::verify_world(out);
    ASSERT_TRUE(v) << v.error().message;
    EXPECT_TRUE(v->ok);
    EXPECT_FALSE(v->complete);
  }
  expect_good_untouched();
}

// =============================================================================================
// import and demo end to end
// =============================================================================================

// A 300 x 280 GeoTIFF in the CRS `epsg` with geotransform gt, one band of `type` holding
// value(column, row) (row 0 northmost), with an optional nodata value.
void write_tiff(const fs::path& p, GDALDataType type, const std::function<double(int, int)>& value, std::optional<double> nodata,
                int epsg, std::array<double, 6> gt) {
  GDALAllRegister();
  constexpr int kW = 300, kH = 280;
  GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), p.c_str(), kW, kH, 1, type, nullptr);
  ASSERT_NE(ds, nullptr);
  GDALSetGeoTransform(ds, gt.data());
  OGRSpatialReferenceH srs = OSRNewSpatialReference(nullptr);
  ASSERT_EQ(OSRImportFromEPSG(srs, epsg), OGRERR_NONE);
  char* wkt = nullptr;
  OSRExportToWkt(srs, &wkt);
  GDALSetProjection(ds, wkt);
  CPLFree(wkt);
  OSRDestroySpatialReference(srs);
  GDALRasterBandH band = GDALGetRasterBand(ds, 1);
  if (nodata) GDALSetRasterNoDataValue(band, *nodata);
  std::vector<double> v(static_cast<std::size_t>(kW) * kH);
  for (int r = 0; r < kH; ++r)
    for (int c = 0; c < kW; ++c) v[static_cast<std::size_t>(r) * kW + static_cast<std::size_t>(c)] = value(c, r);
  ASSERT_EQ(GDALRasterIO(band, GF_Write, 0, 0, kW, kH, v.data(), kW, kH, GDT_Float64, 0, 0), CE_None);
  GDALClose(ds);
}

// 5 m pixels in UTM zone 33N (EPSG:32633) from (500000, 5000000).
void write_utm_tiff(const fs::path& p, GDALDataType type, const std::function<double(int, int)>& value, std::optional<double> nodata = {}) {
  write_tiff(p, type, value, nodata, 32633, {500000.0, 5.0, 0.0, 5000000.0, 0.0, -5.0});
}

// Khronos' glTF-Validator (npm package gltf-validator, which scripts/furrow-setup test fetches
// where node is installed), run on a .gltf or .glb; empty when node or the validator is missing,
// so that the caller can say so and skip.
std::optional<RunResult> gltf_validate(const fs::path& file, const fs::path& dir) {
  const char* env = std::getenv("FURROW_GLTF_VALIDATOR");
  const fs::path validator = env && *env ? fs::path(env) : fs::path(FURROW_GLTF_VALIDATOR_DIR);
  if (!fs::exists(validator / "index.js") || run_shell("node --version", dir).code != 0) return std::nullopt;
  return run_shell("node " + shell_quote(FURROW_SOURCE_DIR "/tests/tools/gltf_validate.js") + " " + shell_quote(validator.string()) + " " +
                       shell_quote(file.string()),
                   dir);
}

#define EXPECT_VALID_GLTF(file, dir)                                                                        \
  do {                                                                                                       \
    const auto report = gltf_validate(file, dir);                                                            \
    if (!report) {                                                                                           \
      std::printf("[ NOTE     ] glTF-Validator not run on %s: no node or no validator (set FURROW_GLTF_VALIDATOR)\n", \
                  fs::path(file).filename().c_str());                                                        \
    } else {                                                                                                 \
      EXPECT_EQ(report->code, 0) << *report;                                                                 \
    }                                                                                                        \
  } while (0)

// An imported UTM DEM: db mesh --world-origin places each tile at its corner in the CRS (eastings
// of 5 x 10^5 m, northings of 5 x 10^6 m). OBJ and PLY hold the positions as doubles, exactly the
// CRS corner plus the local mesh; glTF holds the local float mesh under two nodes whose
// translations add up to the corner; the local export, read back as floats, is still a height
// field; and every file glTF-Validator sees is valid.
TEST_F(Cli, WorldOriginMeshesHoldCrsCoordinatesInEveryFormat) {
  const fs::path tif = dir_ / "utm.tif", w = dir_ / "utm.furrow";
  write_tiff(tif, GDT_Float32, [](int c, int r) { return 120.0 + 0.02 * c - 0.01 * r; }, std::nullopt, 32633,
             {512345.0, 2.0, 0.0, 5012345.0, 0.0, -2.0});
  ASSERT_EQ(furrow("db import " + shell_quote(tif.string()) + " " + shell_quote(w.string())).code, 0);
  RunResult r = furrow("drive --wheel-model ellipse " + shell_quote(w.string()) + " --km 0.15 --vehicle car --soil sand --json");
  ASSERT_EQ(r.code, 0) << r;
  const json d = parse_json(r);
  ASSERT_FALSE(d["tile_hashes"].empty());
  const std::string tile = d["tile_hashes"].begin().key();
  auto id = tdb::parse_tile_id(tile);
  ASSERT_TRUE(id);
  auto db = tdb::TerrainDb::open(w);
  ASSERT_TRUE(db);
  auto surface = tracks::read_tile_surface(*db, *id);
  ASSERT_TRUE(surface) << surface.error().message;
  EXPECT_TRUE(surface->crs);
  const double cx = surface->placed_x, cy = surface->placed_y;
  EXPECT_NEAR(cx, 512345.0 + 1.0 + 2.0 * 256 * id->x, 1e-6);  // samples at pixel centres
  EXPECT_GT(cy, 5e6);
  const std::string q = shell_quote(w.string());
  // OBJ: "v x y z" in shortest round-trip decimals.
  const fs::path obj = dir_ / "placed.obj";
  r = furrow("db mesh " + q + " " + tile + " " + shell_quote(obj.string()) + " --world-origin --json");
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(parse_json(r)["positions"], "world-float64");
  EXPECT_EQ(parse_json(r)["frame"], "crs");
  {
    std::ifstream in(obj);
    std::string line;
    std::size_t v = 0, exact = 0;
    while (std::getline(in, line)) {
      if (!line.starts_with("v ")) continue;
      double x = 0, y = 0, z = 0;
      ASSERT_EQ(std::sscanf(line.c_str(), "v %lf %lf %lf", &x, &y, &z), 3) << line;
      ASSERT_LT(v, surface->mesh.vertices.size());
      const tracks::Vec3& p = surface->mesh.vertices[v++];
      exact += x == cx + p.x && y == cy + p.y && z == p.z;
    }
    EXPECT_EQ(v, surface->mesh.vertices.size());
    EXPECT_EQ(exact, v) << "OBJ positions are not the doubles of the CRS corner plus the local mesh";
  }
  // PLY: binary little-endian doubles.
  const fs::path ply = dir_ / "placed.ply";
  ASSERT_EQ(furrow("db mesh " + q + " " + tile + " " + shell_quote(ply.string()) + " --world-origin").code, 0);
  {
    const std::string bytes = read_file(ply);
    const auto end = bytes.find("end_header\n");
    ASSERT_NE(end, std::string::npos);
    EXPECT_NE(bytes.substr(0, end).find("property double x"), std::string::npos);
    const char* p = bytes.data() + end + 11;
    constexpr std::size_t kStride = 3 * sizeof(double) + 3 * sizeof(float);
    ASSERT_GE(bytes.size() - (end + 11), surface->mesh.vertices.size() * kStride);
    std::size_t exact = 0;
    for (std::size_t k = 0; k < surface->mesh.vertices.size(); ++k) {
      double xyz[3];
      std::memcpy(xyz, p + k * kStride, sizeof xyz);
      const tracks::Vec3& v = surface->mesh.vertices[k];
      exact += xyz[0] == cx + v.x && xyz[1] == cy + v.y && xyz[2] == v.z;
    }
    EXPECT_EQ(exact, surface->mesh.vertices.size());
    auto back = tracks::read_mesh(ply.string());  // assimp reads it (as floats)
    ASSERT_TRUE(back) << back.error().message;
    EXPECT_EQ(back->triangles.size(), surface->mesh.triangles.size());
  }
  // glTF: local floats under the y-up turn and the two translations.
  const fs::path gltf = dir_ / "placed.gltf", glb = dir_ / "placed.glb";
  r = furrow("db mesh " + q + " " + tile + " " + shell_quote(gltf.string()) + " --world-origin --json");
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(parse_json(r)["positions"], "local-float32+node-translation");
  {
    const json g = json::parse(read_file(gltf));
    double tx = 0, ty = 0;
    for (const auto& n : g["nodes"])
      if (n.contains("matrix") && n.value("name", "").starts_with("tile_origin")) tx += n["matrix"][12].get<double>(), ty += n["matrix"][13].get<double>();
    EXPECT_NEAR(tx, cx, 1e-6);
    EXPECT_NEAR(ty, cy, 1e-6);
    const auto& root = g["nodes"][0]["matrix"];  // z up to glTF's y up: (x, y, z) -> (x, z, -y)
    EXPECT_EQ(root[6].get<double>(), -1.0);
    EXPECT_EQ(root[9].get<double>(), 1.0);
    EXPECT_LE(g["accessors"][0]["max"][0].get<double>(), 2.0 * 256 + 1e-3);  // local
  }
  EXPECT_VALID_GLTF(gltf, dir_.path());
  ASSERT_EQ(furrow("db mesh " + q + " " + tile + " " + shell_quote(glb.string()) + " --world-origin").code, 0);
  EXPECT_VALID_GLTF(glb, dir_.path());
  // The local export, read back from the file as floats, is a height field with the tile's border.
  const fs::path local = dir_ / "local.glb";
  ASSERT_EQ(furrow("db mesh " + q + " " + tile + " " + shell_quote(local.string())).code, 0);
  EXPECT_VALID_GLTF(local, dir_.path());
  auto back = tracks::read_mesh(local.string());
  ASSERT_TRUE(back) << back.error().message;
  const auto rep = tracks::check_height_field(
      *back, tracks::border_edges(tracks::grid_mesh(std::vector<float>(std::size_t{surface->width} * surface->height, 0.f), surface->width,
                                                    surface->height, surface->spacing_x_m, surface->spacing_y_m)));
  EXPECT_TRUE(rep.ok) << rep.message;
  // STL holds floats only: at 5 x 10^6 m they step by 0.5 m, so the placed mesh fails the check
  // and nothing is written, with a line saying what to use.
  const fs::path stl = dir_ / "placed.stl";
  r = furrow("db mesh " + q + " " + tile + " " + shell_quote(stl.string()) + " --world-origin");
  EXPECT_TRUE(clean_failure(r));
  EXPECT_NE(r.err.find(".obj, .ply or .gltf"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(stl));
}

// Most DEMs are geographic (SRTM, 3DEP, Copernicus). A 3-arc-second DEM at 36.6 deg N imports
// resampled to square UTM cells, and a vehicle drives on it; with --keep-grid the cells stay
// 74.6 x 92.5 m and the drive says how to get square ones.
TEST_F(Cli, GeographicDemImportsOnSquareCellsAndDrives) {
  const fs::path tif = dir_ / "geo.tif", out = dir_ / "geo.furrow", kept = dir_ / "kept.furrow";
  constexpr double kArc3 = 3.0 / 3600.0;
  write_tiff(tif, GDT_Int16, [](int c, int r) { return 300.0 + 0.4 * c + 0.2 * r; }, std::nullopt, 4326,
             {-84.3, kArc3, 0.0, 36.6 + 140 * kArc3, 0.0, -kArc3});
  RunResult r = furrow("db import " + shell_quote(tif.string()) + " " + shell_quote(out.string()) + " --json");
  ASSERT_EQ(r.code, 0) << r;
  json j = parse_json(r);
  EXPECT_TRUE(j.value("geographic", false));
  EXPECT_EQ(j.value("resampled_to", ""), "UTM zone 16N");
  EXPECT_NEAR(j["spacing_m"].get<double>(), 74.6, 0.2);
  EXPECT_DOUBLE_EQ(j["spacing_m"].get<double>(), j["spacing_y_m"].get<double>());
  EXPECT_TRUE(verifies(out));
  // A short drive: at 75 m cells a trail's whole length lies in a few terrain triangles, whose
  // stitched remainders grow with every patch (see the seams issue's note).
  r = furrow("drive --wheel-model ellipse " + shell_quote(out.string()) + " --km 0.05 --vehicle car --soil sand --json");
  ASSERT_EQ(r.code, 0) << r;
  j = parse_json(r);
  EXPECT_GT(j["patches"].get<std::uint64_t>(), 0u);
  EXPECT_EQ(j["write_failures"].get<std::uint64_t>(), 0u);
  EXPECT_TRUE(verifies(out));
  // A land-cover raster in the DEM's own (geographic) CRS is warped onto the world's UTM grid,
  // nearest neighbour: mud in the west half, snow in the east.
  const fs::path classes = dir_ / "geo_classes.tif", with_soil = dir_ / "soil.furrow";
  write_tiff(classes, GDT_Byte, [](int c, int) { return c < 150 ? 1.0 : 2.0; }, std::nullopt, 4326,
             {-84.3, kArc3, 0.0, 36.6 + 140 * kArc3, 0.0, -kArc3});
  r = furrow("db import " + shell_quote(tif.string()) + " " + shell_quote(with_soil.string()) + " --soil-raster " +
             shell_quote(classes.string()) + " --soil-classes 1=mud,2=snow --json");
  ASSERT_EQ(r.code, 0) << r;
  const double ex = parse_json(r)["extent_m"][0].get<double>(), ey = parse_json(r)["extent_m"][1].get<double>();
  auto soil_at = [&](double fx) {
    const RunResult h = furrow("height " + shell_quote(with_soil.string()) + " " + std::to_string(fx * ex) + " " + std::to_string(0.5 * ey) + " --json");
    EXPECT_EQ(h.code, 0) << h;
    return h.code == 0 ? parse_json(h)["soil"].get<std::string>() : std::string();
  };
  EXPECT_EQ(soil_at(0.25), "mud");
  EXPECT_EQ(soil_at(0.75), "snow");
  EXPECT_FALSE(fs::exists(with_soil.string() + ".soil.warp.tmp.vrt"));
  EXPECT_FALSE(fs::exists(out.string() + ".warp.tmp.vrt"));
  r = furrow("db import " + shell_quote(tif.string()) + " " + shell_quote(kept.string()) + " --keep-grid --json");
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(parse_json(r).value("resampled_to", "?"), "");
  r = furrow("drive --wheel-model ellipse " + shell_quote(kept.string()) + " --km 0.1 --soil sand");
  EXPECT_TRUE(clean_failure(r));
  EXPECT_NE(r.err.find("square"), std::string::npos) << r.err;
}

TEST_F(Cli, ImportJsonReportsTypeAndNodata) {
  GDALAllRegister();
  const fs::path tif = dir_ / "in.tif", out = dir_ / "imp.furrow";
  constexpr int kHole = 6;
  write_utm_tiff(tif, GDT_Float32, [](int c, int r) { return r == 140 && c >= 100 && c < 100 + kHole ? -9999.0 : 20.0 + 0.1 * c - 0.05 * r; }, -9999.0);
  const RunResult r = furrow("db import " + shell_quote(tif.string()) + " " + shell_quote(out.string()) + " --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  expect_info_matches(j, out);
  EXPECT_EQ(j.value("data_type", ""), "Float32");
  EXPECT_EQ(j.value("nodata_filled", 0), kHole);
  EXPECT_FALSE(j.value("geographic", true));
  EXPECT_DOUBLE_EQ(j["spacing_m"].get<double>(), 5.0);
  EXPECT_TRUE(verifies(out));
  // Importing over it again without --force refuses and leaves it.
  const std::string before = read_file(out);
  EXPECT_TRUE(clean_failure(furrow("db import " + shell_quote(tif.string()) + " " + shell_quote(out.string()))));
  EXPECT_TRUE(read_file(out) == before);
}

TEST(CliDemo, SmallDemoRunsEndToEnd) {
  TempDir dir;
  const fs::path out = dir / "demo";
  const RunResult r = furrow_gl_cmd("demo --out " + shell_quote(out.string()) + " --size 257 --json", dir.path());
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  ASSERT_TRUE(j.contains("verify")) << j.dump();
  EXPECT_TRUE(j["verify"].value("ok", false));
  for (const char* f : {"world.furrow", "world.tif", "relief.png", "report.json", "fly/fly.json", "fly/frame_times.png"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  ASSERT_TRUE(j.contains("fly"));
  EXPECT_TRUE(j["fly"].value("rendered", false));
  EXPECT_GT(j["fly"].value("triangles_p50", 0.0), 0.0);
  for (const auto& f : j["fly"]["frames_written"]) EXPECT_TRUE(fs::exists(f.get<std::string>())) << f;
  // Every tracks tile exports (the demo checks each as the files hold it); the busiest is glTF.
  ASSERT_TRUE(j.contains("exports")) << j.dump();
  EXPECT_EQ(j["exports"]["checked"], j["exports"]["tiles"]);
  EXPECT_GT(j["exports"]["tiles"].get<int>(), 0);
  ASSERT_TRUE(j["exports"].contains("glb"));
  EXPECT_VALID_GLTF(fs::path(j["exports"]["glb"].get<std::string>()), dir.path());
  EXPECT_TRUE(test::every_tracks_tile_exports(out / "world.furrow"));
  // The dust step: emitted mass balanced, the deposit in the world, its pictures.
  ASSERT_TRUE(j.contains("dust")) << j.dump();
  EXPECT_GT(j["dust"]["emitted_kg"].get<double>(), 0);
  EXPECT_LT(j["dust"]["mass_balance_error"].get<double>(), 1e-3);
  EXPECT_GT(j["dust"]["deposit_kg"].get<double>(), 0);
  EXPECT_TRUE(verifies(out / "world.furrow"));
  for (const char* f : {"dust_deposit.png", "dust_plume.png"}) EXPECT_TRUE(fs::exists(out / f)) << f;
  // The plume picture shows a plume: its truck drove (beside the first trail, not stopped in its
  // ruts) and voxels were drawn.
  ASSERT_TRUE(j["dust"].contains("fly")) << j["dust"].dump();
  EXPECT_GT(j["dust"]["fly"]["vehicle_km"].get<double>(), 0.05) << j["dust"]["fly"].dump();
  EXPECT_GT(j["dust"]["fly"]["voxels_drawn_max"].get<double>(), 0) << j["dust"]["fly"].dump();
}

// The pager's figures, with streaming and clipmap updates but no drawing.
TEST_F(Cli, FlyNoRenderJsonHasThePagerFigures) {
  const RunResult r = furrow("fly " + shell_quote(good_.string()) + " --no-render --pacing --frames 40 --cache-mb 2 --path straight --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  for (const char* k : {"frames", "budget_bytes", "peak_resident_bytes", "peak_rss_bytes", "ancestor_fallback_frames",
                        "max_main_thread_stall_ms", "tiles_loaded", "load_latency_ms_p50", "load_latency_ms_p99",
                        "pagein_ratio_vs_limit", "fps", "cpu_update_ms_p50", "cpu_update_ms_max", "render_ms_p50",
                        "triangles_p50", "frames_written", "brute_force", "pagein_loads_after_idle",
                        "pagein_after_idle_ratio_vs_limit", "pagein_following_ratio_vs_limit", "limit_cached_bytes_per_s",
                        "pagein_ratio_vs_cached_limit", "limit_in_bursts_bytes_per_s", "pagein_ratio_vs_limit_in_bursts",
                        "limit_burst_tiles", "limit_burst_gap_ms"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["frames"].get<int>(), 40);
  EXPECT_GE(j["pagein_loads_after_idle"].get<int>(), 1);  // a worker waited before the first load at least
  // The limit read in the flight's bursts, as far apart as they were (at most 0.25 s).
  EXPECT_GE(j["limit_burst_tiles"].get<int>(), 1);
  EXPECT_GT(j["limit_burst_gap_ms"].get<double>(), 0);
  EXPECT_LE(j["limit_burst_gap_ms"].get<double>(), 250);
  EXPECT_GT(j["limit_in_bursts_bytes_per_s"].get<double>(), 0);
  EXPECT_GT(j["limit_bytes_per_s"].get<double>(), 0);
  EXPECT_GT(j["limit_cached_bytes_per_s"].get<double>(), 0);
  EXPECT_EQ(j["budget_bytes"].get<std::uint64_t>(), 2u << 20);
  EXPECT_LE(j["peak_resident_bytes"].get<std::uint64_t>(), 2u << 20);
  EXPECT_GT(j["tiles_loaded"].get<int>(), 0);
  EXPECT_FALSE(j["rendered"].get<bool>());
  EXPECT_TRUE(j["brute_force"].contains("reason"));
}

TEST_F(Cli, FlyRendersFramesAPlotAndTheBruteForceComparison) {
  const fs::path out = dir_ / "fly";
  const RunResult r = furrow_gl_cmd("fly " + shell_quote(good_.string()) + " --frames 8 --size 160x90 --n 63 --write-frames 2 --out " +
                                        shell_quote(out.string()) + " --json",
                                    dir_.path());
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  EXPECT_TRUE(j["rendered"].get<bool>());
  EXPECT_EQ(j["frames_written"].size(), 2u);
  for (const auto& f : j["frames_written"]) EXPECT_TRUE(fs::exists(f.get<std::string>())) << f;
  EXPECT_TRUE(fs::exists(out / "frame_times.png"));
  EXPECT_TRUE(fs::exists(out / "fly.json"));
  ASSERT_TRUE(j["brute_force"].contains("fps")) << j["brute_force"].dump();
  EXPECT_GT(j["brute_force"]["triangles_p50"].get<double>(), 0);
  // At equal area: the clipmap over the brute-force mesh's square only, fewer triangles than
  // the mesh, and a picture close to the exact mesh's (the same shading up to its normals).
  const json& eq = j["brute_force"]["equal_area"];
  ASSERT_TRUE(eq.is_object()) << j["brute_force"].dump();
  EXPECT_GT(eq["triangles_p50"].get<double>(), 0);
  EXPECT_LT(eq["triangles_p50"].get<double>(), j["brute_force"]["triangles_p50"].get<double>());
  EXPECT_LT(eq["triangles_p50"].get<double>(), j["triangles_p50"].get<double>());  // the whole view draws more
  // Over the pixels drawn: this 160x90 flight sees the clipmap's coarse levels from 150 m up
  // (8 and 16 m samples) against the 2 m mesh, so ridges differ (13 levels per channel here).
  EXPECT_GT(eq["pixels_drawn"].get<double>(), 0.05);
  EXPECT_GT(eq["mean_channel_difference"].get<double>(), 0.0);
  EXPECT_LT(eq["mean_channel_difference"].get<double>(), 25.0);
  EXPECT_LT(eq["pixels_off_by_more_than_24"].get<double>(), 0.3);
  ASSERT_FALSE(j["brute_force"]["frames_written"].empty());
  for (const auto& f : j["brute_force"]["frames_written"]) {
    std::string p = f.get<std::string>();
    const std::size_t at = p.rfind("_brute.png");
    ASSERT_NE(at, std::string::npos) << p;
    p.replace(at, std::string("_brute.png").size(), "_equal_area.png");
    EXPECT_TRUE(fs::exists(p)) << p;
  }
}

// The paths beside the drive's loop look along it, turned toward it: inward from outside the
// loop, outward from inside it (where outside would leave the world).
TEST(CameraPath, BesideTheLoopLooksTowardItFromEitherSide) {
  auto pass = cli::CameraPath::make("pass", 1000, 1000);
  ASSERT_TRUE(pass);
  pass->set_loop(500, 500, 300);  // room outside: the camera 4 m out at the east point, facing north
  const cli::PathPoint out = pass->at(0);
  EXPECT_NEAR(out.x_m, 804, 1e-9);
  EXPECT_GT(out.dy, 0.99);
  EXPECT_LT(out.dx, 0);  // turned west, toward the loop
  pass->set_loop(850, 500, 148);  // 4 m out would be off the world: 4 m in
  const cli::PathPoint in = pass->at(0);
  EXPECT_NEAR(in.x_m, 994, 1e-9);
  EXPECT_GT(in.dy, 0.99);
  EXPECT_GT(in.dx, 0);  // turned east, toward the loop
  EXPECT_NEAR(std::hypot(in.dx, in.dy), 1, 1e-12);
}

// fly's refusals of track tiles as FlyTracks uses them: a tile over the budget is tried with edges
// 2, 4 and 8 times the wanted, then as stored, then not again; once the resident meshes have shrunk
// by what its last mesh was over the budget it tries the wanted mesh again (a smaller shrink
// retries nothing, even many of them until they add up); an unreadable tile never does.
TEST(TrackRefusals, CoarserThenStoredThenSkippedAndAgainWhenTheBudgetFrees) {
  cli::TrackRefusals r;
  EXPECT_FALSE(r.next(1).skip);
  EXPECT_EQ(r.next(1).scale, 1);
  std::vector<double> tried;
  while (!r.next(1).skip && tried.size() < 10) {
    const double scale = r.next(1).scale;
    tried.push_back(scale);
    r.over_budget(1, scale <= cli::TrackRefusals::kMaxScale, scale, 1000);  // past kMaxScale fly reads it as stored
  }
  EXPECT_EQ(tried, (std::vector<double>{1, 2, 4, 8, 16}));
  r.unreadable(2);
  EXPECT_TRUE(r.next(2).skip);
  r.over_budget(3, true, 1, 5000);
  r.budget_freed(999);  // not enough for either
  EXPECT_TRUE(r.next(1).skip);
  EXPECT_EQ(r.next(3).scale, 2);
  r.budget_freed(1);  // 1,000 in all: tile 1's stored mesh fits now, tile 3's does not
  EXPECT_FALSE(r.next(1).skip);
  EXPECT_EQ(r.next(1).scale, 1);
  EXPECT_EQ(r.next(3).scale, 2);
  r.budget_freed(4000);
  EXPECT_EQ(r.next(3).scale, 1);
  EXPECT_TRUE(r.next(2).skip);
  EXPECT_EQ(r.size(), 1u);
  r.over_budget(3, true, 1, 10);  // refused again: what was freed before no longer counts
  EXPECT_EQ(r.next(3).scale, 2);
  r.forget(2);  // out of range, or changed by another host
  r.forget(3);
  EXPECT_FALSE(r.next(2).skip);
  EXPECT_EQ(r.next(3).scale, 1);
  EXPECT_EQ(r.size(), 0u);
}

// fly --path trail after a drive: the stitched track meshes of the tiles near the camera are
// drawn (the contract's keys), under the triangle budget; --no-tracks draws the clipmap alone.
TEST_F(Cli, FlyDrawsTheTrackMeshesNearTheCamera) {
  const fs::path w = dir_ / "flytracks.furrow";
  copy_world(good_, w);
  ASSERT_EQ(furrow("drive --wheel-model ellipse " + shell_quote(w.string()) + " --km 0.4 --speed 10").code, 0);
  const std::string fly = "fly " + shell_quote(w.string()) + " --path trail --fps 10 --speed 10 --frames 8 --size 160x90 --n 63 --no-brute-force";
  const RunResult r = furrow_gl_cmd(fly + " --tracks-range 400 --tracks-wait --json", dir_.path());
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  for (const char* k : {"track_tiles_drawn", "track_triangles_p50", "track_mesh_bytes_peak"}) EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_GE(j["track_tiles_drawn"].get<double>(), 1);
  EXPECT_GT(j["track_triangles_p50"].get<double>(), 0);
  EXPECT_GT(j["track_mesh_bytes_peak"].get<double>(), 0);
  EXPECT_TRUE(j["track_failures"].empty()) << j["track_failures"].dump();
  EXPECT_GE(j["track_fine_tiles_max"].get<double>(), 1);  // the nearest tile refined, the others as stored
  EXPECT_GE(j["track_finest_tiles_max"].get<double>(), 1);  // (0.1 m: at its resolution near the camera)
  // Graded around the camera, the tile is meshed again as the camera flies along it (8 m here,
  // where its resolution's range is 2 m).
  EXPECT_GT(j["track_tile_loads"].get<double>(), j["track_tiles_with_tracks"].get<double>());
  EXPECT_LE(j["track_tile_loads"].get<double>(), 8 * j["track_tiles_with_tracks"].get<double>());  // not every frame
  // Without --tracks-wait the tiles load on a worker: the flight runs, whatever arrived is drawn.
  const RunResult async = furrow_gl_cmd(fly + " --tracks-range 400 --json", dir_.path());
  ASSERT_EQ(async.code, 0) << async;
  // A budget smaller than one tile: nothing is drawn, nothing fails, and the tile is given up
  // after a few coarser tries (each frame waits for them here), not retried without end.
  const RunResult small = furrow_gl_cmd(fly + " --tracks-range 400 --tracks-budget 10 --tracks-wait --json", dir_.path());
  ASSERT_EQ(small.code, 0) << small;
  EXPECT_EQ(parse_json(small)["track_tiles_drawn"].get<double>(), 0);
  EXPECT_GE(parse_json(small)["track_tile_refusals"].get<double>(), 1);
  // Edges 1, 2, 4 and 8 times the wanted, then as stored: five tries a tile at most.
  EXPECT_LE(parse_json(small)["track_tile_refusals"].get<double>(), 5 * parse_json(small)["track_tiles_with_tracks"].get<double>());
  const RunResult off = furrow_gl_cmd(fly + " --no-tracks --json", dir_.path());
  ASSERT_EQ(off.code, 0) << off;
  EXPECT_FALSE(parse_json(off)["track_meshes"].get<bool>());
  // --path pass flies low over the ruts themselves: their tiles are drawn from the first frame.
  std::string pass = fly;
  pass.replace(pass.find("--path trail"), std::string("--path trail").size(), "--path pass");
  const RunResult low = furrow_gl_cmd(pass + " --tracks-wait --json", dir_.path());
  ASSERT_EQ(low.code, 0) << low;
  EXPECT_EQ(parse_json(low)["path"], "pass");
  EXPECT_GE(parse_json(low)["track_tiles_drawn_p50"].get<double>(), 1);
  EXPECT_TRUE(clean_failure(furrow_gl_cmd(fly + " --tracks-range -5", dir_.path())));
  // Levels of detail inside a tile by the edges' size on screen: at 90 px high (a focal length
  // of 82.3 px) the stored 0.5 m mesh is 4 px long 10.3 m away and these 0.1 m tiles' edges are
  // 4 px at 2.1 m; each field keeps a margin of half that (1 m) for the camera to move in, so
  // tiles are refined within 11.3 m of where it was and at their resolution within 3.1 m; asked
  // for 0.25 px edges, 16 times that, and never with fewer triangles drawn.
  const json coarse = parse_json(r);
  const double focal_px = 90 / (2 * std::tan(0.5));
  EXPECT_NEAR(coarse["track_fine_range_m"].get<double>(), (0.5 + 0.05) * focal_px / 4, 1e-6);
  EXPECT_NEAR(coarse["track_finest_range_m"].get<double>(), 1.5 * 0.1 * focal_px / 4, 1e-6);
  const RunResult fine = furrow_gl_cmd(fly + " --tracks-range 400 --tracks-wait --tracks-edge-px 0.25 --json", dir_.path());
  ASSERT_EQ(fine.code, 0) << fine;
  const json f = parse_json(fine);
  EXPECT_NEAR(f["track_fine_range_m"].get<double>(), 16 * coarse["track_fine_range_m"].get<double>(), 1e-6);
  EXPECT_GE(f["track_fine_tiles_max"].get<double>(), coarse["track_fine_tiles_max"].get<double>());
  EXPECT_GE(f["track_triangles_p50"].get<double>(), coarse["track_triangles_p50"].get<double>());
  EXPECT_TRUE(clean_failure(furrow_gl_cmd(fly + " --tracks-edge-px 0", dir_.path())));
}

// fly --view: a still view of a point, here a rut a route file put there: the meshes drawn, the
// frame written, and it differs from the clipmap's own picture where the rut crosses it; a view
// that is malformed, off the world or under the ground is refused with one line.
TEST_F(Cli, FlyViewLooksAtThePointItNames) {
  const fs::path w = dir_ / "flyview.furrow";
  copy_world(good_, w);
  const fs::path route = dir_ / "east.txt";
  std::ofstream(route) << "700 800\n860 800\n";
  ASSERT_EQ(furrow("drive --wheel-model ellipse " + shell_quote(w.string()) + " --route " + shell_quote(route.string()) + " --km 0.15 --speed 10").code, 0);
  const std::string fly = "fly " + shell_quote(w.string()) + " --frames 2 --write-frames 1 --size 160x90 --n 63 --no-brute-force --tracks-wait";
  std::vector<render::Image> frames;
  for (const std::string extra : {"", " --no-tracks"}) {
    const fs::path out = dir_ / ("view" + std::to_string(frames.size()));
    const RunResult r = furrow_gl_cmd(fly + " --view 800,800,8,90,89 --out " + shell_quote(out.string()) + extra + " --json", dir_.path());
    ASSERT_EQ(r.code, 0) << r;
    const json j = parse_json(r);
    EXPECT_EQ(j["path"].get<std::string>(), "view");
    ASSERT_EQ(j["frames_written"].size(), 1u);
    if (extra.empty()) {
      EXPECT_EQ(j["track_tiles_drawn"].get<double>(), 1);
    }
    auto im = render::read_png(j["frames_written"][0].get<std::string>());
    ASSERT_TRUE(im) << im.error().message;
    frames.push_back(std::move(*im));
  }
  // Straight down on the rut from 8 m: it crosses the frame, darker than the clipmap draws it
  // (which has only the relief's tint there); the ground far from it (the bottom rows) the same.
  const render::Image& a = frames[0];
  const render::Image& b = frames[1];
  ASSERT_EQ(a.rgb.size(), b.rgb.size());
  auto lum = [](const render::Image& im, std::size_t px) { return 0.3 * im.rgb[3 * px] + 0.59 * im.rgb[3 * px + 1] + 0.11 * im.rgb[3 * px + 2]; };
  int darker = 0;
  double far = 0;
  for (std::size_t px = 0; px < std::size_t{a.width} * a.height; ++px) {
    darker += lum(a, px) < lum(b, px) - 20;
    if (px >= std::size_t{a.width} * (a.height - 15)) far += std::abs(lum(a, px) - lum(b, px));
  }
  EXPECT_GT(darker, 100) << "the rut's floor, drawn as geometry";
  EXPECT_LT(far / (15.0 * a.width), 3.0) << "untracked ground looks the same in the mesh and the clipmap";
  for (const char* bad : {"1,2,3", "800,800,6,90", "5000,800,6,90,30", "800,800,6,90,-30", "800,800,0,90,30", "800,nan,6,90,30", "800,800,6,90,30,1", "800,800,6,90,95",
                          "''", "5,5,100,45,10"})
    EXPECT_TRUE(clean_failure(furrow_gl_cmd(fly + " --view " + bad, dir_.path()))) << bad;
  EXPECT_TRUE(clean_failure(furrow_gl_cmd(fly + " --view 800,800,8,90,89 --path orbit", dir_.path())));
}

// scripts/track-pictures, small: its drives finish (it fails when a vehicle gets stuck) and it
// writes its four views.
TEST_F(Cli, TrackPicturesScriptWritesItsViews) {
  const fs::path out = dir_ / "pictures";
  const RunResult r = run_shell("ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 " + shell_quote(std::string(FURROW_SOURCE_DIR) + "/scripts/track-pictures") + " " +
                                    shell_quote(out.string()) + " --furrow " + shell_quote(FURROW_BINARY) + " --size 160x90",
                                dir_.path());
  ASSERT_EQ(r.code, 0) << r;
  for (const char* name : {"crossing", "second_pass", "truck_sand", "rover_snow"}) {
    auto im = render::read_png(out / (std::string(name) + ".png"));
    ASSERT_TRUE(im) << name << ": " << im.error().message;
    EXPECT_EQ(im->width, 160u);
  }
}

// fly over a world with sea states: the sea is drawn on its waves around water near a coast, and
// --ship puts ships on it that ride them; a world without sea states refuses --ship and --path sea.
TEST_F(Cli, FlyDrawsTheSeaAndShipsOnIt) {
  const fs::path w = dir_ / "flysea.furrow";
  ASSERT_EQ(furrow("db synth " + shell_quote(w.string()) + " --size 1025 --spacing 4 --seed 3 --sea-level 5").code, 0);
  const std::string fly = "fly " + shell_quote(w.string()) + " --path sea --fps 10 --frames 12 --size 160x90 --n 63 --no-brute-force";
  EXPECT_TRUE(clean_failure(furrow_gl_cmd(fly + " --ship box:40x8x4", dir_.path())));
  ASSERT_EQ(furrow("db sea " + shell_quote(w.string()) + " --waves jonswap:2:8 --direction 30 --spreading 3").code, 0);
  const fs::path out = dir_ / "flysea";
  const RunResult r = furrow_gl_cmd(fly + " --ship box:40x8x4 --ships 3 --write-frames 1 --out " + shell_quote(out.string()) + " --json", dir_.path());
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  ASSERT_TRUE(j.contains("sea")) << j.dump();
  const json& s = j["sea"];
  EXPECT_EQ(s["ships"].get<int>(), 3);
  EXPECT_EQ(s["spectrum"].get<std::string>(), "jonswap");
  EXPECT_GT(s["surface_triangles"].get<double>(), 1000);
  EXPECT_GT(s["ship_steps"].get<double>(), 3 * 50);  // 1.1 s at 50 Hz each
  double motion = 0;
  for (const auto& st : s["ship_states"]) {
    EXPECT_FALSE(st["capsized"].get<bool>());
    motion += std::abs(st["heave_m"].get<double>()) + std::abs(st["roll_deg"].get<double>());
  }
  EXPECT_GT(motion, 0.01);  // the waves move them
  EXPECT_EQ(j["frames_written"].size(), 1u);
  EXPECT_TRUE(clean_failure(furrow_gl_cmd(fly + " --ship box:40x8x4 --no-sea", dir_.path())));
  EXPECT_TRUE(clean_failure(furrow_gl_cmd(fly + " --ship box:0x8x4", dir_.path())));
}

// fly --dust: a truck drives the loop ahead of the camera and its plume is drawn; it writes its
// tracks and deposit into the world (a copy here), which still verifies. The loop already has a
// trail of 0.3 m snow ruts (the demo's first drive): the dusty truck drives beside it, not in its
// ruts, where it would stop at once high-centred and draw nothing.
TEST_F(Cli, FlyDustDrawsATrucksPlume) {
  const fs::path w = dir_ / "flydust.furrow";
  copy_world(good_, w);
  const RunResult trail = furrow("drive " + shell_quote(w.string()) + " --vehicle truck --soil snow --route loop --km 0.4 --json");
  ASSERT_EQ(trail.code, 0) << trail;
  const fs::path out = dir_ / "flydust";
  const RunResult r = furrow_gl_cmd("fly " + shell_quote(w.string()) + " --path trail --dust --dust-speed 15 --wind 2,1 --fps 5 --frames 20 --size 160x90 --n 63 "
                                    "--write-frames 1 --no-brute-force --out " + shell_quote(out.string()) + " --json",
                                    dir_.path());
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  ASSERT_TRUE(j.contains("dust")) << j.dump();
  const json& d = j["dust"];
  EXPECT_GT(d["vehicle_km"].get<double>(), 0.05);
  EXPECT_GT(d["dust_emitted_kg"].get<double>(), 0);
  EXPECT_GT(d["voxels_drawn_max"].get<double>(), 0);
  EXPECT_DOUBLE_EQ(j["speed_mps"].get<double>(), 15.0);  // the camera keeps the truck's pace
  EXPECT_EQ(j["frames_written"].size(), 1u);
  EXPECT_TRUE(verifies(w));
  for (const char* bad : {" --no-render --frames 2 --dust", " --no-render --frames 2 --path trail --wind 1,1",
                          " --no-render --frames 2 --path trail --dust --dust-soil 'heavy clay, 25 % moisture'",
                          " --no-render --frames 2 --path trail --dust --dust-speed 90"}) {
    const RunResult b = furrow("fly " + shell_quote(w.string()) + bad);
    EXPECT_TRUE(clean_failure(b)) << bad;
  }
}

// furrow db sea: the ocean layer written for every ocean and coast tile, verified, counted by
// info; the same spec again replaces it.
TEST_F(Cli, SeaWritesTheOceanLayerThatVerifies) {
  const fs::path w = dir_ / "sea.furrow";
  copy_world(good_, w);
  const RunResult r = furrow("db sea " + shell_quote(w.string()) + " --waves jonswap:2.5:7 --direction 30 --spreading 2 --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  const auto tiles = j["tiles_written"].get<std::uint64_t>();
  EXPECT_GT(tiles, 0u);
  EXPECT_TRUE(verifies(w));
  auto db = tdb::TerrainDb::open(w);
  ASSERT_TRUE(db);
  auto count = db->count_tiles(tdb::Layer::kOcean);
  ASSERT_TRUE(count);
  EXPECT_EQ(count->total(), tiles);
  EXPECT_EQ(count->terrain, 0u);  // never on a tile above the sea
  const RunResult info = furrow("db info " + shell_quote(w.string()));
  EXPECT_NE(info.out.find("ocean"), std::string::npos) << info;
}

// furrow db sea --raster: sea states per tile from a three-band raster (Hs, Tp, direction) under
// each tile's centre; tiles on nodata keep --waves; a raster value the layer refuses fails with
// the tile named and nothing written.
TEST_F(Cli, SeaStatesFromARaster) {
  const fs::path w = dir_ / "rsea.furrow", tif = dir_ / "sea.tif", bad = dir_ / "badsea.tif";
  ASSERT_EQ(furrow("db synth " + shell_quote(w.string()) + " --size 1025 --spacing 4 --seed 3 --sea-level 5").code, 0);
  GDALAllRegister();
  // 64 x 64 pixels of 64 m over the 4096 m world: Hs 1.5 m, Tp 6 s, 0 deg west of x = 2048; Hs 3,
  // Tp 10, 90 deg east; the north-east quarter nodata. `tp_bad` writes a negative period there.
  auto write = [](const fs::path& p, bool tp_bad) {
    GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), p.c_str(), 64, 64, 3, GDT_Float32, nullptr);
    ASSERT_NE(ds, nullptr);
    double gt[6] = {0.0, 64.0, 0.0, 4096.0, 0.0, -64.0};
    GDALSetGeoTransform(ds, gt);
    for (int b = 1; b <= 3; ++b) {
      GDALRasterBandH band = GDALGetRasterBand(ds, b);
      GDALSetRasterNoDataValue(band, -9999);
      std::vector<float> v(64 * 64);
      for (int r = 0; r < 64; ++r)
        for (int c = 0; c < 64; ++c) {
          const bool east = c >= 32, north = r < 32;
          float value = b == 1 ? (east ? 3.0f : 1.5f) : b == 2 ? (east ? 10.0f : 6.0f) : (east ? 90.0f : 0.0f);
          if (east && north) value = tp_bad ? (b == 2 ? -1.0f : 2.0f) : -9999.0f;
          v[static_cast<std::size_t>(r) * 64 + static_cast<std::size_t>(c)] = value;
        }
      ASSERT_EQ(GDALRasterIO(band, GF_Write, 0, 0, 64, 64, v.data(), 64, 64, GDT_Float32, 0, 0), CE_None);
    }
    GDALClose(ds);
  };
  write(tif, false);
  write(bad, true);
  const std::string q = shell_quote(w.string());
  const RunResult r = furrow("db sea " + q + " --waves jonswap:2:8 --direction 45 --raster " + shell_quote(tif.string()) + " --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  EXPECT_GT(j["tiles_from_raster"].get<std::uint64_t>(), 0u);
  EXPECT_LT(j["tiles_from_raster"].get<std::uint64_t>(), j["tiles_written"].get<std::uint64_t>());
  EXPECT_TRUE(verifies(w));
  auto db = tdb::TerrainDb::open(w);
  ASSERT_TRUE(db);
  int west = 0, east = 0, kept = 0;
  ASSERT_TRUE(db->for_each_tile(tdb::Layer::kOcean, 0u, [&](const tdb::TileInfo& info) -> Status {
    auto blob = db->read_blob(tdb::Layer::kOcean, info.id);
    EXPECT_TRUE(blob);
    auto t = ocean::decode_ocean_tile(*blob);
    EXPECT_TRUE(t);
    const bool is_east = info.id.x >= 2, is_north = info.id.y >= 2;
    if (is_east && is_north) {
      EXPECT_DOUBLE_EQ(t->sea.hs_m, 2.0) << info.id.to_string();
      EXPECT_DOUBLE_EQ(t->sea.direction_deg, 45.0);
      ++kept;
    } else if (is_east) {
      EXPECT_DOUBLE_EQ(t->sea.hs_m, 3.0) << info.id.to_string();
      EXPECT_DOUBLE_EQ(t->sea.tp_s, 10.0);
      EXPECT_DOUBLE_EQ(t->sea.direction_deg, 90.0);
      ++east;
    } else {
      EXPECT_DOUBLE_EQ(t->sea.hs_m, 1.5) << info.id.to_string();
      EXPECT_DOUBLE_EQ(t->sea.tp_s, 6.0);
      ++west;
    }
    EXPECT_EQ(t->sea.spectrum, ocean::Spectrum::kJonswap);
    return Status::Ok();
  }));
  EXPECT_GT(west, 0);
  EXPECT_GT(east, 0);
  EXPECT_GT(kept, 0);
  // A negative period in the raster: one line naming the tile, the stored states unchanged.
  const RunResult b = furrow("db sea " + q + " --waves pm:1:5 --raster " + shell_quote(bad.string()));
  EXPECT_TRUE(clean_failure(b));
  EXPECT_NE(b.err.find("tile 0/"), std::string::npos) << b;
  auto again = tdb::TerrainDb::open(w);
  ASSERT_TRUE(again);
  std::uint64_t still_jonswap = 0;
  ASSERT_TRUE(again->for_each_tile(tdb::Layer::kOcean, 0u, [&](const tdb::TileInfo& info) -> Status {
    auto t = ocean::decode_ocean_tile(*again->read_blob(tdb::Layer::kOcean, info.id));
    still_jonswap += t && t->sea.spectrum == ocean::Spectrum::kJonswap;
    return Status::Ok();
  }));
  EXPECT_EQ(still_jonswap, j["tiles_written"].get<std::uint64_t>());
  EXPECT_TRUE(clean_failure(furrow("db sea " + q + " --waves pm:1:5 --raster " + shell_quote((dir_ / "none.tif").string()))));
}

// furrow ship: the barge of MODEL.md 4 through the program, every contract key; an open hull file
// is refused with one line.
// The single-wheel soil-bin test: the contract's keys at one slip, the sweep and its plot, the
// bulldozing resistance when asked for, and bad input as one line.
TEST(CliWheel, ReportsTheForcesTheSweepAndTheBulldozing) {
  TempDir dir;
  RunResult r = furrow_cmd("wheel --soil sand --load 4905 --radius 0.5 --width 0.4 --slip 0.2 --json", dir.path());
  ASSERT_EQ(r.code, 0) << r;
  json j = parse_json(r);
  for (const char* key : {"sinkage_m", "contact_length_m", "thrust_n", "motion_resistance_n", "compaction_resistance_n",
                          "bulldozing_resistance_n", "drawbar_pull_n", "torque_nm", "bekker_closed_form_sinkage_m", "mohr_coulomb_limit_n"})
    EXPECT_TRUE(j.contains(key) && j[key].is_number()) << key << "\n" << r;
  EXPECT_EQ(j["bulldozing"], false);
  EXPECT_EQ(j["bulldozing_resistance_n"].get<double>(), 0);
  EXPECT_NEAR(j["drawbar_pull_n"].get<double>(), j["thrust_n"].get<double>() - j["motion_resistance_n"].get<double>(), 1e-6);
  EXPECT_LE(j["thrust_n"].get<double>(), j["mohr_coulomb_limit_n"].get<double>());
  r = furrow_cmd("wheel --soil sand --load 4905 --radius 0.5 --width 0.4 --slip 0.2 --bulldozing --json", dir.path());
  ASSERT_EQ(r.code, 0) << r;
  const json b = parse_json(r);
  EXPECT_EQ(b["bulldozing"], true);
  EXPECT_EQ(b["sinkage_m"].get<double>(), j["sinkage_m"].get<double>());
  // Bekker's formula at the wheel's own sinkage: 3.2 kN at 8.3 cm.
  EXPECT_NEAR(b["bulldozing_resistance_n"].get<double>(),
              terra::bulldozing_resistance_n(*terra::find_soil("sand"), b["sinkage_m"].get<double>(), 0.5, 0.4), 1e-6);
  EXPECT_NEAR(b["bulldozing_resistance_n"].get<double>(), 3229, 5);
  EXPECT_NEAR(b["motion_resistance_n"].get<double>(), j["motion_resistance_n"].get<double>() + b["bulldozing_resistance_n"].get<double>(), 1e-6);
  // A tyre aired down to 60 kPa flattens in sand: less sinkage, a flat.
  r = furrow_cmd("wheel --soil sand --load 3678 --radius 0.33 --width 0.21 --tyre-pressure 60 --json", dir.path());
  ASSERT_EQ(r.code, 0) << r;
  const json t = parse_json(r);
  EXPECT_EQ(t["tyre_pressure_kpa"].get<double>(), 60);
  EXPECT_GT(t["tyre_deflection_m"].get<double>(), 0);
  EXPECT_GT(t["flat_length_m"].get<double>(), 0);
  EXPECT_NEAR(t["max_normal_stress_pa"].get<double>(), 60e3, 1);
  const fs::path plot = dir.path() / "sweep.png";
  r = furrow_cmd("wheel --soil snow --slip-sweep --steps 6 --plot " + shell_quote(plot.string()) + " --json", dir.path());
  ASSERT_EQ(r.code, 0) << r;
  j = parse_json(r);
  ASSERT_TRUE(j["sweep"].is_array());
  EXPECT_EQ(j["sweep"].size(), 7u);
  EXPECT_TRUE(fs::exists(plot) && read_file(plot).substr(1, 3) == "PNG") << plot;
  for (const char* bad : {"--soil quicksand", "--plot x.png", "--shear coulomb", "--slip 1", "--load -5", "--layer-depth 0", "--tyre-pressure -3"})
    EXPECT_TRUE(clean_failure(furrow_cmd(std::string("wheel ") + bad, dir.path()))) << bad;
}

TEST_F(Cli, ShipReportsTheBargesHydrostaticsAndRefusesAnOpenHull) {
  const fs::path plot = dir_ / "gz.png";
  const RunResult r = furrow("ship box:100x20x10 --mass 10250000 --kg 4 --plot " + shell_quote(plot.string()) + " --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  for (const char* k : {"volume_m3", "waterplane_area_m2", "draft_m", "trim_deg", "kb_m", "bm_m", "bm_l_m", "gm_m", "gm_l_m", "heave_period_s",
                        "roll_period_s", "pitch_period_s", "gz", "gz_max_m", "gz_max_deg", "avs_deg", "imo"})
    EXPECT_TRUE(j.contains(k)) << k;
  for (const char* k : {"area_0_30_m_rad", "area_0_40_m_rad", "area_30_40_m_rad", "gz_30_m", "gz_max_deg", "gm0_m", "pass"}) EXPECT_TRUE(j["imo"].contains(k)) << k;
  EXPECT_NEAR(j["volume_m3"].get<double>(), 10000, 1e-6);
  EXPECT_NEAR(j["bm_m"].get<double>(), 6.6667, 1e-4);
  EXPECT_NEAR(j["heave_period_s"].get<double>(), 6.34, 0.01);
  ASSERT_EQ(j["gz"].size(), 91u);
  EXPECT_EQ(j["gz"][30][0].get<double>(), 30.0);
  EXPECT_TRUE(fs::exists(plot));
  // An open box as an OBJ file.
  tracks::TriMesh open;
  open.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  open.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}};
  const fs::path obj = dir_ / "open.obj";
  ASSERT_TRUE(tracks::write_mesh(open, obj.string()));
  const RunResult bad = furrow("ship " + shell_quote(obj.string()) + " --mass 100 --kg 0.2");
  EXPECT_TRUE(clean_failure(bad));
  EXPECT_NE(bad.err.find("open"), std::string::npos) << bad;
  // In waves: the contract's keys, the CSV, the plot; bad wave specs are one line.
  const fs::path csv = dir_ / "motion.csv", mplot = dir_ / "motion.png";
  const RunResult w = furrow("ship box:100x20x10 --mass 10250000 --kg 4 --waves regular:10:1 --heading 150 --speed 3 --duration 30 --dt 0.04 --csv " +
                             shell_quote(csv.string()) + " --plot " + shell_quote(mplot.string()) + " --json");
  ASSERT_EQ(w.code, 0) << w;
  const json m = parse_json(w);
  for (const char* k : {"heave_amplitude_m", "pitch_amplitude_deg", "roll_amplitude_deg", "encounter_period_s", "capsized", "capsize_time_s",
                        "wave_hm0_m", "heave_std_m", "pitch_std_deg", "roll_std_deg"})
    EXPECT_TRUE(m.contains(k)) << k;
  EXPECT_NEAR(m["wave_hm0_m"].get<double>(), 4 * std::sqrt(0.5), 0.1);  // a regular wave of 1 m: Hm0 = 4 sqrt(a^2 / 2)
  // Encounter frequency in bow seas at 3 m/s: omega + omega^2 U cos(30) / g.
  const double w0 = 2 * std::numbers::pi / 10, we = w0 + w0 * w0 * 3 * std::cos(30 * std::numbers::pi / 180) / 9.81;
  EXPECT_NEAR(m["encounter_period_s"].get<double>(), 2 * std::numbers::pi / we, 1e-9);
  EXPECT_FALSE(m["capsized"].get<bool>());
  EXPECT_TRUE(fs::exists(csv) && fs::exists(mplot));
  EXPECT_EQ(m["wave_grid_nodes"].get<int>(), 0);  // one component: summed at the vertices
  EXPECT_GT(m["step_us"].get<double>(), 0);
  // An irregular sea goes through the wave grid, unless --wave-grid is negative.
  for (const char* grid : {"0", "-1"}) {
    const RunResult irr = furrow(std::string("ship box:100x20x10 --mass 10250000 --kg 4 --waves jonswap:2:9 --duration 4 --wave-grid ") + grid + " --json");
    ASSERT_EQ(irr.code, 0) << irr;
    const int nodes = parse_json(irr)["wave_grid_nodes"].get<int>();
    if (std::string(grid) == "0") EXPECT_GT(nodes, 100) << irr;
    else EXPECT_EQ(nodes, 0) << irr;
  }
  for (const char* spec : {"regular:0:1", "jonswap:2", "swell:1:2"})
    EXPECT_TRUE(clean_failure(furrow(std::string("ship box:100x20x10 --mass 10250000 --kg 4 --waves ") + spec))) << spec;
  EXPECT_TRUE(clean_failure(furrow("ship box:100x20x10 --mass 10250000 --kg 4 --waves regular:10:1 --speed 80")));
  // RAOs in head seas: in waves three ships long the barge heaves and pitches nearly with them,
  // in waves half a ship long hardly at all (the wave cancels along the hull).
  const fs::path rao = dir_ / "rao.png";
  const RunResult ra = furrow("ship box:100x20x10 --mass 10250000 --kg 4 --rao " + shell_quote(rao.string()) + " --rao-points 2 --json");
  ASSERT_EQ(ra.code, 0) << ra;
  const json rj = parse_json(ra);
  ASSERT_EQ(rj["rao"].size(), 2u);
  EXPECT_LT(rj["rao"][0]["heave_rao"].get<double>(), 0.1);
  EXPECT_GT(rj["rao"][1]["heave_rao"].get<double>(), 0.85);
  EXPECT_GT(rj["rao"][1]["pitch_rao"].get<double>(), 0.85);
  EXPECT_TRUE(fs::exists(rao));
}

// furrow ship --world: a coaster sails east from the synthetic world's south-western bay toward
// the shore through the pager, reading the sea states `db sea` wrote, and runs aground before the
// land with every contract key; starts on land, outside the world, on a world without sea states,
// and --waves beside --world are one line each.
TEST_F(Cli, ShipSailsAWorldAndRunsAground) {
  const fs::path w = dir_ / "bay.furrow";
  ASSERT_EQ(furrow("db synth " + shell_quote(w.string()) + " --size 1025 --spacing 4 --seed 3 --sea-level 5").code, 0);
  const std::string ship = "ship box:60x12x6 --mass 2214000 --kg 3 --world " + shell_quote(w.string());
  const RunResult none = furrow(ship + " --at 300,300 --course 90 --speed 8 --duration 5");
  EXPECT_TRUE(clean_failure(none));
  EXPECT_NE(none.err.find("db sea"), std::string::npos) << none;
  ASSERT_EQ(furrow("db sea " + shell_quote(w.string()) + " --waves regular:8:0.5 --direction 0").code, 0);
  const RunResult r = furrow(ship + " --at 300,300 --course 90 --speed 8 --duration 400 --dt 0.05 --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  for (const char* k : {"grounded", "final_position_m", "distance_m", "ocean_tiles_loaded", "sea_state", "capsized"}) EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_TRUE(j["grounded"].get<bool>()) << j.dump();
  EXPECT_FALSE(j["capsized"].get<bool>());
  EXPECT_GT(j["distance_m"].get<double>(), 1000);
  EXPECT_LT(j["duration_s"].get<double>(), 400);
  EXPECT_GT(j["ocean_tiles_loaded"].get<std::uint64_t>(), 0u);
  EXPECT_EQ(j["sea_state"]["spectrum"].get<std::string>(), "regular");
  EXPECT_NEAR(j["sea_state"]["hs_m"].get<double>(), 1.0, 1e-12);
  // Where it stopped is water at least its draft deep, under the bow too.
  const double x = j["final_position_m"][0].get<double>(), y = j["final_position_m"][1].get<double>();
  const RunResult h = furrow("height " + shell_quote(w.string()) + " " + std::to_string(x + 30) + " " + std::to_string(y) + " --json");
  ASSERT_EQ(h.code, 0) << h;
  EXPECT_LE(parse_json(h)["height_m"].get<double>(), 5.0 - 3.0 + 0.3);
  for (const char* bad : {" --at 2250,250", " --at 9000,250", " --at 300", " --at 300,300 --waves pm:2:8", ""}) {
    const RunResult b = furrow(ship + bad + " --duration 5");
    EXPECT_TRUE(clean_failure(b)) << bad;
  }
}

// =============================================================================================
// furrow stitch
// =============================================================================================

class StitchCli : public ::testing::Test {
 protected:
  void SetUp() override {
    std::vector<float> h(33 * 33);
    for (std::size_t i = 0; i < h.size(); ++i) h[i] = static_cast<float>(std::sin(static_cast<double>(i % 33) * 0.3) + 0.02 * static_cast<double>(i / 33));
    terrain_ = tracks::grid_mesh(h, 33, 33, 0.5, 0.5);
    ASSERT_TRUE(tracks::write_mesh(terrain_, (dir_ / "terrain.obj").string()));
    write("quads.json", R"({"quads": [
      {"corners": [[3.1, 3.2], [4.0, 3.1], [4.1, 3.7], [3.2, 3.8]], "depth": 0.05},
      {"corners": [[3.2, 3.8], [4.1, 3.7], [4.3, 4.3], [3.4, 4.4]], "depth": 0.05},
      {"corners": [[3.0, 3.9], [4.5, 3.5], [4.6, 4.0], [3.1, 4.4]], "depth": 0.08},
      {"corners": [[8.0, 8.0], [10.0, 8.0], [10.0, 9.0], [8.0, 9.0]], "depth": 0.02}]})");
  }
  void write(const std::string& name, const std::string& text) { std::ofstream(dir_ / name) << text; }
  RunResult furrow(const std::string& args) { return furrow_cmd(args, dir_.path()); }
  std::string at(const std::string& name) { return shell_quote((dir_ / name).string()); }

  TempDir dir_;
  tracks::TriMesh terrain_;
};

TEST_F(StitchCli, WritesTheWholeMeshInEveryFormat) {
  for (const char* out : {"out.obj", "out.ply", "out.gltf", "out.glb"}) {
    const RunResult r = furrow("stitch " + at("terrain.obj") + " " + at("quads.json") + " " + at(out) + " --json --check cgal");
    ASSERT_EQ(r.code, 0) << r;
    const json j = parse_json(r);
    EXPECT_EQ(j["quads"].get<int>(), 4);
    EXPECT_EQ(j["check_result"].get<std::string>(), "passed");
    EXPECT_GT(j["patch_triangles"].get<int>(), 100);
    // Read back: a height field with the input's outer border, covering the same area.
    auto m = tracks::read_mesh((dir_ / out).string());
    ASSERT_TRUE(m) << m.error().message;
    EXPECT_EQ(m->triangles.size(), j["triangles_out"].get<std::size_t>()) << out;
    const auto rep = tracks::check_height_field(*m, tracks::border_edges(terrain_));
    EXPECT_TRUE(rep.ok) << out << ": " << rep.message;
    EXPECT_NEAR(rep.area_m2, 16.0 * 16.0, 1e-6) << out;
  }
}

TEST_F(StitchCli, DrawsThePictureOfTheExample) {
  const std::string ex = std::string(FURROW_TEST_DATA_DIR) + "/../../doc/examples/stitch/";
  const RunResult r = furrow_gl_cmd("stitch " + shell_quote(ex + "terrain.obj") + " " + shell_quote(ex + "quads.json") + " " + at("ex.glb") +
                                        " --resolution 0.2 --picture " + at("ex.png") + " --json",
                                    dir_.path());
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(parse_json(r)["quads"].get<int>(), 20);
  EXPECT_GT(fs::file_size(dir_ / "ex.png"), 10000u);
}

struct BadStitch {
  const char* name;
  const char* quads;    // written to bad.json (nullptr: use the good quads)
  const char* args;     // {t} terrain, {q} quads, {o} output
  const char* stderr_has;
};

const BadStitch kBadStitch[] = {
    {"clockwise", R"({"quads": [{"corners": [[3,3],[3,4],[4,4],[4,3]], "depth": 0.05}]})", "{t} {q} {o}", "clockwise"},
    {"not_convex", R"({"quads": [{"corners": [[3,3],[5,3],[4,3.5],[3,5]], "depth": 0.05}]})", "{t} {q} {o}", "not convex"},
    {"outside", R"({"quads": [{"corners": [[30,30],[31,30],[31,31],[30,31]], "depth": 0.05}]})", "{t} {q} {o}", "outside the mesh"},
    {"across_border", R"({"quads": [{"corners": [[15,3],[17,3],[17,4],[15,4]], "depth": 0.05}]})", "{t} {q} {o}", "outside the mesh"},
    {"malformed_json", R"({"quads": [{"corners": [[3,3],)", "{t} {q} {o}", "not valid JSON"},
    {"no_quads_key", R"({"patches": []})", "{t} {q} {o}", "must be"},
    {"three_corners", R"({"quads": [{"corners": [[3,3],[4,3],[4,4]], "depth": 0.05}]})", "{t} {q} {o}", "four"},
    {"string_depth", R"({"quads": [{"corners": [[3,3],[4,3],[4,4],[3,4]], "depth": "deep"}]})", "{t} {q} {o}", "depth"},
    {"negative_depth", R"({"quads": [{"corners": [[3,3],[4,3],[4,4],[3,4]], "depth": -1}]})", "{t} {q} {o}", "depth"},
    {"missing_terrain", nullptr, "{d}/nope.obj {q} {o}", "no such file"},
    {"missing_quads", nullptr, "{t} {d}/nope.json {o}", "no such file"},
    {"garbage_obj", nullptr, "{g} {q} {o}", "cannot read"},
    {"not_a_height_field", nullptr, "{f} {q} {o}", "not a height field"},
    {"unknown_output", nullptr, "{t} {q} {d}/out.xyz", "use .obj"},
    {"bad_resolution", nullptr, "{t} {q} {o} --resolution 0", "--resolution"},
    {"bad_check", nullptr, "{t} {q} {o} --check maybe", "--check"},
    {"folder_as_terrain", nullptr, "{d} {q} {o}", "is a folder, not a file"},
    {"folder_as_quads", nullptr, "{t} {d} {o}", "is a folder, not a file"},
    {"resolution_no_memory_holds", nullptr, "{t} {q} {o} --resolution 0.0001", "use a coarser resolution"},
};

class StitchRejects : public StitchCli, public ::testing::WithParamInterface<BadStitch> {};

TEST_P(StitchRejects, WithOneLine) {
  const BadStitch& c = GetParam();
  if (c.quads != nullptr) write("bad.json", c.quads);
  write("garbage.obj", "v 1 2\nf 1 2 x\nthis is not an obj\n");
  // A mesh that folds: one triangle flipped upside down.
  tracks::TriMesh folded = terrain_;
  std::swap(folded.triangles[100][1], folded.triangles[100][2]);
  ASSERT_TRUE(tracks::write_mesh(folded, (dir_ / "folded.obj").string()));
  std::string args = c.args;
  args = substitute(args, "{t}", at("terrain.obj"));
  args = substitute(args, "{q}", at(c.quads != nullptr ? "bad.json" : "quads.json"));
  args = substitute(args, "{o}", at("out.obj"));
  args = substitute(args, "{g}", at("garbage.obj"));
  args = substitute(args, "{f}", at("folded.obj"));
  args = substitute(args, "{d}", dir_.path().string());
  const RunResult r = furrow("stitch " + args);
  EXPECT_TRUE(clean_failure(r));
  EXPECT_NE(r.err.find(c.stderr_has), std::string::npos) << "stderr should mention \"" << c.stderr_has << "\"\n" << r;
  EXPECT_FALSE(fs::exists(dir_ / "out.obj")) << "a failed stitch left an output behind";
}

INSTANTIATE_TEST_SUITE_P(Table, StitchRejects, ::testing::ValuesIn(kBadStitch), [](const auto& p) { return std::string(p.param.name); });

// =============================================================================================
// furrow drive: tracks laid, stored, verified, the same from another process, deterministic,
// bit-identical on return, and kept through SIGKILL
// =============================================================================================

class DriveCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    base_ = new TempDir();
    pre::SynthParams p;
    p.size = 513;  // 2 x 2 tiles of 256 cells at 1 m
    p.spacing_m = 1.0;
    p.seed = 11;
    pre::SynthOptions o;
    o.threads = 2;
    auto r = pre::synth_world(base_->path() / "w.furrow", p, o);
    ASSERT_TRUE(r) << r.error().message;
  }
  static void TearDownTestSuite() {
    delete base_;
    base_ = nullptr;
  }
  fs::path fresh(const std::string& name) {
    const fs::path to = dir_ / name;
    copy_world(base_->path() / "w.furrow", to);
    return to;
  }
  RunResult furrow(const std::string& args) { return furrow_cmd(args, dir_.path()); }
  static std::map<std::string, std::string> stored_hashes(const fs::path& world, tdb::Layer layer = tdb::Layer::kTracks) {
    std::map<std::string, std::string> out;
    auto db = tdb::TerrainDb::open(world);
    EXPECT_TRUE(db) << db.error().message;
    if (!db) return out;
    EXPECT_TRUE(db->for_each_tile(layer, std::nullopt, [&](const tdb::TileInfo& info) -> Status {
      auto blob = db->read_blob(layer, info.id);
      if (!blob) return std::move(blob).error();
      out[info.id.to_string()] = tracks::blob_hash_hex(*blob);
      return Status::Ok();
    }));
    return out;
  }
  static TempDir* base_;
  TempDir dir_;
};
TempDir* DriveCli::base_ = nullptr;

TEST_F(DriveCli, LaysTracksThatVerifyAndAnotherProcessSeesTheSame) {
  const fs::path w = fresh("a.furrow");
  const RunResult r = furrow("drive --wheel-model ellipse " + shell_quote(w.string()) + " --km 0.4 --json --open-tiles 2");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  for (const char* k : {"km", "wheel_steps", "wheel_steps_per_s", "tiles_touched", "track_bytes", "track_bytes_per_km", "peak_rss_bytes",
                        "tile_hashes", "revisit_mismatches", "write_failures"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_NEAR(j["km"].get<double>(), 0.4, 0.01);
  EXPECT_GT(j["wheel_steps"].get<int>(), 1000);
  EXPECT_GE(j["tiles_touched"].get<int>(), 1);
  EXPECT_EQ(j["write_failures"].get<int>(), 0);
  EXPECT_GT(j["track_bytes"].get<int>(), 1000);
  std::map<std::string, std::string> reported;
  for (const auto& [k, v] : j["tile_hashes"].items()) reported[k] = v.get<std::string>();
  EXPECT_EQ(stored_hashes(w), reported);
  EXPECT_TRUE(verifies(w));
  const RunResult v = furrow("db verify " + shell_quote(w.string()));
  EXPECT_EQ(v.code, 0) << v;
  EXPECT_TRUE(test::every_tracks_tile_exports(w));

  // Freed memory kept for the next stitch (--keep-free-mb, default 128) or handed back after every
  // write (0): the same tiles either way; only the lean drive trims. (Under the sanitizers glibc's
  // heap is empty and the process's memory is the sanitizer's: what is counted means nothing.)
  const fs::path lean = fresh("lean.furrow");
  const RunResult l = furrow("drive --wheel-model ellipse " + shell_quote(lean.string()) + " --km 0.4 --json --open-tiles 2 --keep-free-mb 0");
  ASSERT_EQ(l.code, 0) << l;
  const json lj = parse_json(l);
  EXPECT_EQ(lj["tile_hashes"], j["tile_hashes"]);
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
  EXPECT_EQ(j["heap_trims"].get<int>(), 0);
  EXPECT_LE(j["peak_free_heap_bytes"].get<double>(), 128.0 * 1048576);
  EXPECT_GE(lj["heap_trims"].get<int>(), 1);
  EXPECT_GT(j["peak_free_heap_bytes"].get<double>(), 0);  // the default drive kept what it freed
#endif
}

// With dust, the tracks' commits write the deposit after them but do not merge it (that is the
// tree interval's): a drive whose tiles are stitched beside it, committed on later steps, stores
// the same dust tiles, byte for byte, as one that writes each tile at once, and the same tracks.
TEST_F(DriveCli, DustDepositIsTheSameWhateverTheBuilderThreads) {
  const fs::path a = fresh("dust_a.furrow"), b = fresh("dust_b.furrow");
  const std::string args = " --wheel-model ellipse --vehicle truck --soil sand@0.1 --speed 15 --km 0.6 --route loop --open-tiles 1 --dust --wind 2,1 --json";
  const RunResult ra = furrow("drive " + shell_quote(a.string()) + args + " --build-threads 0");
  const RunResult rb = furrow("drive " + shell_quote(b.string()) + args + " --build-threads 2");
  ASSERT_EQ(ra.code, 0) << ra;
  ASSERT_EQ(rb.code, 0) << rb;
  const json ja = parse_json(ra), jb = parse_json(rb);
  EXPECT_GE(jb["background_tile_writes"].get<int>(), 1);
  EXPECT_EQ(jb["tile_hashes"], ja["tile_hashes"]);
  const auto dust_a = stored_hashes(a, tdb::Layer::kDust);
  EXPECT_FALSE(dust_a.empty());
  EXPECT_EQ(stored_hashes(b, tdb::Layer::kDust), dust_a);
  EXPECT_DOUBLE_EQ(jb["dust_settled_kg"].get<double>(), ja["dust_settled_kg"].get<double>());
}

// A truck on 10 cm of sand at 15 m/s with a wind: the dust keys of the contract, a mass balance
// that holds, snapshots that `furrow dust` and OctoMap's tools read, a deposit that verifies and
// that `furrow height` sees; bad snapshots and points are one line.
TEST_F(DriveCli, DustPlumeSnapshotsAndDepositEndToEnd) {
  const fs::path w = fresh("dust.furrow");
  const fs::path out = dir_ / "plume";
  const RunResult r = furrow("drive --wheel-model ellipse " + shell_quote(w.string()) + " --vehicle truck --soil sand@0.1 --speed 15 --km 0.25 --dust --wind 2,1 --dust-out " +
                             shell_quote(out.string()) + " --dust-snapshot-s 5 --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  for (const char* k : {"dust_emitted_kg", "dust_airborne_kg", "dust_settled_kg", "dust_escaped_kg", "dust_emitted_kg_by_class", "dust_silt_percent",
                        "vehicle_mass_kg", "dust_peak_voxels", "dust_peak_bytes", "dust_regions_peak", "dust_snapshots"})
    EXPECT_TRUE(j.contains(k)) << k;
  const double emitted = j["dust_emitted_kg"].get<double>();
  ASSERT_GT(emitted, 0);
  EXPECT_NEAR(j["dust_airborne_kg"].get<double>() + j["dust_settled_kg"].get<double>() + j["dust_escaped_kg"].get<double>(), emitted, 1e-3 * emitted);
  const json& by = j["dust_emitted_kg_by_class"];
  EXPECT_LT(by["pm2_5"].get<double>(), by["pm10"].get<double>());
  EXPECT_LT(by["pm10"].get<double>(), by["pm30"].get<double>());
  EXPECT_DOUBLE_EQ(by["pm30"].get<double>(), emitted);  // dry sand: no spray
  EXPECT_DOUBLE_EQ(j["dust_silt_percent"].get<double>(), 4.0);
  EXPECT_DOUBLE_EQ(j["vehicle_mass_kg"].get<double>(), 12000.0);
  EXPECT_GT(j["dust_peak_voxels"].get<double>(), 0);
  EXPECT_GE(j["dust_regions_peak"].get<int>(), 1);
  const json& snaps = j["dust_snapshots"];
  ASSERT_GE(snaps.size(), 2u);  // every 5 s and at the end
  const json& last = snaps.back();
  for (const char* k : {"path_bt", "path_ot", "time_s", "origin_m", "resolution_m"}) EXPECT_TRUE(last.contains(k)) << k;
  const std::string ot = last["path_ot"].get<std::string>(), bt = last["path_bt"].get<std::string>();
  EXPECT_TRUE(fs::exists(ot) && fs::exists(bt));
  const double ox = last["origin_m"][0].get<double>(), oy = last["origin_m"][1].get<double>(), oz = last["origin_m"][2].get<double>();
  // The point at the tree's origin is inside its region; the LOS across it has the contract's keys.
  const RunResult at = furrow("dust " + shell_quote(ot) + " --json --at " + std::to_string(ox) + "," + std::to_string(oy) + "," + std::to_string(oz));
  ASSERT_EQ(at.code, 0) << at;
  EXPECT_GE(parse_json(at)["concentration_mg_m3"].get<double>(), 0);
  const RunResult los = furrow("dust " + shell_quote(ot) + " --json --los " + std::to_string(ox - 200) + "," + std::to_string(oy) + "," +
                               std::to_string(oz + 1) + ":" + std::to_string(ox + 200) + "," + std::to_string(oy) + "," + std::to_string(oz + 1));
  ASSERT_EQ(los.code, 0) << los;
  const json l = parse_json(los);
  for (const char* k : {"optical_depth", "transmittance", "visibility_m"}) EXPECT_TRUE(l.contains(k)) << k;
  EXPECT_NEAR(l["transmittance"].get<double>(), std::exp(-l["optical_depth"].get<double>()), 1e-12);
  // OctoMap's own tool reads the .bt.
  if (std::system("command -v bt2vrml > /dev/null 2>&1") == 0) {
    EXPECT_EQ(std::system(("bt2vrml " + shell_quote(bt) + " > /dev/null 2>&1").c_str()), 0);
  }
  // Bad snapshots and points: one line, non-zero.
  const RunResult outside = furrow("dust " + shell_quote(ot) + " --at 1e7,0,0");
  EXPECT_TRUE(clean_failure(outside));
  EXPECT_NE(outside.err.find("outside every snapshot"), std::string::npos) << outside;
  const RunResult given_bt = furrow("dust " + shell_quote(bt) + " --at 1,1,1");
  EXPECT_TRUE(clean_failure(given_bt));
  EXPECT_NE(given_bt.err.find(".bt"), std::string::npos) << given_bt;
  const fs::path cut = dir_ / "cut.ot";
  fs::copy_file(ot, cut);
  fs::resize_file(cut, fs::file_size(cut) - 5);
  const RunResult truncated = furrow("dust " + shell_quote(cut.string()) + " --at 1,1,1");
  EXPECT_TRUE(clean_failure(truncated));
  EXPECT_NE(truncated.err.find("truncated"), std::string::npos) << truncated;
  EXPECT_TRUE(clean_failure(furrow("dust " + shell_quote(ot) + " --los 1,2,3")));
  // A region given twice (the file, or a copy of it) is refused: it counted the dust twice.
  const fs::path copy = dir_ / "copy.ot";
  fs::copy_file(ot, copy);
  for (const std::string& twice : {shell_quote(ot) + " " + shell_quote(ot), shell_quote(ot) + " " + shell_quote(copy.string())}) {
    const RunResult dup = furrow("dust " + twice + " --at " + std::to_string(ox) + "," + std::to_string(oy) + "," + std::to_string(oz));
    EXPECT_TRUE(clean_failure(dup));
    EXPECT_NE(dup.err.find("cover the same ground"), std::string::npos) << dup;
  }
  // The deposit: in the dust layer, verified, named by info.
  EXPECT_GT(j["dust_deposit_kg"].get<double>(), 0);
  EXPECT_TRUE(verifies(w));
  const RunResult info = furrow("db info " + shell_quote(w.string()));
  EXPECT_NE(info.out.find("dust"), std::string::npos) << info;
  const RunResult h = furrow("height " + shell_quote(w.string()) + " 100 100 --json");
  ASSERT_EQ(h.code, 0) << h;
  EXPECT_TRUE(parse_json(h).contains("dust_m"));
  // The export burns the deposit in over the tracks.
  const RunResult e = furrow("db export " + shell_quote(w.string()) + " " + shell_quote((dir_ / "dusty.tif").string()) + " --with-tracks --json");
  ASSERT_EQ(e.code, 0) << e;
  EXPECT_GT(parse_json(e)["samples_dusted"].get<int>(), 0);
}

TEST_F(DriveCli, HeightSeesTheRuts) {
  const fs::path w = fresh("h.furrow");
  const RunResult d = furrow("drive --wheel-model ellipse " + shell_quote(w.string()) + " --km 0.3 --json");
  ASSERT_EQ(d.code, 0) << d;
  // Across the loop where it starts (its east point, heading north): the truck's two ruts.
  const json loop = parse_json(d)["loops"][0];
  EXPECT_EQ(loop["water_points"].get<int>(), 0);  // the loop found land
  const double cx = loop["centre_m"][0].get<double>(), cy = loop["centre_m"][1].get<double>(), r = loop["radius_m"].get<double>();
  double deepest = 0;
  for (double x = cx + r - 3.5; x <= cx + r + 3.5; x += 0.2) {
    const RunResult h = furrow("height " + shell_quote(w.string()) + " " + std::to_string(x) + " " + std::to_string(cy + 0.5) + " --json");
    ASSERT_EQ(h.code, 0) << h;
    const json j = parse_json(h);
    EXPECT_TRUE(j["tracks"].get<bool>());
    deepest = std::min(deepest, j["height_m"].get<double>() - j["terrain_height_m"].get<double>());
  }
  EXPECT_LT(deepest, -0.005) << "no rut below the terrain across the trail";
}

TEST_F(DriveCli, ExportWithTracksBurnsTheRutsIn) {
  const fs::path w = fresh("e.furrow");
  ASSERT_EQ(furrow("drive --wheel-model ellipse " + shell_quote(w.string()) + " --km 0.3").code, 0);
  const fs::path plain = dir_ / "plain.tif", burned = dir_ / "burned.tif";
  ASSERT_EQ(furrow("db export " + shell_quote(w.string()) + " " + shell_quote(plain.string())).code, 0);
  const RunResult r = furrow("db export " + shell_quote(w.string()) + " " + shell_quote(burned.string()) + " --with-tracks --json");
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_GT(parse_json(r)["samples_burned"].get<int>(), 50);
  GDALAllRegister();
  GDALDatasetH a = GDALOpen(plain.c_str(), GA_ReadOnly), b = GDALOpen(burned.c_str(), GA_ReadOnly);
  ASSERT_TRUE(a && b);
  const int nx = GDALGetRasterXSize(a), ny = GDALGetRasterYSize(a);
  std::vector<float> pa(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny)), pb(pa.size());
  ASSERT_EQ(GDALRasterIO(GDALGetRasterBand(a, 1), GF_Read, 0, 0, nx, ny, pa.data(), nx, ny, GDT_Float32, 0, 0), CE_None);
  ASSERT_EQ(GDALRasterIO(GDALGetRasterBand(b, 1), GF_Read, 0, 0, nx, ny, pb.data(), nx, ny, GDT_Float32, 0, 0), CE_None);
  GDALClose(a);
  GDALClose(b);
  int lower = 0;
  float deepest = 0;
  for (std::size_t k = 0; k < pa.size(); ++k) {
    lower += pb[k] < pa[k] - 1e-4f;
    deepest = std::min(deepest, pb[k] - pa[k]);
  }
  EXPECT_GT(lower, 50);
  EXPECT_LT(deepest, -0.01f);
  EXPECT_GT(deepest, -0.5f);
}

TEST_F(DriveCli, SameSeedAndRouteGiveTheSameTracks) {
  const fs::path a = fresh("a.furrow"), b = fresh("b.furrow");
  const RunResult ra = furrow("drive --wheel-model ellipse " + shell_quote(a.string()) + " --km 0.3 --route random --seed 5 --json");
  const RunResult rb = furrow("drive --wheel-model ellipse " + shell_quote(b.string()) + " --km 0.3 --route random --seed 5 --json --cache-mb 8");
  ASSERT_EQ(ra.code, 0) << ra;
  ASSERT_EQ(rb.code, 0) << rb;
  EXPECT_EQ(parse_json(ra)["tile_hashes"], parse_json(rb)["tile_hashes"]);
  EXPECT_FALSE(parse_json(ra)["tile_hashes"].empty());
  EXPECT_EQ(stored_hashes(a), stored_hashes(b));
}

// Tiles the vehicles leave are stitched beside the drive (--build-threads, here up to two writes at
// once, one tile open at a time so that the loop leaves and comes back to tiles) and committed in
// order: the same tiles as a drive that stitches each on its own thread, waiting.
TEST_F(DriveCli, TilesStitchedBesideTheDriveAreThoseWrittenAtOnce) {
  const fs::path a = fresh("a.furrow"), b = fresh("b.furrow");
  const std::string args = " --km 0.6 --route loop --open-tiles 1 --json --wheel-model ellipse";
  const RunResult ra = furrow("drive " + shell_quote(a.string()) + args + " --build-threads 0");
  const RunResult rb = furrow("drive " + shell_quote(b.string()) + args + " --build-threads 2 --pace 400");
  ASSERT_EQ(ra.code, 0) << ra;
  ASSERT_EQ(rb.code, 0) << rb;
  const json ja = parse_json(ra), jb = parse_json(rb);
  EXPECT_EQ(ja["build_threads"].get<int>(), 0);
  EXPECT_EQ(jb["build_threads"].get<int>(), 2);
  EXPECT_EQ(ja["background_tile_writes"].get<int>(), 0);
  EXPECT_GE(jb["background_tile_writes"].get<int>(), 2);
  EXPECT_LT(jb["background_tile_writes"].get<int>(), jb["tile_writes"].get<int>());  // the end's writes are at once
  EXPECT_EQ(jb["tile_writes"], ja["tile_writes"]);
  EXPECT_GE(ja["tiles_revisited"].get<int>(), 1);
  EXPECT_EQ(jb["tiles_revisited"], ja["tiles_revisited"]);
  EXPECT_EQ(jb["revisit_mismatches"].get<int>(), 0);
  EXPECT_EQ(jb["tile_hashes"], ja["tile_hashes"]);
  EXPECT_EQ(stored_hashes(b), stored_hashes(a));
  EXPECT_TRUE(verifies(b));
  // --pace 400: no faster than 400 simulated seconds a second (0.6 km at 8 m/s: 75 s, so 0.19 s at least).
  EXPECT_GE(jb["seconds"].get<double>(), 0.6e3 / 8 / 400);
  EXPECT_GT(jb["step_ms_p99"].get<double>(), 0);
  // At once, a step that stitches a tile takes far longer than 99 % of them (a few writes in
  // thousands of steps); p99 is its bucket's upper edge, 9 % over the step it holds.
  EXPECT_LT(4 * ja["step_ms_p99"].get<double>(), ja["step_ms_max"].get<double>());
  EXPECT_NE(furrow("drive " + shell_quote(b.string()) + " --km 0.1 --build-threads 17").code, 0);
  EXPECT_NE(furrow("drive " + shell_quote(b.string()) + " --km 0.1 --pace -1").code, 0);
}

TEST_F(DriveCli, ReturningOverTheTrailFindsItAsWritten) {
  // A loop of about 0.97 km driven 1.2 km with one open tile: the first tiles are written and
  // dropped, then read back when the loop comes round (the drive fails if one differs).
  const fs::path w = fresh("loop.furrow");
  const RunResult r = furrow("drive --wheel-model ellipse " + shell_quote(w.string()) + " --km 1.2 --route loop --open-tiles 1 --json --speed 12");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  EXPECT_GT(j["tiles_revisited"].get<int>(), 0);
  EXPECT_EQ(j["revisit_mismatches"].get<int>(), 0);
  EXPECT_TRUE(verifies(w));
}

TEST_F(DriveCli, KilledMidDriveKeepsEveryCommittedTile) {
  const fs::path w = fresh("kill.furrow"), log = dir_ / "commits.log";
  const std::string cmd = shell_quote(FURROW_BINARY) + " drive --wheel-model ellipse " + shell_quote(w.string()) + " --km 5 --open-tiles 1 --speed 15 --commit-log " +
                          shell_quote(log.string());
  // Start, let it commit some tiles, kill it with SIGKILL.
  const RunResult r = run_shell("( " + cmd + " & pid=$!; sleep 2.5; kill -9 $pid; wait $pid; true )", dir_.path());
  EXPECT_EQ(r.code, 0) << r;
  std::ifstream in(log);
  std::vector<std::string> committed;
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) committed.push_back(line);
  ASSERT_FALSE(committed.empty()) << "no tile was committed before the kill";
  EXPECT_TRUE(verifies(w));
  const auto stored = stored_hashes(w);
  for (const auto& id : committed) EXPECT_TRUE(stored.count(id)) << "committed tile " << id << " is missing after the kill";
}

// The deposit in the world (g), summed over the dust layer's tiles.
double stored_deposit_g(const fs::path& world) {
  auto db = tdb::TerrainDb::open(world);
  EXPECT_TRUE(db);
  double g = 0;
  if (!db) return g;
  const double area = db->meta().spacing_x_m * db->meta().spacing_y_m;
  EXPECT_TRUE(db->for_each_tile(tdb::Layer::kDust, 0u, [&](const tdb::TileInfo& info) -> Status {
    auto t = dust::decode_dust_tile(*db->read_blob(tdb::Layer::kDust, info.id));
    EXPECT_TRUE(t) << info.id.to_string();
    if (t) g += t->total_grams(area);
    return Status::Ok();
  }));
  return g;
}

// The deposit persists: a second drive over the world reads the stored dust tiles and adds to them.
TEST_F(DriveCli, DustDepositAccumulatesAcrossRuns) {
  const fs::path w = fresh("dust2.furrow");
  const std::string cmd = "drive --wheel-model ellipse " + shell_quote(w.string()) + " --vehicle truck --soil sand --speed 15 --km 0.15 --dust --json";
  const RunResult a = furrow(cmd);
  ASSERT_EQ(a.code, 0) << a;
  const double first = stored_deposit_g(w);
  EXPECT_NEAR(first, parse_json(a)["dust_deposit_kg"].get<double>() * 1e3, 1e-3 * first + 1e-9);
  ASSERT_GT(first, 0);
  const RunResult b = furrow(cmd);
  ASSERT_EQ(b.code, 0) << b;
  const double second = stored_deposit_g(w);
  EXPECT_NEAR(second - first, parse_json(b)["dust_deposit_kg"].get<double>() * 1e3, 1e-3 * second);
  EXPECT_TRUE(verifies(w));
}

// SIGKILL during a dusty drive: the world opens and verifies, the tracks committed are there, and
// the dust tiles written after each tracks commit decode.
TEST_F(DriveCli, KilledMidDustyDriveLeavesAWorldThatVerifies) {
  const fs::path w = fresh("killdust.furrow"), log = dir_ / "commits-dust.log";
  const std::string cmd = shell_quote(FURROW_BINARY) + " drive --wheel-model ellipse " + shell_quote(w.string()) +
                          " --km 40 --open-tiles 1 --speed 15 --soil sand --dust --commit-log " + shell_quote(log.string());
  const RunResult r = run_shell("( " + cmd + " & pid=$!; sleep 9; kill -9 $pid; wait $pid; true )", dir_.path());
  EXPECT_EQ(r.code, 0) << r;
  EXPECT_TRUE(verifies(w));
  std::ifstream in(log);
  std::vector<std::string> committed;
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) committed.push_back(line);
  const auto stored = stored_hashes(w);
  for (const auto& id : committed) EXPECT_TRUE(stored.count(id)) << "committed tile " << id << " is missing after the kill";
  EXPECT_GT(stored_deposit_g(w), 0) << "no dust tile was written back before the kill";
}

TEST_F(DriveCli, VerifyNamesACorruptTracksTile) {
  const fs::path w = fresh("c.furrow");
  ASSERT_EQ(furrow("drive --wheel-model ellipse " + shell_quote(w.string()) + " --km 0.2").code, 0);
  {
    auto db = tdb::TerrainDb::open(w, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    std::optional<tdb::TileInfo> first;
    ASSERT_TRUE(db->for_each_tile(tdb::Layer::kTracks, std::nullopt, [&](const tdb::TileInfo& i) -> Status {
      if (!first) first = i;
      return Status::Ok();
    }));
    ASSERT_TRUE(first);
    auto blob = db->read_blob(tdb::Layer::kTracks, first->id);
    ASSERT_TRUE(blob);
    (*blob)[blob->size() / 2] ^= 0x40;
    tdb::TileWrite tw;
    tw.layer = tdb::Layer::kTracks;
    tw.id = first->id;
    tw.blob = *blob;
    ASSERT_TRUE(db->write_tiles({&tw, 1}));
  }
  const RunResult v = furrow("db verify " + shell_quote(w.string()));
  EXPECT_TRUE(clean_failure(v));
  EXPECT_NE(v.err.find("tracks"), std::string::npos) << v;
}

struct BadDrive {
  const char* name;
  const char* args;
  const char* stderr_has;
};
const BadDrive kBadDrive[] = {
    {"zero_km", "--km 0", "--km"},
    {"nan_speed", "--speed nan", "--speed"},
    {"unknown_soil", "--soil lava", "--soil"},
    {"unknown_vehicle", "--vehicle tank", "tank"},
    {"missing_route_file", "--route /nonexistent/route.txt", "route"},
    {"zero_cache", "--cache-mb 0", "--cache-mb"},
    {"too_many_vehicles", "--vehicles 99", "--vehicles"},
    {"unknown_depth_model", "--depth-model hooke", "--depth-model"},
    {"nan_tread", "--tread nan", "--tread"},
    {"tiny_step", "--dt 1e-9", "--dt"},  // billions of steps: a hang, refused
    {"negative_tread", "--tread -1", "--tread"},
    {"soil_map_unknown_default", "--soil map", "quicksand"},  // the world's default soil set to an unknown name below
};

class DriveRejects : public DriveCli, public ::testing::WithParamInterface<BadDrive> {};

TEST_P(DriveRejects, WithOneLineAndTheWorldUntouched) {
  const fs::path w = fresh("bad.furrow");
  if (std::string(GetParam().name) == "soil_map_unknown_default") {
    auto db = tdb::TerrainDb::open(w, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db && db->set_meta_value("default_soil", "quicksand"));
  }
  const std::string before = read_file(w);
  const RunResult r = furrow(std::string("drive ") + shell_quote(w.string()) + " " + GetParam().args);
  EXPECT_TRUE(clean_failure(r));
  EXPECT_NE(r.err.find(GetParam().stderr_has), std::string::npos) << r;
  EXPECT_TRUE(stored_hashes(w).empty());
  EXPECT_TRUE(verifies(w));
}

INSTANTIATE_TEST_SUITE_P(Table, DriveRejects, ::testing::ValuesIn(kBadDrive), [](const auto& p) { return std::string(p.param.name); });

TEST(DriveCliMissing, MissingWorldIsOneLine) {
  TempDir dir;
  const RunResult r = furrow_cmd("drive " + shell_quote((dir.path() / "none.furrow").string()), dir.path());
  EXPECT_TRUE(clean_failure(r));
}

}  // namespace

namespace {

// =============================================================================================
// furrow db soil and furrow db mesh
// =============================================================================================

// Soft ground (the rigid wheel's traction, the default): the car, the truck and the rover on snow,
// mud and sand, on loops and random walks over a gentle slope (1 %): every drive exits 0, either
// driving its distance or saying who got stuck where and why; the world verifies; the JSON has
// the traction figures.
TEST(SoftGroundCli, EveryVehicleOnEverySoilFinishesOrSaysWhereItStuck) {
  TempDir dir;
  const fs::path base = test::make_ramp_world(dir / "ramp.furrow", 0.01);
  std::size_t finished = 0, stuck = 0;
  int k = 0;
  for (const char* vehicle : {"car", "truck", "rover"})
    for (const char* soil : {"snow", "mud", "sand"}) {
      const fs::path w = dir / (std::string(vehicle) + "_" + soil + ".furrow");
      copy_world(base, w);
      const std::string route = k++ % 2 == 0 ? "loop" : "random";
      const RunResult r = furrow_cmd("drive " + shell_quote(w.string()) + " --vehicle " + vehicle + " --soil " + soil + " --route " + route +
                                         " --km 0.1 --json",
                                     dir.path());
      ASSERT_EQ(r.code, 0) << r;
      const json j = parse_json(r);
      for (const char* key : {"vehicles_stuck", "stuck", "slip_mean", "wheel_model"}) EXPECT_TRUE(j.contains(key)) << key;
      EXPECT_EQ(j["wheel_model"], "arc");
      EXPECT_GE(j["slip_mean"].get<double>(), 0.0);
      EXPECT_LE(j["slip_mean"].get<double>(), 0.95 + 1e-9);
      EXPECT_EQ(j["vehicles_stuck"].get<std::size_t>(), j["stuck"].size());
      if (j["stuck"].empty()) {
        EXPECT_NEAR(j["km"].get<double>(), 0.1, 0.002) << vehicle << " on " << soil;
        ++finished;
      } else {
        const json& s = j["stuck"][0];
        EXPECT_EQ(s["vehicle"], 0);
        EXPECT_LT(s["km"].get<double>(), 0.1) << vehicle << " on " << soil;
        const std::string cause = s["cause"].get<std::string>();
        EXPECT_TRUE(cause == "traction" || cause == "sinkage" || cause == "high-centred" || cause == "water") << cause;
        EXPECT_EQ(s["position_m"].size(), 2u);
        ++stuck;
      }
      EXPECT_TRUE(verifies(w)) << vehicle << " on " << soil;
    }
  // The 6 x 6 truck gets through the snow on its frozen base; the car does not.
  EXPECT_GT(finished, 0u);
  EXPECT_GT(stuck, 0u);
}

// The soil map carries each layer's depth ("SOIL@DEPTH" in its tiles, set by db soil): a car on
// 12 cm of snow over frozen ground rides on the base, its ruts no deeper than the layer.
TEST(SoftGroundCli, TheSoilMapCarriesTheLayersDepth) {
  TempDir dir;
  const fs::path w = test::make_ramp_world(dir / "ramp.furrow", 0.01);
  const std::string q = shell_quote(w.string());
  ASSERT_EQ(furrow_cmd("db soil " + q + " --default mud@0.3", dir.path()).code, 0);
  const RunResult t = furrow_cmd("db soil " + q + " --tile 0/1/1 --soil snow@0.12", dir.path());
  ASSERT_EQ(t.code, 0) << t;
  const RunResult h = furrow_cmd("height " + q + " 300 300 --json", dir.path());
  ASSERT_EQ(h.code, 0) << h;
  EXPECT_EQ(parse_json(h)["soil"], "snow@0.12");
  const RunResult r = furrow_cmd("drive " + q + " --vehicle car --route loop --km 0.3 --json", dir.path());
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  EXPECT_GT(j["wheel_steps_by_soil"]["snow@0.12"].get<int>(), 0) << j["wheel_steps_by_soil"].dump();
  auto db = tdb::TerrainDb::open(w);
  ASSERT_TRUE(db);
  double deepest_snow = 0, deepest_mud = 0;
  std::size_t patches = 0;
  ASSERT_TRUE(db->for_each_tile(tdb::Layer::kTracks, std::uint32_t{0}, [&](const tdb::TileInfo& info) -> Status {
    auto blob = db->read_blob(tdb::Layer::kTracks, info.id);
    if (!blob) return std::move(blob).error();
    auto tile = tracks::decode_track_tile(*blob);
    if (!tile) return std::move(tile).error();
    for (const auto& p : tile->patches) {
      double cx = 0, cy = 0;
      for (const auto& c : p.quad.corners) cx += c.x / 4, cy += c.y / 4;
      const bool snow = cx > 257 && cy > 257;  // tile 0/1/1, with a metre's margin for the quad
      const bool mud = cx < 255 || cy < 255;
      if (mud) deepest_mud = std::max(deepest_mud, p.depth_m);
      if (snow) deepest_snow = std::max(deepest_snow, p.depth_m);
      ++patches;
    }
    return Status::Ok();
  }));
  EXPECT_GT(patches, 0u);
  EXPECT_GT(deepest_snow, 0.05);
  EXPECT_LE(deepest_snow, 0.12 + 1e-3);  // the snow's layer
  EXPECT_LE(deepest_mud, 0.3 + 1e-3);    // the mud's, where the loop (starting at (410, 256), north) reaches it
  EXPECT_TRUE(clean_failure(furrow_cmd("db soil " + q + " --default snow@-1", dir.path())));
  EXPECT_TRUE(verifies(w));
}

class SoilCli : public DriveCli {};

TEST_F(SoilCli, TileDefaultAndRuleAreWhatHeightAndTheDriveSee) {
  const fs::path w = fresh("soil.furrow");
  const std::string q = shell_quote(w.string());
  ASSERT_EQ(furrow("db soil " + q + " --default sand").code, 0);
  const RunResult t = furrow("db soil " + q + " --tile 0/0/1 --soil snow --json");
  ASSERT_EQ(t.code, 0) << t;
  EXPECT_EQ(parse_json(t)["tiles_written"].get<int>(), 1);
  auto soil_at = [&](double x, double y) {
    const RunResult r = furrow("height " + q + " " + std::to_string(x) + " " + std::to_string(y) + " --json");
    EXPECT_EQ(r.code, 0) << r;
    return parse_json(r)["soil"].get<std::string>();
  };
  EXPECT_EQ(soil_at(100, 400), "snow");
  EXPECT_EQ(soil_at(100, 100), "sand");
  // The loop (kept to land: about (179, 256), 46 m) crosses tiles 0/0/0 and 0/0/1: the wheels meet
  // both soils, and the world verifies.
  const RunResult d = furrow("drive --wheel-model ellipse " + q + " --km 0.5 --vehicle rover --json");  // a 12 t truck would sink out of sight in snow
  ASSERT_EQ(d.code, 0) << d;
  const json j = parse_json(d);
  EXPECT_EQ(j["soil"], "map");
  EXPECT_GT(j["wheel_steps_by_soil"]["snow"].get<int>(), 0);
  EXPECT_GT(j["wheel_steps_by_soil"]["sand"].get<int>(), 0);
  EXPECT_TRUE(verifies(w));
  // A rule on slope: every cell gets one of the rule's soils.
  const RunResult r = furrow("db soil " + q + " --rule \"mud:slope>0.3, grass\" --json");
  ASSERT_EQ(r.code, 0) << r;
  const json rj = parse_json(r);
  EXPECT_EQ(rj["tiles_written"].get<int>(), 4);
  std::uint64_t cells = 0;
  for (const auto& [k, v] : rj["cells_by_soil"].items()) {
    EXPECT_TRUE(k == "mud" || k == "grass") << k;
    cells += v.get<std::uint64_t>();
  }
  EXPECT_EQ(cells, 512u * 512u);
  EXPECT_TRUE(verifies(w));
}

TEST_F(SoilCli, RasterOfClassCodesBecomesTheSoilMap) {
  const fs::path w = fresh("raster.furrow"), tif = dir_ / "classes.tif";
  GDALAllRegister();
  {
    // 128 x 128 pixels of 4 m over the 512 m world: code 1 west of x = 256, 2 east, a nodata block.
    GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), tif.c_str(), 128, 128, 1, GDT_Int16, nullptr);
    ASSERT_NE(ds, nullptr);
    double gt[6] = {0.0, 4.0, 0.0, 512.0, 0.0, -4.0};
    GDALSetGeoTransform(ds, gt);
    GDALRasterBandH band = GDALGetRasterBand(ds, 1);
    GDALSetRasterNoDataValue(band, -1);
    std::vector<std::int16_t> v(128 * 128);
    for (int r = 0; r < 128; ++r)
      for (int c = 0; c < 128; ++c) v[static_cast<std::size_t>(r) * 128 + static_cast<std::size_t>(c)] = (r < 8 && c < 8) ? -1 : (c < 64 ? 1 : 2);
    ASSERT_EQ(GDALRasterIO(band, GF_Write, 0, 0, 128, 128, v.data(), 128, 128, GDT_Int16, 0, 0), CE_None);
    GDALClose(ds);
  }
  const std::string q = shell_quote(w.string());
  const RunResult r = furrow("db soil " + q + " --raster " + shell_quote(tif.string()) + " --classes 1=mud,2=snow --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  EXPECT_EQ(j["cells_default"].get<int>(), 32 * 32);  // the nodata block (north-west corner, 32 m square)
  EXPECT_EQ(j["cells_from_raster"].get<int>(), 512 * 512 - 32 * 32);
  auto soil_at = [&](double x, double y) {
    const RunResult h = furrow("height " + q + " " + std::to_string(x) + " " + std::to_string(y) + " --json");
    EXPECT_EQ(h.code, 0) << h;
    return parse_json(h)["soil"].get<std::string>();
  };
  EXPECT_EQ(soil_at(100, 200), "mud");
  EXPECT_EQ(soil_at(300, 200), "snow");
  EXPECT_EQ(soil_at(10, 505), "grass");  // nodata: the world's default
  EXPECT_TRUE(verifies(w));
  // Codes --classes does not map (or a raster beside the world): no cell takes a class, which is
  // a mistake to say, not "tiles written".
  const RunResult none = furrow("db soil " + q + " --raster " + shell_quote(tif.string()) + " --classes 7=sand");
  EXPECT_TRUE(clean_failure(none));
  EXPECT_NE(none.err.find("no cell of the world took a class"), std::string::npos) << none;
  EXPECT_TRUE(verifies(w));
}

using BadSoil = BadDrive;  // a name, the arguments, what stderr must say
const BadSoil kBadSoil[] = {
    {"nothing_to_do", "", "--default"},
    {"unknown_default", "--default lava", "lava"},
    {"bad_rule", "--rule \"sand:depth<3\"", "sand:depth<3"},
    {"unknown_rule_soil", "--rule quicksand", "quicksand"},
    {"tile_without_soil", "--tile 0/0/0", "--soil"},
    {"tile_outside", "--tile 0/7/7 --soil sand", "0/7/7"},
    {"tile_not_an_id", "--tile north --soil sand", "LEVEL/X/Y"},
    {"raster_without_classes", "--raster x.tif", "--classes"},
    {"bad_classes", "--raster x.tif --classes 1:sand", "CODE=SOIL"},
    {"missing_raster", "--raster /nonexistent.tif --classes 1=sand", "nonexistent"},
};

class SoilRejects : public DriveCli, public ::testing::WithParamInterface<BadSoil> {};

TEST_P(SoilRejects, WithOneLineAndTheWorldUntouched) {
  const fs::path w = fresh("bad.furrow");
  const std::string before = read_file(w);
  const RunResult r = furrow(std::string("db soil ") + shell_quote(w.string()) + " " + GetParam().args);
  EXPECT_TRUE(clean_failure(r)) << r;
  EXPECT_NE(r.err.find(GetParam().stderr_has), std::string::npos) << r;
  auto db = tdb::TerrainDb::open(w);
  ASSERT_TRUE(db);
  EXPECT_EQ(db->count_tiles(tdb::Layer::kSoil)->total(), 0u);
  EXPECT_EQ(db->meta().default_soil, "grass");
}

INSTANTIATE_TEST_SUITE_P(Table, SoilRejects, ::testing::ValuesIn(kBadSoil), [](const auto& p) { return std::string(p.param.name); });

TEST_F(SoilCli, FloatRasterIsNotAClassMap) {
  const fs::path w = fresh("f.furrow"), tif = dir_ / "heights.tif";
  ASSERT_EQ(furrow("db export " + shell_quote(w.string()) + " " + shell_quote(tif.string())).code, 0);
  const RunResult r = furrow("db soil " + shell_quote(w.string()) + " --raster " + shell_quote(tif.string()) + " --classes 1=sand");
  EXPECT_TRUE(clean_failure(r));
  EXPECT_NE(r.err.find("integer"), std::string::npos) << r;
}

TEST_F(SoilCli, TileMeshExportsTheStitchedTracksThroughAssimp) {
  const fs::path w = fresh("m.furrow");
  const std::string q = shell_quote(w.string());
  const RunResult d = furrow("drive --wheel-model ellipse " + q + " --km 0.3 --json");
  ASSERT_EQ(d.code, 0) << d;
  const std::string tile = parse_json(d)["tile_hashes"].begin().key();
  const fs::path obj = dir_ / "tile.obj", ply = dir_ / "tracks.ply";
  const RunResult r = furrow("db mesh " + q + " " + tile + " " + shell_quote(obj.string()) + " --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  EXPECT_GT(j["stitched_triangles"].get<int>(), 1000);
  EXPECT_GT(j["triangles"].get<int>(), 2 * 256 * 256);
  auto mesh = tracks::read_mesh(obj.string());
  ASSERT_TRUE(mesh) << mesh.error().message;
  EXPECT_EQ(mesh->triangles.size(), j["triangles"].get<std::size_t>());
  // The whole tile, read back from the file, is still a height field (one sheet, no cracks).
  const auto rep = tracks::check_height_field(*mesh, tracks::border_edges(tracks::grid_mesh(std::vector<float>(257 * 257, 0.f), 257, 257, 1, 1)));
  EXPECT_TRUE(rep.ok) << rep.message << " at " << rep.where_x << " " << rep.where_y;
  const RunResult p = furrow("db mesh " + q + " " + tile + " " + shell_quote(ply.string()) + " --tracks-only --json");
  ASSERT_EQ(p.code, 0) << p;
  EXPECT_EQ(parse_json(p)["triangles"], j["stitched_triangles"]);
  for (const char* bad : {"0/9/9", "1/0/0", "x"}) {
    const RunResult b = furrow("db mesh " + q + " " + bad + " " + shell_quote(obj.string()));
    EXPECT_TRUE(clean_failure(b)) << bad;
  }
  EXPECT_TRUE(clean_failure(furrow("db mesh " + q + " " + tile + " " + shell_quote((dir_ / "t.xyz").string()))));
  // A partial tile at the world's east edge (a 300^2 world: 44 samples wide there) exports too.
  const fs::path small = dir_ / "small.furrow";
  ASSERT_EQ(furrow("db synth " + shell_quote(small.string()) + " --size 300").code, 0);
  const RunResult edge = furrow("db mesh " + shell_quote(small.string()) + " 0/1/0 " + shell_quote((dir_ / "edge.obj").string()) + " --json");
  ASSERT_EQ(edge.code, 0) << edge;
  EXPECT_EQ(parse_json(edge)["triangles"].get<int>(), 2 * 43 * 256);
}

}  // namespace

namespace {

TEST_F(SoilCli, ImportTakesASoilRasterAndSynthADefaultSoil) {
  GDALAllRegister();
  const fs::path dem = dir_ / "dem.tif", classes = dir_ / "landcover.tif", out = dir_ / "imp.furrow";
  write_utm_tiff(dem, GDT_Float32, [](int c, int r) { return 20.0 + 0.1 * c - 0.05 * r; });
  write_utm_tiff(classes, GDT_Byte, [](int c, int) { return c < 150 ? 1.0 : 2.0; });  // mud west, snow east
  const RunResult r = furrow("db import " + shell_quote(dem.string()) + " " + shell_quote(out.string()) + " --soil-raster " +
                             shell_quote(classes.string()) + " --soil-classes 1=mud,2=snow --default-soil sand --json");
  ASSERT_EQ(r.code, 0) << r;
  const json j = parse_json(r);
  EXPECT_EQ(j["soil"]["cells_default"].get<int>(), 0);
  EXPECT_EQ(j["soil"]["default_soil"], "sand");
  auto soil_at = [&](const fs::path& w, double x, double y) {
    const RunResult h = furrow("height " + shell_quote(w.string()) + " " + std::to_string(x) + " " + std::to_string(y) + " --json");
    EXPECT_EQ(h.code, 0) << h;
    return parse_json(h)["soil"].get<std::string>();
  };
  EXPECT_EQ(soil_at(out, 200, 700), "mud");
  EXPECT_EQ(soil_at(out, 1300, 700), "snow");
  EXPECT_TRUE(verifies(out));
  // A class map that names an unknown soil is refused before anything is imported.
  const fs::path none = dir_ / "none.furrow";
  EXPECT_TRUE(clean_failure(furrow("db import " + shell_quote(dem.string()) + " " + shell_quote(none.string()) + " --soil-raster " +
                                   shell_quote(classes.string()) + " --soil-classes 1=lava")));
  EXPECT_FALSE(fs::exists(none));
  // A soil raster that fails (not a raster) leaves the world at OUT as it was, even with --force:
  // the world and its soil are built beside OUT and renamed over it only when both are done.
  std::ofstream(dir_ / "not_a_raster.tif") << "not a raster";
  const std::string kept = read_file(out);
  const RunResult bad = furrow("db import " + shell_quote(dem.string()) + " " + shell_quote(out.string()) + " --force --soil-raster " +
                               shell_quote((dir_ / "not_a_raster.tif").string()) + " --soil-classes 1=mud");
  EXPECT_TRUE(clean_failure(bad));
  EXPECT_TRUE(read_file(out) == kept) << "the world at OUT changed";
  EXPECT_FALSE(fs::exists(out.string() + ".soil-partial"));
  EXPECT_EQ(soil_at(out, 200, 700), "mud");
  // synth --default-soil.
  const fs::path s = dir_ / "s.furrow";
  ASSERT_EQ(furrow("db synth " + shell_quote(s.string()) + " --size 257 --default-soil snow").code, 0);
  EXPECT_EQ(soil_at(s, 100, 100), "snow");
  EXPECT_TRUE(clean_failure(furrow("db synth " + shell_quote((dir_ / "t.furrow").string()) + " --size 257 --default-soil lava")));
  EXPECT_FALSE(fs::exists(dir_ / "t.furrow"));
}

// The seed's depth model (Krotkov's power law) is an option: it drives, verifies, and lays other ruts.
TEST_F(SoilCli, SeedDepthModelDrivesAndDiffers) {
  const fs::path a = fresh("bekker.furrow"), b = fresh("seed.furrow");
  const RunResult ra = furrow("drive --wheel-model ellipse " + shell_quote(a.string()) + " --km 0.2 --soil sand --json");
  const RunResult rb = furrow("drive --wheel-model ellipse " + shell_quote(b.string()) + " --km 0.2 --soil sand --depth-model seed --json");
  ASSERT_EQ(ra.code, 0) << ra;
  ASSERT_EQ(rb.code, 0) << rb;
  EXPECT_EQ(parse_json(rb)["depth_model"], "seed");
  EXPECT_NE(parse_json(ra)["tile_hashes"], parse_json(rb)["tile_hashes"]);
  EXPECT_TRUE(verifies(b));
}

// ---- worlds on a PostgreSQL server (the test process's private server: pg_server.h) ------------

#define REQUIRE_PG_SERVER()                                                                   \
  ASSERT_TRUE(test::PgServer::get().ok()) << "the private PostgreSQL server did not start: " \
                                          << test::PgServer::get().why()

// push, info, verify and pull on a URL; a drive into the server stores the tiles the same drive
// into a file stores (heartbeats and all), and the pulled world is the server's.
TEST_F(DriveCli, ServerWorldPushDriveVerifyPull) {
  REQUIRE_PG_SERVER();
  const fs::path file = fresh("s.furrow"), same = fresh("same.furrow");
  const std::string url = test::PgServer::get().url("cli_push");
  const RunResult push = furrow("db push " + shell_quote(file.string()) + " " + shell_quote(url) + " --force --json");
  ASSERT_EQ(push.code, 0) << push;
  EXPECT_GT(parse_json(push)["tiles"].get<int>(), 0);
  const RunResult info = furrow("db info " + shell_quote(url) + " --json");
  ASSERT_EQ(info.code, 0) << info;
  EXPECT_EQ(parse_json(info)["store"], "postgresql");
  const std::string args = " --wheel-model ellipse --route loop --km 0.3 --open-tiles 1 --speed 12 --json";
  const RunResult on_server = furrow("drive " + shell_quote(url) + args);
  ASSERT_EQ(on_server.code, 0) << on_server;
  const RunResult on_file = furrow("drive " + shell_quote(same.string()) + args);
  ASSERT_EQ(on_file.code, 0) << on_file;
  const json js = parse_json(on_server), jf = parse_json(on_file);
  EXPECT_GT(js["heartbeats"].get<int>(), 0);
  EXPECT_GT(js["patches_published"].get<int>(), 0);
  EXPECT_FALSE(js["tile_hashes"].empty());
  EXPECT_EQ(js["tile_hashes"], jf["tile_hashes"]);
  const RunResult verify = furrow("db verify " + shell_quote(url));
  EXPECT_EQ(verify.code, 0) << verify;
  // libpq's keyword/value form names the same world, for every command.
  const std::string keywords = "host=" + test::PgServer::get().dir().string() + " dbname=furrow user=postgres world=cli_push";
  const RunResult info_kw = furrow("db info " + shell_quote(keywords) + " --json");
  ASSERT_EQ(info_kw.code, 0) << info_kw;
  json jk = parse_json(info_kw), ju = parse_json(furrow("db info " + shell_quote(url) + " --json"));
  EXPECT_EQ(jk["path"], keywords);
  jk.erase("path"), ju.erase("path");
  EXPECT_EQ(jk, ju);
  EXPECT_EQ(furrow("db verify " + shell_quote(keywords)).code, 0);
  const fs::path back = dir_ / "back.furrow";
  const RunResult pull = furrow("db pull " + shell_quote(url) + " " + shell_quote(back.string()));
  ASSERT_EQ(pull.code, 0) << pull;
  EXPECT_TRUE(verifies(back));
  EXPECT_EQ(stored_hashes(back), stored_hashes(same));
  // Every patch published at a heartbeat is in a stitched tile now: the patches layer is empty.
  auto db = tdb::TerrainDb::open(url);
  ASSERT_TRUE(db);
  auto pending = db->count_tiles(tdb::Layer::kTrackPatches);
  ASSERT_TRUE(pending);
  EXPECT_EQ(pending->total(), 0u);
}

// Hosts that drive one route at once (agents spawned at one place) lay copies of each other's
// patches a millimetre apart. On 8 m cells (2 km tiles, whose 32-bit floats are 0.1-0.2 mm
// apart) the union of three hosts' sets did not stitch through the corner of four tiles: every
// host lost its patches of the tile (write_failures 1 each, in every run before near_copies and
// the collapses). Now no tile is lost, nothing stays unstitched, the world verifies; some
// patches are still dropped (up to 5 % of a host's, some leaving a gap: the note's figures).
TEST_F(DriveCli, ServerHostsOnOneRouteLoseNoTile) {
  REQUIRE_PG_SERVER();
  const fs::path world = dir_ / "coarse.furrow", route = dir_ / "route.txt";
  pre::SynthParams p;
  p.size = 1025;
  p.spacing_m = 8.0;
  p.seed = 1;
  pre::SynthOptions o;
  o.threads = 2;
  ASSERT_TRUE(pre::synth_world(world, p, o));
  {
    std::ofstream f(route);
    const double c = std::cos(32.5 * std::numbers::pi / 180), sn = std::sin(32.5 * std::numbers::pi / 180);
    for (int t = -60; t <= 60; ++t) f << 4096 + 10.0 * t * c << " " << 4096 + 10.0 * t * sn << "\n";
  }
  const std::string url = test::PgServer::get().url("cli_one_route");
  const RunResult push = furrow("db push " + shell_quote(world.string()) + " " + shell_quote(url) + " --force");
  ASSERT_EQ(push.code, 0) << push;
  std::string cmd;
  for (int k = 1; k <= 3; ++k)
    cmd += shell_quote(FURROW_BINARY) + " drive " + shell_quote(url) + " --km 2 --route " + shell_quote(route.string()) +
           " --soil snow@0.3 --json > " + shell_quote((dir_ / ("h" + std::to_string(k) + ".json")).string()) + " & p" + std::to_string(k) + "=$!; ";
  const RunResult drives = run_shell("(" + cmd + "wait $p1 && wait $p2 && wait $p3)", dir_.path());
  ASSERT_EQ(drives.code, 0) << drives;
  std::uint64_t copies = 0, placements = 0;
  for (int k = 1; k <= 3; ++k) {
    std::ifstream f(dir_ / ("h" + std::to_string(k) + ".json"));
    const json j = json::parse(f);
    EXPECT_EQ(j["write_failures"].get<std::uint64_t>(), 0u) << j.value("last_write_failure", "");
    const auto n = j["patch_placements"].get<std::uint64_t>();
    EXPECT_LE(j["patches_degenerate"].get<std::uint64_t>(), n / 10) << "more than 10 % of a host's patches dropped";
    copies += j["patches_near_copies"].get<std::uint64_t>();
    placements += n;
  }
  EXPECT_GT(copies, placements / 10) << "the hosts did not lay copies: the test does not test them";
  auto db = tdb::TerrainDb::open(url);
  ASSERT_TRUE(db);
  auto pending = db->count_tiles(tdb::Layer::kTrackPatches);
  ASSERT_TRUE(pending);
  EXPECT_EQ(pending->total(), 0u);
  const RunResult verify = furrow("db verify " + shell_quote(url));
  EXPECT_EQ(verify.code, 0) << verify;
}

TEST_F(DriveCli, ServerWorldBadLocationsFailWithOneLine) {
  REQUIRE_PG_SERVER();
  const test::PgServer& s = test::PgServer::get();
  const RunResult push = furrow("db push " + shell_quote(fresh("b.furrow").string()) + " " + shell_quote(s.url("cli_bad")) + " --force");
  ASSERT_EQ(push.code, 0) << push;
  const std::string wrong_password = "postgresql:///furrow?host=" + s.dir().string() + "&user=" + test::PgServer::kPasswordRole +
                                     "&password=wrong&world=cli_bad";
  for (const std::string& url : {s.url("no_such_world"), s.url("cli_bad", "postgres"),
                                 "postgresql:///furrow?host=" + s.dir().string() + "&user=nobody&world=x", wrong_password,
                                 "postgresql:///furrow?host=" + (dir_ / "no_server").string() + "&world=x"}) {
    for (const char* cmd : {"db info ", "db verify ", "drive "}) {
      const RunResult r = furrow(std::string(cmd) + shell_quote(url));
      EXPECT_NE(r.code, 0) << r;
      EXPECT_TRUE(one_line(r.err)) << r;
    }
  }
  const RunResult pw = furrow("db info " + shell_quote(wrong_password));
  EXPECT_NE(pw.err.find("password authentication failed"), std::string::npos) << pw;
  // A push over an existing world without --force: refused, the world as it was.
  const RunResult again = furrow("db push " + shell_quote(fresh("c.furrow").string()) + " " + shell_quote(s.url("cli_bad")));
  EXPECT_NE(again.code, 0) << again;
  EXPECT_TRUE(one_line(again.err)) << again;
  EXPECT_NE(again.err.find("already exists"), std::string::npos) << again;
}

// Three hosts drive at once on one server, a loop and two random walks that cross it; the one on
// the loop is killed with SIGKILL mid-drive (once it committed a tile, the others still driving).
// The others drive on and finish; every tile the killed one committed is there; the hosts took
// in each other's patches (their wheels rode in the others' ruts); the world verifies.
TEST_F(DriveCli, ServerWorldHostKilledMidDriveOthersDriveOn) {
  REQUIRE_PG_SERVER();
  const std::string url = test::PgServer::get().url("cli_hosts");
  const RunResult push = furrow("db push " + shell_quote(fresh("h.furrow").string()) + " " + shell_quote(url) + " --force");
  ASSERT_EQ(push.code, 0) << push;
  const fs::path log = dir_ / "killed.log", b = dir_ / "b.json", c = dir_ / "c.json", alive = dir_ / "alive";
  const std::string drive = shell_quote(FURROW_BINARY) + " drive --wheel-model ellipse --open-tiles 1 " + shell_quote(url);
  // Host a is killed as soon as it has committed a tile, while b and c still drive ("alive"
  // records which of them were running at the kill); they must finish their routes.
  const std::string script = "( " + drive + " --route loop --km 20 --speed 15 --commit-log " + shell_quote(log.string()) + " & pa=$!; " +
                             drive + " --route random --seed 4 --km 1 --speed 10 --json > " + shell_quote(b.string()) + " & pb=$!; " +
                             drive + " --route random --seed 5 --km 0.6 --speed 12 --json > " + shell_quote(c.string()) +
                             " & pc=$!; for i in $(seq 600); do [ -s " + shell_quote(log.string()) +
                             " ] && break; sleep 0.05; done; kill -9 $pa; wait $pa; : > " + shell_quote(alive.string()) + "; kill -0 $pb && echo b >> " +
                             shell_quote(alive.string()) + "; kill -0 $pc && echo c >> " + shell_quote(alive.string()) +
                             "; wait $pb; eb=$?; wait $pc; ec=$?; exit $((eb + ec)) )";
  const RunResult r = run_shell(script, dir_.path());
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_FALSE(read_file(alive).empty()) << "b and c had finished before the kill: the case is not exercised";
  const json jb = json::parse(read_file(b), nullptr, false), jc = json::parse(read_file(c), nullptr, false);
  ASSERT_TRUE(jb.is_object() && jc.is_object()) << read_file(b) << read_file(c);
  EXPECT_GT(jb["patches_from_others"].get<int>() + jc["patches_from_others"].get<int>(), 0);
  EXPECT_EQ(jb["write_failures"].get<int>() + jc["write_failures"].get<int>(), 0) << jb.value("last_write_failure", "") << jc.value("last_write_failure", "");
  // On well past the kill (1 and 0.6 km when nothing stops them; ruts met by chance may).
  EXPECT_GT(jb["km"].get<double>(), 0.3);
  EXPECT_GT(jc["km"].get<double>(), 0.3);
  std::ifstream in(log);
  std::vector<std::string> committed;
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) committed.push_back(line);
  ASSERT_FALSE(committed.empty()) << "the killed host committed no tile before the kill";
  const auto stored = stored_hashes(url);
  for (const auto& id : committed) EXPECT_TRUE(stored.count(id)) << "committed tile " << id << " is missing after the kill";
  EXPECT_TRUE(verifies(url));
  // What a published at heartbeats in the tile it was killed in, b and c stitched as they
  // finished (take_over_published) where a's presence had gone by then; db settle the rest.
  EXPECT_EQ(jb["settle_failures"].get<int>() + jc["settle_failures"].get<int>(), 0);
  const RunResult settle = furrow("db settle " + shell_quote(url) + " --json");
  ASSERT_EQ(settle.code, 0) << settle;
  EXPECT_EQ(parse_json(settle)["tiles_still_published"].get<int>(), 0) << settle;
}

// A host killed alone while its heartbeats' patches are published in the tile it drives in (it
// is frozen with SIGSTOP until the server holds some, then killed with SIGKILL): no other host
// is left to stitch that tile. `furrow db settle` does (the next drive's end would): nothing is
// left published, every tile the host committed is as it was, the world verifies, and a second
// settle has nothing to do. Bad input to it: the bad-input table.
TEST_F(DriveCli, ServerWorldPatchesOfAHostKilledAloneAreSettled) {
  REQUIRE_PG_SERVER();
  const std::string url = test::PgServer::get().url("cli_settle");
  const RunResult push = furrow("db push " + shell_quote(fresh("k.furrow").string()) + " " + shell_quote(url) + " --force");
  ASSERT_EQ(push.code, 0) << push;
  const fs::path log = dir_ / "killed.log";
  std::vector<std::string> args = {FURROW_BINARY, "drive", "--wheel-model", "ellipse", "--open-tiles", "1", url, "--route", "loop",
                                   "--km", "20", "--speed", "15", "--heartbeat", "1", "--commit-log", log.string()};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t quiet;
  posix_spawn_file_actions_init(&quiet);
  posix_spawn_file_actions_addopen(&quiet, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&quiet, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, FURROW_BINARY, &quiet, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&quiet);
  struct Reap {  // killed and waited for whatever the test does
    pid_t pid;
    ~Reap() {
      if (pid <= 0) return;  // waited for already (never kill(-1): every process)
      ::kill(pid, SIGKILL);
      int status = 0;
      ::waitpid(pid, &status, 0);
    }
  } reap{pid};
  for (int i = 0; i < 1200 && (!fs::exists(log) || fs::file_size(log) == 0); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_GT(fs::exists(log) ? fs::file_size(log) : 0, 0u) << "the host committed no tile";
  auto db = tdb::TerrainDb::open(url);
  ASSERT_TRUE(db);
  auto published = [&] {
    auto n = db->count_tiles(tdb::Layer::kTrackPatches, 0);
    return n ? n->total() : 0;
  };
  bool held = false;  // frozen while the server holds patches it published and has not stitched
  for (int k = 0; k < 300 && !held; ++k) {
    ::kill(pid, SIGSTOP);
    int stopped = 0;  // stopped for sure, and a commit it had sent given the time to land, before looking
    ASSERT_EQ(::waitpid(pid, &stopped, WUNTRACED), pid);
    ASSERT_TRUE(WIFSTOPPED(stopped));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    held = published() > 0;
    if (!held) {
      ::kill(pid, SIGCONT);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  ASSERT_TRUE(held) << "the host never had patches published and unstitched";
  ::kill(pid, SIGKILL);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  reap.pid = -1;
  // Its presence goes with its session (at once on a Unix socket: waited for all the same).
  std::vector<tdb::TileId> left;
  ASSERT_TRUE(db->for_each_tile(tdb::Layer::kTrackPatches, 0, [&](const tdb::TileInfo& i) {
    left.push_back(i.id);
    return Status::Ok();
  }));
  ASSERT_FALSE(left.empty()) << "what was published was stitched before the kill";
  auto rw = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(rw);
  for (const auto& id : left)
    for (int n = 0; n < 500; ++n) {
      auto free = rw->tile_unoccupied(id);
      ASSERT_TRUE(free);
      if (*free) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  const auto before = stored_hashes(url);
  ASSERT_FALSE(before.empty()) << "the killed host committed no tile";
  const RunResult settle = furrow("db settle " + shell_quote(url) + " --json");
  ASSERT_EQ(settle.code, 0) << settle;
  const json js = parse_json(settle);
  EXPECT_EQ(js["tiles_published"].get<std::size_t>(), left.size()) << settle;
  EXPECT_EQ(js["tiles_settled"], js["tiles_published"]) << settle;
  EXPECT_EQ(js["tiles_still_published"].get<int>(), 0) << settle;
  EXPECT_EQ(js["settle_failures"].get<int>(), 0) << settle;
  EXPECT_EQ(js["tile_hashes"].size(), js["tiles_settled"].get<std::size_t>()) << settle;
  const auto after = stored_hashes(url);
  for (const auto& [id, hash] : before) {
    ASSERT_TRUE(after.count(id)) << id;
    if (!js["tile_hashes"].contains(id)) {
      EXPECT_EQ(after.at(id), hash) << "a tile settle did not stitch changed: " << id;
    }
  }
  for (const auto& [id, hash] : js["tile_hashes"].items()) {
    ASSERT_TRUE(after.count(id)) << id;
    EXPECT_EQ(after.at(id), hash.get<std::string>()) << id;
  }
  EXPECT_TRUE(verifies(url));
  const RunResult again = furrow("db settle " + shell_quote(url));
  EXPECT_EQ(again.code, 0) << again;
  EXPECT_NE(again.out.find("0 tiles with published patches"), std::string::npos) << again;
}

}  // namespace
