#!/usr/bin/env bash
# A soak: the twin, the controller, a human tracker, the operator, the recorder and the
# Foxglove bridge, each its own process, in real time for MINUTES on the guided scenario with
# a bystander; then a report of missed cycles and loop-latency percentiles per window (the
# twin's own `--stats-every-s` lines), every process's memory (VmRSS) at the start and the end,
# and whether each one lived to the end and grew by no more than the bound. A reflex (a stall
# of 20 cycles on a loaded machine is one) is cleared as a lab's supervisor would, by `twin
# recover` every 5 s once the arm stands, and counted: the hour goes on instead of idling in
# reflex, and the report says how many there were.
# Usage: scripts/soak.sh [--minutes N] [--window-s S] [--bound-mib M] [--twin BIN] [--out DIR]
#                       [--realtime try|enforce|ignore]
#   defaults: 60 minutes, 600 s windows, 32 MiB, target/release/twin, target/soak, try (the
#   twin and the controller take SCHED_FIFO and locked memory where granted; ignore is the
#   baseline without)
# Exits 1 if a process died or grew beyond the bound, or the recorder dropped a message or wrote
# no summary (each message zenoh lost on the way to it is named); the figures are in DIR/soak.md.
set -euo pipefail
cd "$(dirname "$0")/.."
minutes=60; window=600; bound=32; twin=target/release/twin; out=target/soak; realtime=try
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) minutes=$2; shift 2 ;;
    --window-s) window=$2; shift 2 ;;
    --bound-mib) bound=$2; shift 2 ;;
    --twin) twin=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --realtime) realtime=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
[ -x "$twin" ] || { echo "no twin binary at $twin (cargo build --release -p twin)" >&2; exit 2; }
rm -rf "$out"; mkdir -p "$out"
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
fox=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
ep="tcp/127.0.0.1:$port"
scenario=data/scenarios/guide-circle-yz-bystander.toml
names=(); pids=()
start() {  # name, args...
  local name=$1; shift
  "$twin" "$@" >"$out/$name.out" 2>"$out/$name.log" &
  names+=("$name"); pids+=($!)
}
cleanup() {
  if [ -n "${supervisor:-}" ]; then kill "$supervisor" 2>/dev/null || true; fi
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
}
trap cleanup EXIT
start twin sim --listen "$ep" --scenario "$scenario" --cycles 0 --quiet \
  --stats-every-s "$window" --report "$out/report.json" --wait-s 60 --realtime "$realtime"
sleep 1
start controller controller --connect "$ep" --realtime "$realtime"
start human-tracker human-tracker replay data/humans/test_mocapbank.suit.mcap --connect "$ep" \
  --person bystander --loop --wait-s 30
start operator operator --connect "$ep"
start recorder record --connect "$ep" --out "$out/soak.mcap"
start foxglove viz --connect "$ep" --foxglove "127.0.0.1:$fox"
# the supervisor: `twin recover` clears a reflex once the arm stands, and says so
( while sleep 5; do
    "$twin" recover --connect "$ep" --timeout-s 2 2>/dev/null | grep '^recovered' >> "$out/recoveries.log" || true
  done ) &
supervisor=$!
rss() { awk '/VmRSS/ {print int($2 / 1024)}' "/proc/$1/status" 2>/dev/null || echo dead; }
# memory once every node runs and the first laps are under way
sleep 30
declare -A rss0
for i in "${!pids[@]}"; do rss0[$i]=$(rss "${pids[$i]}"); done
# every process's memory once a window, to tell a plateau from a slope
t0=$(date +%s); next=$((t0 + window))
printf '| s |' > "$out/rss.md"; for n in "${names[@]}"; do printf ' %s |' "$n" >> "$out/rss.md"; done
printf '\n|---|' >> "$out/rss.md"; for _ in "${names[@]}"; do printf -- '---|' >> "$out/rss.md"; done
printf '\n| 30 |' >> "$out/rss.md"; for i in "${!pids[@]}"; do printf ' %s |' "${rss0[$i]}" >> "$out/rss.md"; done
echo >> "$out/rss.md"
end=$(( $(date +%s) + minutes * 60 - 30 ))
while [ "$(date +%s)" -lt "$end" ]; do
  sleep 5
  for i in "${!pids[@]}"; do
    kill -0 "${pids[$i]}" 2>/dev/null || { echo "soak: ${names[$i]} died; its log:" >&2; tail -5 "$out/${names[$i]}.log" >&2; end=0; }
  done
  if [ "$(date +%s)" -ge "$next" ]; then
    printf '| %s |' $(( $(date +%s) - t0 + 30 )) >> "$out/rss.md"
    for i in "${!pids[@]}"; do printf ' %s |' "$(rss "${pids[$i]}")" >> "$out/rss.md"; done
    echo >> "$out/rss.md"
    next=$((next + window))
  fi
done
declare -A rss1 alive
for i in "${!pids[@]}"; do
  rss1[$i]=$(rss "${pids[$i]}")
  if kill -0 "${pids[$i]}" 2>/dev/null; then alive[$i]=yes; else alive[$i]=no; fi
done
kill "$supervisor" 2>/dev/null || true
# the twin first (it writes its report on Ctrl-C), then the rest
kill -INT "${pids[0]}" 2>/dev/null || true
for _ in $(seq 100); do kill -0 "${pids[0]}" 2>/dev/null || break; sleep 0.1; done
for i in "${!pids[@]}"; do kill -INT "${pids[$i]}" 2>/dev/null || true; done
# every process ends in its own time (the recorder writes what it queued, then its summary)
for p in "${pids[@]}"; do
  for _ in $(seq 300); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
done
failed=0
# what the recorder kept: nothing may be dropped by its own queue, and every message zenoh
# lost on the way (a hole in a publisher's own count) is named, by key and publisher
rec_line=$(grep -h '^recorded' "$out/recorder.log" | tail -1 || true)
rec_dropped=$(sed -nE 's/.*, ([0-9]+) dropped,.*/\1/p' <<< "$rec_line")
rec_lost=$(sed -nE 's/.*\(([0-9]+) lost on the way,.*/\1/p' <<< "$rec_line")
if [ -z "$rec_line" ] || [ -z "$rec_dropped" ] || [ "$rec_dropped" != 0 ]; then failed=1; fi
{
  echo "# soak: $minutes min in real time, every node its own process ($scenario), --realtime $realtime"
  echo
  grep -h "SCHED_FIFO\|real time not asked" "$out/twin.log" "$out/controller.log" | sed 's/^/    /' || true
  echo
  echo "| window (s) | cycles | missed while moving | reflexes | loop latency p50 / p99 / max (us) |"
  echo "|---|---|---|---|---|"
  grep '^stats:' "$out/twin.log" | sed -E 's/stats: t ([0-9]+) s, cycles ([0-9]+), missed ([0-9]+), reflexes ([0-9]+), loop latency p50 ([0-9]+) p99 ([0-9]+) max ([0-9]+) us/| \1 | \2 | \3 | \4 | \5 \/ \6 \/ \7 |/' || true
  echo
  echo "memory (VmRSS, MiB) by the time since the start (s):"
  echo
  cat "$out/rss.md"
  echo
  echo "| process | VmRSS start (MiB) | VmRSS end (MiB) | growth (MiB) | alive at the end |"
  echo "|---|---|---|---|---|"
  for i in "${!pids[@]}"; do
    a=${rss0[$i]}; b=${rss1[$i]}
    if [[ "$a" =~ ^[0-9]+$ && "$b" =~ ^[0-9]+$ ]]; then g=$((b - a)); else g="?"; fi
    echo "| ${names[$i]} | $a | $b | $g | ${alive[$i]} |"
    if [ "${alive[$i]}" != yes ] || [ "$g" = "?" ] || [ "$g" -gt "$bound" ]; then failed=1; fi
  done
  echo
  if [ -f "$out/report.json" ]; then
    python3 - "$out/report.json" "$minutes" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
hours = float(sys.argv[2]) / 60.0
l = r["loop_latency_us"]
from collections import Counter
errors = Counter(str(e["error"]) for e in r["robot_errors"])
print("whole run: %d missed cycles, loop latency p50 %.0f p99 %.0f max %.0f us, robot errors %d%s"
      % (r["missed_cycles"], l["p50"], l["p99"], l["max"], len(r["robot_errors"]),
         "".join(" (%s %d)" % kv for kv in sorted(errors.items()))))
print("per hour: %.0f missed cycles, %.1f reflexes"
      % (r["missed_cycles"] / hours, len(r["robot_errors"]) / hours))
PY
  fi
  echo "reflexes cleared by the supervisor: $(wc -l < "$out/recoveries.log" 2>/dev/null || echo 0)"
  echo
  echo "recorder: ${rec_line:-no summary (the recorder did not end cleanly)}"
  if [ "${rec_lost:-0}" != 0 ]; then
    echo
    echo "messages lost on the way to the recorder (zenoh dropped them at a publisher whose queue to the"
    echo "recorder stayed full past its wait; the real-time publishers do not block the loop for a subscriber):"
    echo
    grep -h '^lost on the way' "$out/recorder.log" | sed 's/^/    /' || true
  fi
  echo "(sequence gaps on robot/command, controller/diagnostics and operator/wrench are states nobody answered,"
  echo " such as stale ones the controller refused; they are in the missed cycles above, not losses)"
  echo
  if [ "$failed" = 0 ]; then
    echo "every process alive at the end, none grew by more than $bound MiB, the recorder dropped nothing"
  else
    echo "FAILED: a process died or grew by more than $bound MiB, or the recorder dropped messages or wrote no summary"
  fi
} > "$out/soak.md"
# (not a pipe into tee: `failed` is set in this shell, and decides the exit)
cat "$out/soak.md"
exit $failed
