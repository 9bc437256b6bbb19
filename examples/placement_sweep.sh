#!/usr/bin/env bash
# The evaluation over nine placements of the shipped person (x 0.6 / 0.75 / 0.9 m in front of
# the base, y -0.3 / 0 / 0.3 m, facing the robot, the suit's floor at z = -0.7754: where the
# capture stood on a floor at -0.75 before its feet were registered to it): one `twin compare`
# per placement on the default path-following scenario, then a table of the minimum
# robot-human distance (cm) per method and the end effector's drift (mm) of OGPM and NSBM.
# With --elbow: six placements beside the arm instead (x 0 / 0.15 / 0.3 m, y -0.8 / -0.9 m,
# facing it from its side, yaw 90), where the closest pair is the elbow against the head.
# Usage: examples/placement_sweep.sh [--elbow] [TWIN_BINARY] [OUT_DIR]
set -euo pipefail
placements=("0.6 -0.3" "0.6 0.0" "0.6 0.3" "0.75 -0.3" "0.75 0.0" "0.75 0.3" "0.9 -0.3" "0.9 0.0" "0.9 0.3")
yaw=180
if [ "${1:-}" = "--elbow" ]; then
  placements=("0.0 -0.8" "0.15 -0.8" "0.3 -0.8" "0.0 -0.9" "0.15 -0.9" "0.3 -0.9")
  yaw=90
  shift
fi
twin=${1:-target/release/twin}
out=${2:-target/placement-sweep}
suit="$(dirname "$0")/../data/humans/test_mocapbank.suit.mcap"
echo "| at (x, y) | none | gpm:10 | ogpm | nsbm | closest pair (nsbm) | drift ogpm / nsbm (mm) |"
echo "|---|---|---|---|---|---|---|"
for p in "${placements[@]}"; do
  read -r x y <<<"$p"
  dir="$out/$x,$y,$yaw"
  "$twin" compare --human "$suit" --human-at "$x,$y,-0.7753886462595116,$yaw" --out "$dir" --quiet >/dev/null
  python3 - "$dir/compare.json" "$x, $y" <<'PY'
import json, sys
rows = {r["method"]: r for r in json.load(open(sys.argv[1]))["rows"]}
cm = " | ".join("%.1f" % (100 * rows[m]["min_distance_m"]) for m in ("none", "gpm:10", "ogpm", "nsbm"))
drift = "%.2f / %.2f" % tuple(1e3 * rows[m]["ee_drift_position_m"] for m in ("ogpm", "nsbm"))
print("| %s | %s | %s | %s |" % (sys.argv[2], cm, rows["nsbm"]["closest_pair"], drift))
PY
done
