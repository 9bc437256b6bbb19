#!/usr/bin/env bash
# The crate graph's rule: no core depends on a shell. Every core below builds without its
# default features and has no zenoh in its dependency tree; the shells (twin-node, twin-bus,
# the launcher, the nodes behind the `node` features) are the only crates that link it.
set -euo pipefail
cd "$(dirname "$0")/.."
cores="twin-types twin-model twin-protocol twin-world twin-sim twin-fci-server twin-fci-models franka-fci twin-mcap twin-lab controller human-tracker bridges twin-franka"
fail=0
for p in $cores; do
  tree=$(cargo tree -p "$p" -e normal --no-default-features --prefix none)
  if grep -qE '^(zenoh|twin-bus|twin-node|twin) ' <<<"$tree"; then
    echo "layers: $p (a core) depends on a shell: $(grep -E '^(zenoh|twin-bus|twin-node|twin) ' <<<"$tree" | sort -u | tr '\n' ' ')" >&2
    fail=1
  fi
done
# the lab is what the tests and the launcher call as a library: zenoh-free with its defaults too
if cargo tree -p twin-lab -e normal --prefix none | grep -qE '^zenoh '; then
  echo "layers: twin-lab pulls zenoh in with its default features" >&2
  fail=1
fi
# the code that drives a real arm (twin-franka: `twin franka`'s bridge, its FCI client from
# franka-fci, the Panda's limits and thresholds from twin-model) links no simulator, nor do
# the recording's bridges
for p in twin-franka bridges; do
  sim=$(cargo tree -p "$p" -e normal --prefix none | { grep -E '^(twin-sim|twin-fci-server|twin-node) ' || true; } | sort -u | tr '\n' ' ')
  if [ -n "$sim" ]; then
    echo "layers: $p links the simulator: $sim" >&2
    fail=1
  fi
done
# the clock passed in: the cores take every stamp and time as an argument (the nodes stamp
# with twin_bus::stamp_for: the wall clock in real time, the twin's time in lockstep), so a
# lockstep run's messages repeat byte for byte. Where the wall clock is read: Stamp's own
# definition, and the shells inside a core crate (its node, command line and live source);
# twin-fci-server (a 1 kHz server) and twin-lab's solve timing measure time on purpose.
clock_cores="twin/types/src twin/model/src twin/protocol/src twin/world/src twin/sim/src twin/mcap/src twin/fci/src twin/fci-models/src controller/src human-tracker/src bridges/franka/src"
clock_shells='^(twin/types/src/stamp\.rs|controller/src/node\.rs|human-tracker/src/(node|live|main|cli)\.rs|human-tracker/src/(cli|node)/[^:]*|human-tracker/src/operator/node\.rs|bridges/franka/src/node/[^:]*):'
clock=$(grep -rnE '(Stamp|Instant|SystemTime)::now\(' $clock_cores | grep -vE "$clock_shells" || true)
if [ -n "$clock" ]; then
  echo "layers: a core reads the wall clock (pass the stamp in):" >&2
  echo "$clock" >&2
  fail=1
fi
[ "$fail" = 0 ] && echo "layers: no core depends on a shell ($cores); twin-franka and bridges link no simulator; no core reads the clock ($clock_cores)"
exit "$fail"
