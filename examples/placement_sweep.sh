#!/usr/bin/env bash
# The evaluation over nine placements of the shipped person (x 0.6 / 0.75 / 0.9 m in front of
# the base, y -0.3 / 0 / 0.3 m, facing the robot, the suit's floor at z = -0.7754: where the
# capture stood on a floor at -0.75 before its feet were registered to it): one `twin compare`
# per placement on the default path-following scenario, then a table of the minimum
# robot-human distance (cm) per method and the end effector's drift (mm) of OGPM and NSBM.
# Usage: examples/placement_sweep.sh [TWIN_BINARY] [OUT_DIR]
set -euo pipefail
twin=${1:-target/release/twin}
out=${2:-target/placement-sweep}
suit="$(dirname "$0")/../data/humans/test_mocapbank.suit.mcap"
echo "| at (x, y) | none | gpm:10 | ogpm | nsbm | closest pair (nsbm) | drift ogpm / nsbm (mm) |"
echo "|---|---|---|---|---|---|---|"
for x in 0.6 0.75 0.9; do
  for y in -0.3 0.0 0.3; do
    dir="$out/$x,$y"
    "$twin" compare --human "$suit" --human-at "$x,$y,-0.7753886462595116,180" --out "$dir" --quiet >/dev/null
    python3 - "$dir/compare.json" "$x, $y" <<'PY'
import json, sys
rows = {r["method"]: r for r in json.load(open(sys.argv[1]))["rows"]}
cm = " | ".join("%.1f" % (100 * rows[m]["min_distance_m"]) for m in ("none", "gpm:10", "ogpm", "nsbm"))
drift = "%.2f / %.2f" % tuple(1e3 * rows[m]["ee_drift_position_m"] for m in ("ogpm", "nsbm"))
print("| %s | %s | %s | %s |" % (sys.argv[2], cm, rows["nsbm"]["closest_pair"], drift))
PY
  done
done
