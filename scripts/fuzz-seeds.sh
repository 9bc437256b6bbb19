#!/usr/bin/env bash
# Makes the fuzz targets' seed corpus (tests/fuzz/corpus/TARGET/) from the data the project
# ships, with its own release binaries: small, valid inputs of every decoder for the fuzzer to
# mutate from. The corpus is committed; run this again when a format changes.
# Usage: scripts/fuzz-seeds.sh   (after `cargo build --release -p twin -p human-tracker`)
set -euo pipefail
cd "$(dirname "$0")/.."
corpus=tests/fuzz/corpus
twin=target/release/twin
tracker=target/release/human-tracker
python=${TWIN_PYTHON:-python3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for t in contract recording suit_mcap bvh mvnx scenario fci_tcp fci_udp; do
  rm -rf "${corpus:?}/$t"
  mkdir -p "$corpus/$t"
done

# BVH: the shipped capture's hierarchy and its first four frames
awk '/^Frames:/ {print "Frames: 4"; next} {print} /^Frame Time:/ {n = 0; on = 1; next} on && ++n >= 4 {exit}' \
  data/humans/test_mocapbank.bvh > "$corpus/bvh/mocapbank-4.bvh"
# suit recordings, MCAP and MVNX, imported from it
"$tracker" import "$corpus/bvh/mocapbank-4.bvh" --out "$corpus/suit_mcap/mocapbank-4.suit.mcap" >/dev/null
"$tracker" import "$corpus/bvh/mocapbank-4.bvh" --out "$corpus/mvnx/mocapbank-4.mvnx" >/dev/null

# scenarios and the tools' compensation files
cp data/scenarios/*.toml "$corpus/scenario/"
cp data/payloads/*.toml "$corpus/scenario/"

# a short recording of the default run with its person, whole and cut in the middle
"$twin" run --lockstep --cycles 20 --record "$tmp/run.mcap" >/dev/null 2>&1
# and of a guided run (the operator's and the sensor's wrenches) and a plane (obstacles)
"$twin" run data/scenarios/guide-circle-yz.toml --lockstep --cycles 20 --record "$tmp/guide.mcap" >/dev/null 2>&1
"$twin" run data/scenarios/plane-nsbm.toml --lockstep --cycles 20 --record "$tmp/plane.mcap" >/dev/null 2>&1
cp "$tmp/run.mcap" "$corpus/recording/run-20.mcap"
head -c $(( $(stat -c %s "$tmp/run.mcap") / 2 )) "$tmp/run.mcap" > "$corpus/recording/run-20-cut.mcap"

# the contract: one recorded sample of every message type, its type's index first
"$python" - "$corpus/contract" "$tmp/run.mcap" "$tmp/guide.mcap" "$tmp/plane.mcap" <<'PY'
import sys
from mcap.reader import make_reader
order = ["RobotState", "JointVelocityCommand", "Wrench", "Diagnostics", "Obstacles",
         "BodyCapsules", "OperatorWrench", "RecoveryReply", "ScenarioReply"]
seen = set()
for path in sys.argv[2:]:
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            enc = channel.metadata.get("zenoh_encoding", "")
            name = enc.split(";twin.")[-1].split("/")[0] if ";twin." in enc else None
            if name in order and name not in seen:
                seen.add(name)
                with open("%s/%s" % (sys.argv[1], name), "wb") as out:
                    out.write(bytes([order.index(name)]) + message.data)
print("contract seeds:", ", ".join(sorted(seen)))
PY

# FCI: the requests real libfranka clients sent (both versions), and zeroed UDP packets of
# each version's command and state sizes
"$python" - "$corpus" <<'PY'
import json, sys
corpus = sys.argv[1]
for version, pick in (("v5", 0), ("v10", 1)):
    stream = b"".join(bytes.fromhex(r["hex"]) for r in
                      json.load(open("twin/fci/tests/golden/%s-requests.json" % version)))
    open("%s/fci_tcp/%s-session" % (corpus, version), "wb").write(bytes([pick]) + stream)
for pick, sizes in ((0, (370, 2373)), (1, (371, 1377))):
    for size in sizes:
        open("%s/fci_udp/v%d-%d" % (corpus, 5 if pick == 0 else 10, size), "wb").write(
            bytes([pick]) + bytes(size))
PY
for t in contract recording suit_mcap bvh mvnx scenario fci_tcp fci_udp; do
  echo "$t: $(ls "$corpus/$t" | wc -l) seeds, $(du -sk "$corpus/$t" | cut -f1) KiB"
done
