#!/usr/bin/env bash
# Hosts driving one world on one PostgreSQL server at once, against the same drives into SQLite
# files (one file per host: SQLite has one writer), in one command:
#
#   tests/bench/shared_world.sh [OUT_DIR] [--hosts "1 2 4 8"] [--km 1]
#
# The world: `furrow db synth --size 1025 --spacing 8` (8 km, gentle enough that a truck on
# 0.3 m of snow drives its whole route). Host k drives a truck along a straight line through the
# middle of tile (1, 1) (x = y = 3072 m) at 22.5 k + 10 degrees: every route crosses every other
# there, and all of them lie in that one 2 km tile (the most contention hosts can have). The server is a private
# one (initdb into a temporary folder, a Unix socket only, fsync on: commits cost what they cost),
# stopped at the end whatever happens. OUT_DIR (default bench-out/shared) receives
#   shared_world.json   per host count, for the server and for the files: total wheel steps per
#                       second (all hosts' steps over the wall time of the slowest), patches
#                       committed per second, bytes stored per km of track, and on the server the
#                       time from one host's commit to another host taking the tiles in (p50 and
#                       p99 over the hosts' medians and 99th percentiles), heartbeats, patches taken
#                       in from other hosts, round trips per heartbeat (every statement and
#                       pipeline of the hosts' connections over their heartbeats); and whether a
#                       fresh pull has the tiles the last host
#                       to finish sees
#   raw/                every drive's JSON
# and prints a table. Needs python3 and PostgreSQL's server binaries (postgresql-15).
#
# Environment: FURROW_BUILD (default build/release), FURROW_PG_BIN (default the newest
# /usr/lib/postgresql/*/bin).
set -euo pipefail

die() { echo "shared_world.sh: $*" >&2; exit 1; }
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
out="" hosts="1 2 4 8" km=1
while (($#)); do
  case "$1" in
    --hosts) hosts="$2"; shift 2 ;;
    --km) km="$2"; shift 2 ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "${BASH_SOURCE[0]}"; exit 0 ;;
    -*) die "unknown option $1 (usage: shared_world.sh [OUT_DIR] [--hosts \"1 2 4 8\"] [--km 1])" ;;
    *) [[ -z "$out" ]] || die "more than one OUT_DIR given"; out="$1"; shift ;;
  esac
done
out="${out:-$root/bench-out/shared}"
furrow="${FURROW_BUILD:-$root/build/release}/tools/furrow"
[[ -x "$furrow" ]] || die "$furrow not found; build it first: cmake --preset release && cmake --build build/release --target furrow -j2"
command -v python3 >/dev/null || die "python3 is needed for the figures"
bin="${FURROW_PG_BIN:-$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)}"
[[ -x "$bin/initdb" ]] || die "no PostgreSQL server binaries (apt-get install postgresql-15, or set FURROW_PG_BIN)"

mkdir -p "$out/raw"
work="$(mktemp -d /tmp/furrow-bench-XXXXXX)"
chmod 711 "$work"  # the server user reaches its folder inside
pg="$work/pg"
mkdir -p "$pg"
as_pg=()
if [[ $(id -u) -eq 0 ]]; then chown postgres "$pg"; as_pg=(runuser -u postgres --); fi
stop() { "${as_pg[@]}" "$bin/pg_ctl" -D "$pg/data" -m fast -w stop >/dev/null 2>&1 || true; rm -rf "$work"; }
trap stop EXIT
"${as_pg[@]}" "$bin/initdb" -D "$pg/data" -A trust -U postgres -E UTF8 >"$work/initdb.log" 2>&1 || die "initdb failed: $(tail -1 "$work/initdb.log")"
"${as_pg[@]}" "$bin/pg_ctl" -D "$pg/data" -l "$pg/log" -o "-k $pg -c listen_addresses='' -c max_connections=64" -w start >/dev/null ||
  die "the server did not start: $(tail -1 "$pg/log")"
"$bin/createdb" -h "$pg" -U postgres furrow
url() { echo "postgresql:///furrow?host=$pg&user=postgres&world=$1"; }

world="$work/world.furrow"
"$furrow" db synth "$world" --size 1025 --spacing 8 >/dev/null
for k in 1 2 3 4 5 6 7 8; do
  awk -v k="$k" 'BEGIN { a = (22.5 * k + 10) * 3.14159265358979 / 180; for (t = -60; t <= 60; ++t) printf "%.3f %.3f\n", 3072 + 10 * t * cos(a), 3072 + 10 * t * sin(a) }' >"$work/route$k.txt"
done
drive_args() { echo "--km $km --route $work/route$1.txt --soil snow@0.3 --json"; }

for n in $hosts; do
  ((n >= 1 && n <= 8)) || die "host counts are 1 to 8"
  # The server: one world, n hosts at once.
  "$furrow" db push "$world" "$(url "bench$n")" --force >/dev/null
  "$furrow" db info "$(url "bench$n")" --json >"$out/raw/server_${n}_before.json"
  start=$(date +%s.%N)
  pids=()
  for ((k = 1; k <= n; ++k)); do
    # shellcheck disable=SC2046
    "$furrow" drive "$(url "bench$n")" $(drive_args "$k") >"$out/raw/server_${n}_$k.json" & pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p" || die "a host's drive failed (hosts=$n)"; done
  echo "$(date +%s.%N) - $start" | bc >"$out/raw/server_${n}.wall"
  "$furrow" db info "$(url "bench$n")" --json >"$out/raw/server_${n}_info.json"
  "$furrow" db pull "$(url "bench$n")" "$work/pulled$n.furrow" --force --json >"$out/raw/server_${n}_pull.json"
  # The files: the same drives, each host its own copy of the world.
  start=$(date +%s.%N)
  pids=()
  for ((k = 1; k <= n; ++k)); do
    cp "$world" "$work/file${n}_$k.furrow"
    # shellcheck disable=SC2046
    "$furrow" drive "$work/file${n}_$k.furrow" $(drive_args "$k") >"$out/raw/file_${n}_$k.json" & pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p" || die "a file drive failed (hosts=$n)"; done
  echo "$(date +%s.%N) - $start" | bc >"$out/raw/file_${n}.wall"
  echo "hosts=$n done" >&2
done
"$furrow" db info "$world" --json >"$out/raw/world_info.json"

python3 - "$out" "$hosts" "$work" <<'PY'
import json, os, sqlite3, statistics, sys
out, hosts, work = sys.argv[1], [int(h) for h in sys.argv[2].split()], sys.argv[3]
raw = os.path.join(out, "raw")
base_bytes = json.load(open(os.path.join(raw, "world_info.json")))["file_bytes"]

def fnv(b):
    h = 14695981039346656037
    for c in b:
        h = ((h ^ c) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return "%016x" % h

def pulled_hashes(path):
    con = sqlite3.connect(path)
    rows = con.execute("SELECT level, x, y, blob FROM tiles WHERE layer = 1").fetchall()
    return {f"{l}/{x}/{y}": fnv(b) for l, x, y, b in rows}

rows = []
for n in hosts:
    r = {"hosts": n}
    for store in ("server", "file"):
        runs = [json.load(open(os.path.join(raw, f"{store}_{n}_{k}.json"))) for k in range(1, n + 1)]
        wall = float(open(os.path.join(raw, f"{store}_{n}.wall")).read())
        km = sum(x["km"] for x in runs)
        s = {"wall_s": wall, "km": km,
             "wheel_steps_per_s": sum(x["wheel_steps"] for x in runs) / wall,
             "patches_per_s": sum(x["patches"] for x in runs) / wall,
             "vehicles_stuck": sum(x["vehicles_stuck"] for x in runs),
             "write_failures": sum(x["write_failures"] for x in runs)}
        if store == "server":
            info = json.load(open(os.path.join(raw, f"server_{n}_info.json")))
            before = json.load(open(os.path.join(raw, f"server_{n}_before.json")))["file_bytes"]
            s["bytes_per_km"] = (info["file_bytes"] - before) / km if km else 0
            s["track_bytes_per_km"] = sum(x["track_bytes"] for x in runs) / km if km else 0
            lat50 = [x["change_latency_ms_p50"] for x in runs if x.get("change_latency_samples", 0) > 0]
            lat99 = [x["change_latency_ms_p99"] for x in runs if x.get("change_latency_samples", 0) > 0]
            s["change_latency_ms_p50"] = statistics.median(lat50) if lat50 else None
            s["change_latency_ms_p99"] = max(lat99) if lat99 else None
            s["heartbeats"] = sum(x["heartbeats"] for x in runs)
            # Every statement and pipeline of the hosts' connections, opening and tile reads
            # included, over their heartbeats.
            s["server_round_trips"] = sum(x.get("server_round_trips", 0) for x in runs)
            s["round_trips_per_heartbeat"] = s["server_round_trips"] / s["heartbeats"] if s["heartbeats"] else None
            s["patches_from_others"] = sum(x["patches_from_others"] for x in runs)
            s["tiles_merged"] = sum(x["tiles_merged"] for x in runs)
            s["server_world_bytes"] = info["file_bytes"]
            # Convergence: the pulled file's tracks tiles against the view of the last host to
            # finish (its tile_hashes are re-read from the server when it finishes).
            pulled = pulled_hashes(os.path.join(work, f"pulled{n}.furrow"))
            last = max(runs, key=lambda x: x["seconds"])
            seen = last["tile_hashes"]
            s["pull_tiles"] = len(pulled)
            s["last_host_tiles_as_pulled"] = sum(1 for k, h in seen.items() if pulled.get(k) == h)
            s["last_host_tiles"] = len(seen)
            s["pull_digest"] = json.load(open(os.path.join(raw, f"server_{n}_pull.json")))["digest"]
        else:
            grown = sum(x["stored_bytes"] for x in runs) - n * base_bytes
            s["bytes_per_km"] = grown / km if km else 0
        r[store] = s
    r["server_vs_files_steps"] = r["server"]["wheel_steps_per_s"] / r["file"]["wheel_steps_per_s"]
    rows.append(r)
json.dump({"hosts": rows, "note": "bytes_per_km on the server: the whole world's rows (terrain included) over the km driven; on files: what the files grew by"}, open(os.path.join(out, "shared_world.json"), "w"), indent=1)
print(f"{'hosts':>5} {'server steps/s':>15} {'files steps/s':>14} {'ratio':>6} {'patches/s':>10} {'latency p50':>12} {'p99 ms':>7} {'taken in':>9} {'trips/beat':>10}")
for r in rows:
    s, f = r["server"], r["file"]
    p50 = "-" if s["change_latency_ms_p50"] is None else f"{s['change_latency_ms_p50']:.1f}"
    p99 = "-" if s["change_latency_ms_p99"] is None else f"{s['change_latency_ms_p99']:.1f}"
    print(f"{r['hosts']:>5} {s['wheel_steps_per_s']:>15.0f} {f['wheel_steps_per_s']:>14.0f} {r['server_vs_files_steps']:>6.2f} {s['patches_per_s']:>10.0f} {p50:>12} {p99:>7} {s['patches_from_others']:>9} {s['round_trips_per_heartbeat'] or 0:>10.2f}")
PY
