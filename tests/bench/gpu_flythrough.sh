#!/usr/bin/env bash
# The flythrough benchmark on whatever GL the machine has, in one command: on a machine with an
# NVIDIA GPU, EGL's device platform (furrow's GlContext takes a hardware EGL device when
# EGL_EXT_device_enumeration lists one, else Mesa's surfaceless llvmpipe); the JSON's "renderer"
# and "platform" say which ran.
#
#   tests/bench/gpu_flythrough.sh [OUT_DIR] [--world DB] [--size N]
#
# Builds a synthetic world of N^2 samples (default 16385, 1 m) unless --world gives one, drives a
# truck 2 km on it (so that track meshes are drawn near the camera on the trail path), and flies:
#   orbit.json  --path orbit, 1280x720, 600 frames at 300 m/s: fps, triangles, the brute-force
#               mesh of the same views (its full-resolution region fits a 4 M triangle cap)
#   trail.json  --path trail beside the drive's loop with the track meshes drawn
#   notracks.json  the same without them (--no-tracks)
# and prints one summary line per run. Environment: FURROW_BUILD (default build/release).
set -euo pipefail
die() { echo "gpu_flythrough.sh: $*" >&2; exit 1; }
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
out="" world="" size=16385
while [[ $# -gt 0 ]]; do
  case "$1" in
    --world) world="$2"; shift 2 ;;
    --size) size="$2"; shift 2 ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "${BASH_SOURCE[0]}"; exit 0 ;;
    -*) die "unknown option $1" ;;
    *) out="$1"; shift ;;
  esac
done
out="${out:-$root/bench-out/gpu}"
furrow="${FURROW_BUILD:-$root/build/release}/tools/furrow"
[[ -x "$furrow" ]] || die "$furrow not found; build it first: cmake --preset release && cmake --build build/release -j\$(nproc)"
mkdir -p "$out"
if [[ -z "$world" ]]; then
  world="$out/world.furrow"
  [[ -f "$world" ]] || "$furrow" db synth "$world" --size "$size" --spacing 1 --seed 7 >/dev/null
  "$furrow" drive "$world" --vehicle truck --soil sand --speed 15 --km 2 --wheel-model ellipse --json >"$out/drive.json"
fi
"$furrow" fly "$world" --path orbit --frames 600 --speed 300 --size 1280x720 --out "$out/orbit" --json >"$out/orbit.json"
"$furrow" fly "$world" --path trail --frames 300 --speed 30 --fps 30 --size 1280x720 --out "$out/trail" --no-brute-force --json >"$out/trail.json"
"$furrow" fly "$world" --path trail --frames 300 --speed 30 --fps 30 --size 1280x720 --out "$out/notracks" --no-brute-force --no-tracks --json >"$out/notracks.json"
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
for name in ("orbit", "trail", "notracks"):
    j = json.load(open(f"{out}/{name}.json"))
    bf = j.get("brute_force", {})
    print(f"{name:9} {j.get('renderer', '?')} ({j.get('platform', '?')}): {j.get('fps', 0):.1f} fps, "
          f"{j.get('triangles_p50', 0) / 1e3:.0f} k triangles"
          + (f", track meshes {j.get('track_tiles_drawn', 0):.0f} tiles / {j.get('track_triangles_p50', 0) / 1e3:.0f} k triangles" if j.get("track_meshes") else "")
          + (f"; brute force {bf.get('fps', 0):.1f} fps over {bf.get('region_m', 0):.0f} m" if bf.get("fps") else ""))
PY
