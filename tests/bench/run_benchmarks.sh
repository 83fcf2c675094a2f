#!/usr/bin/env bash
# Reproduces the README's benchmark figures in one command:
#
#   tests/bench/run_benchmarks.sh [OUT_DIR] [--large]
#
# OUT_DIR (default: bench-out/ at the repository root) receives
#   decode.json   furrow_bench, Google Benchmark JSON (medians of 5 repetitions): height decode
#                 against the decode limit (SQLite read + zstd alone), encode, synth
#   synth.json    `furrow db synth` of a 16385^2 world (--large: also 65537^2): wall time, peak
#                 RSS (GNU time's "Maximum resident set size") and file size
#   export.json   `furrow db export` (GeoTIFF, --cache-mb 256) and `--cog` of those worlds against
#                 gdal_translate with the same codec and threads (and -of COG): time, peak RSS, size
#   import.json   `furrow db import` of the 16385^2 world exported to GeoTIFF, against
#                 `gdal_translate -co COMPRESS=ZSTD -co PREDICTOR=2 -co TILED=YES` + `gdaladdo`
#                 on the same input: times (the GDAL pair timed together) and file sizes
#   drive.json    `furrow drive` of a truck, FURROW_DRIVE_KM km (default 10) around a loop on the
#                 synth world, 256 MiB cache: wheel steps/s, track bytes per km, rss_by_km;
#                 drive_at_once.json the same drive with --build-threads 0 (the baseline)
#   drive_wheel.json  one rigid wheel (0.5 m, 0.4 m, 500 kg; Chrono SCM's case), 1 km at a 0.02 m
#                 resolution, with "refined": each tile's 0.02 m mesh (furrow db mesh) timed
#   dust.json     `furrow drive --dust` against the same drive without it (a truck on sand at
#                 15 m/s, 3 m/s wind, FURROW_DUST_KM km, default 2), the trees' peak memory over
#                 that and 10x that on a 1.5 km loop, and furrow_bench_dust: tree updates against OctoMap's
#                 insertPointCloud of the same points, line-of-sight rays per second
#   ships.json    furrow_bench_ships: one 50 Hz step of a 2,000-triangle hull in a JONSWAP sea of 60
#                 and of 20 components, in a regular sea and in calm water (the baseline): ships per
#                 core in real time, and what the waves cost over calm water; the 60-component sea
#                 also summed at every vertex (the exact baseline the wave grid is measured against)
#   stream.json   `furrow fly --no-render --pacing --path straight --frames 900` over that world at 300
#                 and 1000 m/s, 32 and 256 MiB (FURROW_FLY_REPS runs each, default 3): the main
#                 thread's worst frame after the first, page-in against the read+decode limit (whole
#                 flight, steady state, warm limit), medians and every run
#   stitch.json   furrow_bench_stitch: quads per second stitched into a 256 x 256-cell tile against
#                 CGAL's Boolean cut of the same trail (Polygon_set_2 union, PMP::split), medians
#   env.json      the machine and the commit; raw/ the commands' own output; summary.txt
# and prints a summary table at the end.
#
# Environment:
#   FURROW_BUILD        build directory (default build/release): tools/furrow, tests/bench/furrow_bench
#   FURROW_BENCH_ARGS   extra furrow_bench arguments (e.g. --benchmark_min_time=0.1)
#   FURROW_BENCH_REPS   furrow_bench repetitions (default 5)
#   FURROW_BENCH_KEEP=1 keep the worlds and rasters in OUT_DIR/work (several GB)
#   FURROW_BENCH_WORLD  the synth and import world's size (default 16385; smaller for a smoke test)
set -euo pipefail

die() { echo "run_benchmarks.sh: $*" >&2; exit 1; }
trap 'echo "run_benchmarks.sh: failed at line $LINENO: $BASH_COMMAND" >&2' ERR

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
out=""
large=0
for arg in "$@"; do
  case "$arg" in
    --large) large=1 ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "${BASH_SOURCE[0]}"; exit 0 ;;
    -*) die "unknown option $arg (usage: run_benchmarks.sh [OUT_DIR] [--large])" ;;
    *) [[ -z "$out" ]] || die "more than one OUT_DIR given"; out="$arg" ;;
  esac
done
out="${out:-$root/bench-out}"

build="${FURROW_BUILD:-$root/build/release}"
furrow="$build/tools/furrow"
bench="$build/tests/bench/furrow_bench"
# The benchmarks are not in the default build: built here (and the program) where the build
# folder is a CMake one.
if [[ -f "$build/CMakeCache.txt" ]]; then
  cmake --build "$build" -j"$(nproc)" --target furrow furrow_bench furrow_bench_stitch furrow_bench_dust furrow_bench_ships >/dev/null ||
    die "building the benchmarks in $build failed (cmake --build $build --target furrow_bench ... shows why)"
fi
for bin in "$furrow" "$bench" "$build/tests/bench/furrow_bench_stitch" "$build/tests/bench/furrow_bench_dust" "$build/tests/bench/furrow_bench_ships"; do
  [[ -x "$bin" ]] || die "$bin not found; build it first: cmake --preset release && cmake --build build/release --target furrow furrow_bench furrow_bench_stitch furrow_bench_dust furrow_bench_ships -j2 (or set FURROW_BUILD)"
done
for tool in python3 gdal_translate gdaladdo; do
  command -v "$tool" >/dev/null || die "$tool not found on PATH"
done
timebin=/usr/bin/time
"$timebin" -v true 2>/dev/null || die "$timebin -v does not work: install GNU time (apt-get install time)"

mkdir -p "$out/raw" "$out/work"
out="$(cd "$out" && pwd)"
raw="$out/raw"
work="$out/work"

world_size="${FURROW_BENCH_WORLD:-16385}"
[[ "$world_size" =~ ^[0-9]+$ ]] || die "FURROW_BENCH_WORLD must be a number of samples, got $world_size"
sizes=("$world_size")
((large)) && sizes+=(65537)

# Rough disk need: ~1 GB per 16385^2 raster or world, a few GB for 65537^2.
need_gb=$(( large ? 12 : 4 ))
avail_gb=$(( $(df -Pk "$work" | awk 'NR==2 {print $4}') / 1024 / 1024 ))
if (( avail_gb < need_gb )); then
  echo "run_benchmarks.sh: warning: $avail_gb GB free in $work, about $need_gb GB needed" >&2
fi

# timed NAME CMD...: runs CMD under GNU time -v, its report in raw/NAME.time.
timed() {
  local name="$1"; shift
  local cmd="$*"
  echo "== $name: $(tr -s ' \n' ' ' <<<"$cmd" | cut -c1-160)" >&2
  "$timebin" -v -o "$raw/$name.time" "$@"
}

py() { PYTHONPATH="$root/tests/bench${PYTHONPATH:+:$PYTHONPATH}" python3 - "$@"; }

# --- the machine
py "$out/env.json" "$root" <<'EOF'
import json, os, platform, subprocess, sys, datetime
out, root = sys.argv[1:3]
def run(*cmd):
    try:
        return subprocess.run(cmd, cwd=root, capture_output=True, text=True, check=True).stdout.strip()
    except Exception:
        return ""
cpu = ""
try:
    for line in open("/proc/cpuinfo"):
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
except OSError:
    pass
mem_kb = 0
try:
    for line in open("/proc/meminfo"):
        if line.startswith("MemTotal"):
            mem_kb = int(line.split()[1])
except OSError:
    pass
json.dump({"date": datetime.datetime.now().isoformat(timespec="seconds"),
           "commit": run("git", "rev-parse", "HEAD"), "dirty": bool(run("git", "status", "--porcelain")),
           "cpu": cpu, "cores": os.cpu_count(), "memory_bytes": mem_kb * 1024,
           "kernel": platform.release(), "gdal": run("gdal_translate", "--version")},
          open(out, "w"), indent=2)
EOF

# --- 1. decode, encode and synth throughput (furrow_bench)
reps="${FURROW_BENCH_REPS:-5}"
echo "== furrow_bench ($reps repetitions)" >&2
# shellcheck disable=SC2086  # FURROW_BENCH_ARGS is a list of arguments
"$bench" --benchmark_format=json --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true \
  ${FURROW_BENCH_ARGS:-} >"$out/decode.json"

# --- 2. synth: time, peak memory, size
for size in "${sizes[@]}"; do
  rm -f "$work/synth-$size.furrow"*
  timed "synth-$size" "$furrow" db synth "$work/synth-$size.furrow" --size "$size" --force --json >"$raw/synth-$size.json"
done
py "$out/synth.json" "$raw" "$work" "${sizes[@]}" <<'EOF'
import json, os, re, sys
out, raw, work, *sizes = sys.argv[1:]
from benchlib import file_bytes, gnu_time
runs = []
for size in sizes:
    n = int(size)
    t = gnu_time(f"{raw}/synth-{size}.time")
    info = json.load(open(f"{raw}/synth-{size}.json"))
    fb = file_bytes(f"{work}/synth-{size}.furrow")
    runs.append({"size": n, "samples": n * n, **t, "samples_per_s": n * n / t["wall_s"],
                 "file_bytes": fb, "bytes_per_sample": fb / (n * n), "levels": info["levels"],
                 "tiles_written": info["tiles_written"], "furrow_seconds": info["seconds"],
                 "furrow_peak_rss_bytes": info["peak_rss_bytes"]})
json.dump({"command": "furrow db synth OUT --size N --force --json", "runs": runs}, open(out, "w"), indent=2)
EOF
# --- 2b. GeoTIFF export in bounded memory, and COG, against gdal_translate with the same codec
# (DEFLATE, floating-point predictor, 256 x 256 tiles) and threads (every core) rewriting
# furrow's own GeoTIFF; for the COG, gdal_translate -of COG computes its overviews itself.
cores="$(nproc)"
for size in "${sizes[@]}"; do
  w="$work/synth-$size.furrow"
  rm -f "$work/export-$size".* "$work/gdal-$size".*
  timed "export-$size" "$furrow" db export "$w" "$work/export-$size.tif" --cache-mb 256 --json >"$raw/export-$size.json"
  timed "export-cog-$size" "$furrow" db export "$w" "$work/export-$size.cog.tif" --cog --cache-mb 256 --json >"$raw/export-cog-$size.json"
  timed "gdal-translate-$size" gdal_translate -q -co TILED=YES -co BLOCKXSIZE=256 -co BLOCKYSIZE=256 -co COMPRESS=DEFLATE \
    -co PREDICTOR=3 -co NUM_THREADS=ALL_CPUS -co BIGTIFF=IF_SAFER "$work/export-$size.tif" "$work/gdal-$size.tif"
  timed "gdal-cog-$size" gdal_translate -q -of COG -co COMPRESS=DEFLATE -co PREDICTOR=YES -co BLOCKSIZE=256 \
    -co NUM_THREADS=ALL_CPUS -co BIGTIFF=IF_SAFER "$work/export-$size.tif" "$work/gdal-$size.cog.tif"
  [[ "${FURROW_BENCH_KEEP:-0}" == 1 ]] || rm -f "$work/export-$size".cog.tif "$work/gdal-$size".*
done
py "$out/export.json" "$raw" "$cores" "${sizes[@]}" <<'EOF'
import json, sys
out, raw, cores, *sizes = sys.argv[1:]
from benchlib import gnu_time
keep = ("file_bytes", "threads", "cache_mb", "strip_bytes", "gdal_cache_bytes", "overviews", "seconds")
runs = []
for size in sizes:
    f = {**gnu_time(f"{raw}/export-{size}.time"), **{k: v for k, v in json.load(open(f"{raw}/export-{size}.json")).items() if k in keep}}
    c = {**gnu_time(f"{raw}/export-cog-{size}.time"), **{k: v for k, v in json.load(open(f"{raw}/export-cog-{size}.json")).items() if k in keep}}
    g = gnu_time(f"{raw}/gdal-translate-{size}.time")
    gc = gnu_time(f"{raw}/gdal-cog-{size}.time")
    runs.append({"size": int(size), "furrow_export": f, "furrow_cog": c, "gdal_translate": g, "gdal_translate_cog": gc,
                 "ratios": {"time_furrow_over_gdal": f["wall_s"] / g["wall_s"],
                            "rss_furrow_over_gdal": f["peak_rss_bytes"] / g["peak_rss_bytes"],
                            "time_cog_furrow_over_gdal": c["wall_s"] / gc["wall_s"]}})
json.dump({"commands": {"furrow": "furrow db export W out.tif [--cog] --cache-mb 256 --json",
                        "gdal": "gdal_translate -co TILED=YES -co BLOCKXSIZE=256 -co BLOCKYSIZE=256 -co COMPRESS=DEFLATE -co PREDICTOR=3 "
                                "-co NUM_THREADS=ALL_CPUS furrow.tif gdal.tif",
                        "gdal_cog": "gdal_translate -of COG -co COMPRESS=DEFLATE -co PREDICTOR=YES -co BLOCKSIZE=256 -co NUM_THREADS=ALL_CPUS "
                                    "furrow.tif gdal.cog.tif"},
           "cores": int(cores), "runs": runs}, open(out, "w"), indent=2)
EOF
if ((large)) && [[ "${FURROW_BENCH_KEEP:-0}" != 1 ]]; then rm -f "$work/synth-65537.furrow"* "$work/export-65537".*; fi

# --- 3. import against GDAL on the same GeoTIFF
world="$work/synth-$world_size.furrow"
intif="$work/in.tif"
rm -f "$intif" "$work/import.furrow"* "$work/gdal.tif"*
timed export "$furrow" db export "$world" "$intif" >"$raw/export.log"
timed import "$furrow" db import "$intif" "$work/import.furrow" --force --json >"$raw/import.json"
"$furrow" db verify "$work/import.furrow" --json >"$raw/import-verify.json" || true
# The GDAL pair, timed together; each step's own span goes to raw/gdal.steps.
# shellcheck disable=SC2016  # the script's $1.. are bash -c's arguments
timed gdal bash -c '
  set -e
  t0=$(date +%s.%N)
  gdal_translate -co COMPRESS=ZSTD -co PREDICTOR=2 -co TILED=YES "$1" "$2"
  t1=$(date +%s.%N)
  gdaladdo "$2"
  t2=$(date +%s.%N)
  echo "$t0 $t1 $t2" >"$3"
' gdal "$intif" "$work/gdal.tif" "$raw/gdal.steps" >"$raw/gdal.log"
py "$out/import.json" "$raw" "$work" "$world_size" <<'EOF'
import json, os, re, sys
out, raw, work, size = sys.argv[1:]
from benchlib import file_bytes, gnu_time
info = json.load(open(f"{raw}/import.json"))
verify = json.load(open(f"{raw}/import-verify.json"))
samples = info["width"] * info["height"]
t0, t1, t2 = (float(x) for x in open(f"{raw}/gdal.steps").read().split())
furrow = {"command": "furrow db import in.tif out.furrow --force --json", **gnu_time(f"{raw}/import.time"),
          "file_bytes": file_bytes(f"{work}/import.furrow"), "levels": info["levels"],
          "furrow_seconds": info["seconds"], "verify_ok": verify.get("ok", False)}
furrow["bytes_per_sample"] = furrow["file_bytes"] / samples
gdal = {"command": "gdal_translate -co COMPRESS=ZSTD -co PREDICTOR=2 -co TILED=YES in.tif gdal.tif && gdaladdo gdal.tif",
        **gnu_time(f"{raw}/gdal.time"), "gdal_translate_s": t1 - t0, "gdaladdo_s": t2 - t1,
        "file_bytes": file_bytes(f"{work}/gdal.tif")}
gdal["bytes_per_sample"] = gdal["file_bytes"] / samples
result = {"input": {"path": f"in.tif (furrow db export of the {size}^2 synth world: Float32, tiled, DEFLATE)",
                    "width": info["width"], "height": info["height"], "file_bytes": file_bytes(f"{work}/in.tif"),
                    "export": gnu_time(f"{raw}/export.time")},
          "furrow": furrow, "gdal": gdal,
          "ratios": {"time_furrow_over_gdal": furrow["wall_s"] / gdal["wall_s"],
                     "size_furrow_over_gdal": furrow["file_bytes"] / gdal["file_bytes"]}}
json.dump(result, open(out, "w"), indent=2)
EOF
# --- 3b. streaming: a paced flight (60 frames a second of wall time, as a viewer would fly) over
# the synth world without drawing, at 300 and 1000 m/s, 32 and 256 MiB, FURROW_FLY_REPS runs each
# (default 3): the main thread's worst frame after the first, page-in against the read+decode limit
# measured in the same run (the whole flight, after the first second, and against the warm limit)
echo "== furrow fly --no-render --pacing" >&2
: >"$raw/fly.jsonl"
for speed in 300 1000; do
  for cache in 32 256; do
    for ((rep = 0; rep < ${FURROW_FLY_REPS:-3}; ++rep)); do
      "$furrow" fly "$world" --no-render --pacing --path straight --frames 900 --speed "$speed" --cache-mb "$cache" --json \
        | python3 -c "import json, sys; j = json.load(sys.stdin); j['bench_speed'] = $speed; j['bench_cache_mb'] = $cache; print(json.dumps(j))" \
        >>"$raw/fly.jsonl"
    done
  done
done
py "$out/stream.json" "$raw/fly.jsonl" <<'EOF'
import json, statistics, sys
out, log = sys.argv[1:]
keys = ["max_main_thread_stall_ms", "first_frame_ms", "cpu_update_ms_p99", "pagein_ratio_vs_limit",
        "pagein_steady_ratio_vs_limit", "pagein_ratio_vs_warm_limit", "loads_without_ready_buffer",
        "pagein_loads_after_idle", "pagein_after_idle_ratio_vs_limit", "pagein_following_ratio_vs_limit",
        "pagein_bytes_per_s_per_worker", "limit_bytes_per_s", "pagein_ratio_vs_cached_limit",
        "limit_in_bursts_bytes_per_s", "pagein_ratio_vs_limit_in_bursts"]
runs = [json.loads(line) for line in open(log) if line.strip()]
groups = {}
for r in runs:
    groups.setdefault((r["bench_speed"], r["bench_cache_mb"]), []).append(r)
def median(rs, k):
    v = [r[k] for r in rs if r.get(k) is not None]
    return statistics.median(v) if v else None
result = {"command": "furrow fly WORLD --no-render --pacing --path straight --frames 900 --speed S --cache-mb C --json",
          "goals": {"max_main_thread_stall_ms": 1.0, "pagein_ratio_vs_limit": 0.8},
          "configurations": [{"speed_m_s": s, "cache_mb": c, "runs": len(rs), **{k: median(rs, k) for k in keys},
                              "all": {k: [r.get(k) for r in rs] for k in keys}} for (s, c), rs in sorted(groups.items())]}
json.dump(result, open(out, "w"), indent=2)
EOF

# --- 4. drives: a truck laying tracks over the world (RSS sampled along the way), and one rigid
# wheel of 0.5 m radius, 0.4 m width, 500 kg (Chrono SCM's case) at 2 m/s with 0.01 s steps.
echo "== furrow drive" >&2
wheel_world="$work/wheel.furrow"  # the wheel drives a copy without the truck's tracks (the same loop)
cp "$world" "$wheel_world"
at_once_world="$work/at_once.furrow"  # the same drive with --build-threads 0 (the baseline: every tile stitched on the drive's thread)
cp "$world" "$at_once_world"
# The truck at its set speed (the seed's contact ellipse: on the rigid wheel's arc it gets stuck in
# dry sand within metres), so that the figures compare with earlier runs.
"$furrow" drive "$world" --km "${FURROW_DRIVE_KM:-10}" --soil sand --route loop --cache-mb 256 --wheel-model ellipse --json >"$out/drive.json"
"$furrow" drive "$at_once_world" --km "${FURROW_DRIVE_KM:-10}" --soil sand --route loop --cache-mb 256 --wheel-model ellipse --build-threads 0 --json >"$out/drive_at_once.json"
"$furrow" drive "$wheel_world" --vehicle wheel --soil sand --km 1 --speed 2 --dt 0.01 --resolution 0.02 --route loop --json >"$out/drive_wheel.json"
# The wheel's ruts at their 0.02 m resolution: each tile's mesh refined from what is stored
# (furrow db mesh), timed, and the world verified (verify checks the refined meshes too).
: >"$raw/wheel_meshes.txt"
for tile in $(python3 -c "import json, sys; print(' '.join(json.load(open(sys.argv[1]))['tile_hashes']))" "$out/drive_wheel.json"); do
  /usr/bin/time -f "%e %M" -o "$raw/mesh.time" "$furrow" db mesh "$wheel_world" "$tile" "$work/wheel_tile.ply" --tracks-only --json >"$raw/mesh.json"
  echo "$tile $(cat "$raw/mesh.time") $(python3 -c "import json, sys; print(json.load(open(sys.argv[1]))['stitched_triangles'])" "$raw/mesh.json")" >>"$raw/wheel_meshes.txt"
done
/usr/bin/time -f "%e %M" -o "$raw/verify_wheel.time" "$furrow" db verify "$wheel_world" --json >"$raw/verify_wheel.json"
if [[ "${FURROW_BENCH_KEEP:-0}" != 1 ]]; then rm -f "$work"/*.furrow* "$work"/*.tif* "$work"/*.ply; rmdir "$work" 2>/dev/null || true; fi

# --- 4b. dust: the drive with --dust against the same drive without it; the trees' peak memory over
# a drive ten times longer on the same loop; octree updates and line of sight (furrow_bench_dust).
# The memory runs drive a 1.5 km loop (a 1025 m world), so that the short run already meets the
# wind from every heading and the comparison is of distance alone (on the 7.7 km loop of the 4097 m
# world, 2 km see a quarter of the headings and a plume's size depends on its heading to the wind).
echo "== furrow drive --dust" >&2
mkdir -p "$work"
dust_km="${FURROW_DUST_KM:-2}"
"$furrow" db synth "$work/dust.furrow" --size 4097 --spacing 1 --seed 5 --force >/dev/null
"$furrow" db synth "$work/dust-loop.furrow" --size 1025 --spacing 1 --seed 5 --force >/dev/null
for run in plain dust short long; do
  world="$work/dust.furrow"
  [[ $run == short || $run == long ]] && world="$work/dust-loop.furrow"
  cp "$world" "$work/dust-$run.furrow"
  km="$dust_km"; extra=()
  [[ $run != plain ]] && extra=(--dust --wind 3,1)
  [[ $run == long ]] && km=$(python3 -c "print(10 * $dust_km)")
  "$furrow" drive "$work/dust-$run.furrow" --vehicle truck --soil sand --speed 15 --km "$km" --wheel-model ellipse --cache-mb 256 \
    "${extra[@]}" --json >"$raw/dust-$run.json"
done
"$build/tests/bench/furrow_bench_dust" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true \
  --benchmark_out="$raw/bench_dust.json" --benchmark_out_format=json >"$raw/bench_dust.log" 2>&1
py "$out" <<'EOF'
import json, sys
out = sys.argv[1]; raw = f"{out}/raw"
plain, dust, short, long = (json.load(open(f"{raw}/dust-{r}.json")) for r in ("plain", "dust", "short", "long"))
b = {x["run_name"]: x for x in json.load(open(f"{raw}/bench_dust.json"))["benchmarks"] if x.get("aggregate_name") == "median"}
keep = ("km", "seconds", "dust_emitted_kg", "dust_airborne_kg", "dust_settled_kg", "dust_escaped_kg", "dust_emitted_kg_by_class",
        "dust_mass_balance_error", "dust_peak_voxels", "dust_peak_bytes", "dust_regions_peak", "dust_parcels_peak", "dust_deposit_kg")
json.dump({"plain": {k: plain[k] for k in ("km", "seconds")}, "dust": {k: dust[k] for k in keep if k in dust},
           "short": {k: short[k] for k in keep if k in short}, "long": {k: long[k] for k in keep if k in long},
           "memory_loop_m": 2 * 3.141592653589793 * short["loops"][0]["radius_m"] if short.get("loops") else None,
           "time_ratio_dust_over_plain": dust["seconds"] / plain["seconds"],
           "peak_bytes_ratio_long_over_short": long["dust_peak_bytes"] / short["dust_peak_bytes"],
           "tree_updates_per_s": b["BM_PlumeTreeUpdate"]["items_per_second"],
           "octomap_insert_point_cloud_per_s": b["BM_OctomapInsertPointCloud"]["items_per_second"],
           "tree_update_ratio_vs_insert_point_cloud": b["BM_PlumeTreeUpdate"]["items_per_second"] / b["BM_OctomapInsertPointCloud"]["items_per_second"],
           "los_rays_per_s": b["BM_LineOfSightFan"]["rays_per_s"]}, open(f"{out}/dust.json", "w"), indent=2)
EOF
if [[ "${FURROW_BENCH_KEEP:-0}" != 1 ]]; then rm -f "$work"/dust*.furrow*; rmdir "$work" 2>/dev/null || true; fi

# --- 4c. ships per core at 50 Hz (furrow_bench_ships)
echo "== furrow_bench_ships" >&2
"$build/tests/bench/furrow_bench_ships" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true \
  --benchmark_out="$raw/bench_ships.json" --benchmark_out_format=json >"$raw/bench_ships.log" 2>&1
py "$out" <<'EOF'
import json, sys
out = sys.argv[1]; raw = f"{out}/raw"
b = {x["run_name"]: x for x in json.load(open(f"{raw}/bench_ships.json"))["benchmarks"] if x.get("aggregate_name") == "median"}
calm = b["BM_ShipStepCalm"]
runs = {name: {"step_us": b[key]["real_time"] / 1e3, "ships_per_core_50hz": b[key]["ships_per_core_50hz"],
               "cost_over_calm": b[key]["real_time"] / calm["real_time"]}
        for name, key in (("calm", "BM_ShipStepCalm"), ("regular", "BM_ShipStepRegular"), ("jonswap_60", "BM_ShipStepJonswap60"),
                          ("jonswap_20", "BM_ShipStepJonswap20"), ("jonswap_60_exact", "BM_ShipStepJonswap60Exact"))}
for name, key in (("jonswap_60", "BM_ShipStepJonswap60"), ("jonswap_20", "BM_ShipStepJonswap20")):
    runs[name]["wave_grid_nodes"] = b[key]["wave_grid_nodes"]
json.dump({"hull_triangles": calm["triangles"], "panels": calm["panels"], "runs": runs,
           "wave_grid_speedup_vs_exact": b["BM_ShipStepJonswap60Exact"]["real_time"] / b["BM_ShipStepJonswap60"]["real_time"]},
          open(f"{out}/ships.json", "w"), indent=2)
EOF

# --- 5. stitching against CGAL's Boolean cut (furrow_bench_stitch)
echo "== furrow_bench_stitch" >&2
"$build/tests/bench/furrow_bench_stitch" --reps "${FURROW_STITCH_REPS:-3}" --out "$out/stitch.json" >"$raw/stitch.log" 2>&1

# --- summary
py "$out" <<'EOF' | tee "$out/summary.txt"
import json, sys
out = sys.argv[1]
def mb(b): return f"{b / 1e6:,.1f} MB"
d = json.load(open(f"{out}/decode.json"))
med = {b["run_name"]: b for b in d["benchmarks"] if b.get("aggregate_name") == "median"}
if not med:  # a run without repetitions
    med = {b["name"]: b for b in d["benchmarks"] if b.get("run_type", "iteration") == "iteration"}
env = json.load(open(f"{out}/env.json"))
print(f"furrow benchmarks, {env['cpu']} ({env['cores']} cores), commit {env['commit'][:12]}{' (dirty)' if env['dirty'] else ''}")
print()
print("Decode (furrow_bench, medians)           Msamples/s    GB/s   ratio vs limit")
names = [("BM_DecodeLimit", "limit: SQLite read + zstd"), ("BM_DecodeFull", "furrow: SQLite read + full decode"),
         ("BM_DecodeInMemoryLimit", "limit: zstd, blobs in memory"), ("BM_DecodeInMemoryFull", "furrow: full decode, in memory"),
         ("BM_Encode", "encode"), ("BM_Synth", "synth, one tile per iteration, 1 thread"),
         ("BM_SynthWorld/1025/real_time", "synth_world 1025^2, all threads")]
for key, label in names:
    b = med.get(key)
    if not b:
        continue
    ratio = b.get("ratio_vs_limit")
    print(f"  {label:<38} {b['items_per_second'] / 1e6:>10.1f} {b['bytes_per_second'] / 1e9:>7.2f}   "
          + (f"{ratio:.2f}x" if ratio else ""))
bps = med.get("BM_DecodeFull", {}).get("bytes_per_sample")
if bps:
    print(f"  stored height blobs: {bps:.3f} bytes per sample ({32 / (8 * bps):.1f}:1 against int32)")
print()
s = json.load(open(f"{out}/synth.json"))
print("furrow db synth            wall      samples/s    peak RSS     file         bytes/sample")
for r in s["runs"]:
    print(f"  {r['size']}^2{'':<{11 - len(str(r['size']))}} {r['wall_s']:>8.1f} s {r['samples_per_s'] / 1e6:>8.2f} M "
          f"{mb(r['peak_rss_bytes']):>12} {mb(r['file_bytes']):>12}   {r['bytes_per_sample']:.3f}")
print()
i = json.load(open(f"{out}/import.json"))
print(f"Import of a {i['input']['width']}^2 GeoTIFF ({mb(i['input']['file_bytes'])}, Float32 DEFLATE)")
print("                                           wall      peak RSS      file         bytes/sample")
for key, label in (("furrow", "furrow db import (with pyramid)"), ("gdal", "gdal_translate ZSTD + gdaladdo")):
    r = i[key]
    print(f"  {label:<36} {r['wall_s']:>8.1f} s {mb(r['peak_rss_bytes']):>12} {mb(r['file_bytes']):>12}   {r['bytes_per_sample']:.3f}")
print(f"  furrow / GDAL: {i['ratios']['time_furrow_over_gdal']:.2f}x the time, {i['ratios']['size_furrow_over_gdal']:.2f}x the size"
      f"; imported world verifies: {'ok' if i['furrow']['verify_ok'] else 'FAILED'}")
print()
fl = json.load(open(f"{out}/stream.json"))
print("Streaming (fly --no-render --pacing, straight, 900 frames; medians)   worst frame   page-in vs limit: flight  steady  warm"
      "   first of a burst  following   worker GB/s  limit GB/s  vs the cached limit  vs the limit in bursts")
for c in fl["configurations"]:
    f = lambda v, spec: format(v, spec) if v is not None else "-"
    print(f"  {c['speed_m_s']:>5} m/s, {c['cache_mb']:>4} MiB ({c['runs']} runs)                       {f(c['max_main_thread_stall_ms'], '.2f'):>8} ms"
          f"   {f(c['pagein_ratio_vs_limit'], '.2f'):>14}x {f(c['pagein_steady_ratio_vs_limit'], '.2f'):>6}x {f(c['pagein_ratio_vs_warm_limit'], '.2f'):>5}x"
          f"   {f(c['pagein_after_idle_ratio_vs_limit'], '.2f'):>15}x {f(c['pagein_following_ratio_vs_limit'], '.2f'):>9}x"
          f"   {f(c['pagein_bytes_per_s_per_worker'] and c['pagein_bytes_per_s_per_worker'] / 1e9, '.2f'):>11}"
          f" {f(c['limit_bytes_per_s'] and c['limit_bytes_per_s'] / 1e9, '.2f'):>11} {f(c['pagein_ratio_vs_cached_limit'], '.2f'):>19}x"
          f" {f(c['pagein_ratio_vs_limit_in_bursts'], '.2f'):>22}x")
print("  goals: every frame after the first under 1 ms; page-in 0.8x the limit (a fresh connection's pass in one read batch,")
print("  decoding into 64 MiB of buffers; the cached limit: 17 MB of buffers, which the L3 holds, and a transaction a read;")
print("  the limit in bursts: the same reads in the flight's mean burst, its mean gap apart, caches as cold as a worker's)")
print()
st = json.load(open(f"{out}/stitch.json"))
print(f"Stitching {st['quads']} quads into a {st['tile_cells']}^2-cell tile ({st['terrain_triangles']} triangles), medians")
print(f"  furrow, cut only:            {st['furrow_cut_only_ms_median']:>9.1f} ms   {st['quads'] / st['furrow_cut_only_ms_median'] * 1e3:>9.0f} quads/s")
print(f"  furrow, cut + 5 cm patches:  {st['furrow_ms_median']:>9.1f} ms   {st['furrow_quads_per_s']:>9.0f} quads/s  ({st['furrow_triangles_out']} triangles)")
print(f"  CGAL Boolean cut:            {st['cgal_boolean_ms_median']:>9.1f} ms   {st['cgal_quads_per_s']:>9.0f} quads/s")
print(f"  ratio, cut: {st['speedup_cut_only_vs_cgal']:.0f}x; with patches: {st['speedup_vs_cgal']:.1f}x; covered areas differ by {st['covered_area_rel_diff']:.1e}")
print()
for name in ("drive", "drive_wheel"):
    dj = json.load(open(f"{out}/{name}.json"))
    rss = [r[1] for r in dj.get("rss_by_km", [])]
    print(f"furrow drive ({dj['vehicle']} on {dj['soil']}): {dj['km']:.1f} km in {dj['seconds']:.0f} s, {dj['wheel_steps_per_s']:.0f} wheel steps/s"
          f" ({1e3 / dj['wheel_steps_per_s']:.3f} ms each), {dj['track_bytes_per_km'] / 1e3:.0f} kB of tracks per km, peak RSS {mb(dj['peak_rss_bytes'])}"
          + (f", RSS along the drive {mb(min(rss))} .. {mb(max(rss))}" if rss else ""))
dj, aj = json.load(open(f"{out}/drive.json")), json.load(open(f"{out}/drive_at_once.json"))
print(f"  the truck's drive with every tile stitched on the drive's thread (--build-threads 0, the baseline): {aj['seconds']:.1f} s;"
      f" beside it ({dj['build_threads']} builder threads): {dj['seconds'] / aj['seconds']:.2f}x the time,"
      f" peak RSS {mb(dj['peak_rss_bytes'] - aj['peak_rss_bytes'])} more; same tile hashes: {'yes' if dj['tile_hashes'] == aj['tile_hashes'] else 'NO'}")
dj = json.load(open(f"{out}/dust.json"))
print()
print(f"furrow drive --dust (truck, sand, 15 m/s): {dj['dust']['km']:.2f} km in {dj['dust']['seconds']:.1f} s against {dj['plain']['seconds']:.1f} s"
      f" without: {dj['time_ratio_dust_over_plain']:.2f}x (goal 1.3x); {dj['dust']['dust_emitted_kg']:.2f} kg emitted,"
      f" balance error {dj['dust']['dust_mass_balance_error']:.1e}")
print(f"  trees' peak memory on a {dj['memory_loop_m'] or 0:.0f} m loop: {dj['short']['dust_peak_bytes'] / 1e6:.2f} MB over {dj['short']['km']:.1f} km,"
      f" {dj['long']['dust_peak_bytes'] / 1e6:.2f} MB over {dj['long']['km']:.1f} km: {dj['peak_bytes_ratio_long_over_short']:.2f}x (goal 1.2x)")
print(f"  tree updates {dj['tree_updates_per_s'] / 1e6:.2f} M voxels/s against OctoMap insertPointCloud {dj['octomap_insert_point_cloud_per_s'] / 1e3:.1f} k points/s"
      f" ({dj['tree_update_ratio_vs_insert_point_cloud']:.0f}x); line of sight {dj['los_rays_per_s'] / 1e3:.0f} k rays/s per core")
sj = json.load(open(f"{out}/ships.json"))
print()
print(f"Ships ({sj['hull_triangles']:.0f}-triangle hull, 50 Hz steps)   step       ships per core   cost over calm")
for name, label in (("calm", "calm water (baseline)"), ("regular", "regular waves"), ("jonswap_60", "JONSWAP, 60 components"),
                    ("jonswap_20", "JONSWAP, 20 components"), ("jonswap_60_exact", "JONSWAP 60, every vertex (exact)")):
    r = sj["runs"][name]
    print(f"  {label:<34} {r['step_us']:>7.0f} us {r['ships_per_core_50hz']:>12.0f} {r['cost_over_calm']:>14.1f}x")
print(f"  wave grid against the exact sums: {sj['wave_grid_speedup_vs_exact']:.2f}x; goal: 100 ships per core in a JONSWAP sea")
meshes = [l.split() for l in open(f"{out}/raw/wheel_meshes.txt") if l.strip()]
if meshes:
    secs = sum(float(m[1]) for m in meshes); tris = sum(int(m[3]) for m in meshes)
    wj = json.load(open(f"{out}/drive_wheel.json"))
    print(f"  the wheel's ruts at 0.02 m, refined from the stored tiles: {len(meshes)} tiles, {tris / 1e6:.1f} M triangles"
          f" ({tris / (wj['km'] * 1e3):.0f} per metre) in {secs:.1f} s (peak RSS {max(int(m[2]) for m in meshes) / 1024:.0f} MB)")
    print(f"  vs Chrono SCM as quoted (0.86 ms per step, 170 kB per metre): {0.86 / (1e3 / wj['wheel_steps_per_s']):.0f}x the steps/s,"
          f" 1/{170e3 / (wj['track_bytes_per_km'] / 1e3):.0f} the bytes per metre")
EOF
echo "run_benchmarks.sh: results in $out" >&2
