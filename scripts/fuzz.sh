#!/usr/bin/env bash
# Runs every fuzz target (tests/fuzz, `cargo fuzz` on the nightly toolchain) for SECONDS each,
# from its committed seed corpus and saved findings, and prints a table: executions, coverage,
# corpus and crashes. A crash's input is copied into tests/fuzz/regressions/TARGET/, which
# `cargo test -p twin-tests --test fuzz_regressions` replays on stable; the script then exits 1.
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]   (default 60 s, every target)
#   FUZZ_DEV=1   an unoptimised build (CI's smoke: builds in a third of the time)
#   FUZZ_JOBS=N  N fuzzing processes per target (default 1)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(contract recording suit_mcap bvh mvnx scenario fci_tcp fci_udp mvn)
toolchain=${FUZZ_TOOLCHAIN:-nightly}
cargo "+$toolchain" --version >/dev/null 2>&1 || { echo "fuzz: no $toolchain toolchain (rustup toolchain install $toolchain)" >&2; exit 2; }
cargo "+$toolchain" fuzz --version >/dev/null 2>&1 || { echo "fuzz: cargo-fuzz missing (cargo install cargo-fuzz --locked)" >&2; exit 2; }
dev=()
[ -n "${FUZZ_DEV:-}" ] && dev=(--dev)
fuzz=(cargo "+$toolchain" fuzz)
"${fuzz[@]}" build --fuzz-dir tests/fuzz "${dev[@]}" 2>&1 | tail -1
work=target/fuzz
mkdir -p "$work"
printf '| target | seconds | executions | exec/s | coverage (edges) | corpus | crashes |\n|---|---|---|---|---|---|---|\n' > "$work/summary.md"
failed=0
for t in "${targets[@]}"; do
  rm -rf "${work:?}/artifacts/$t"
  mkdir -p "$work/corpus/$t" "tests/fuzz/regressions/$t" "$work/artifacts/$t"
  log="$work/$t.log"
  # new inputs go to the working corpus; the committed seeds and findings are only read
  jobs=()
  [ "${FUZZ_JOBS:-1}" -gt 1 ] && jobs=(-jobs="$FUZZ_JOBS" -workers="$FUZZ_JOBS")
  set +e
  "${fuzz[@]}" run --fuzz-dir tests/fuzz "${dev[@]}" "$t" \
    "$work/corpus/$t" "tests/fuzz/corpus/$t" "tests/fuzz/regressions/$t" -- \
    -max_total_time="$seconds" -timeout=10 -print_final_stats=1 "${jobs[@]}" \
    -artifact_prefix="$work/artifacts/$t/" >"$log" 2>&1
  rc=$?
  set -e
  # parallel jobs log to fuzz-N.log in the working directory
  for f in fuzz-*.log; do [ -e "$f" ] && cat "$f" >> "$log" && rm -f "$f"; done
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | awk '{s += $2} END {print s + 0}')
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | awk '{s += $2} END {print s + 0}')
  cov=$(grep -oE '(#[0-9]+|DONE).*cov: [0-9]+' "$log" | grep -oE 'cov: [0-9]+' | tail -1 | awk '{print $2}')
  corpus=$(ls "$work/corpus/$t" | wc -l)
  crashes=0
  for a in "$work/artifacts/$t"/*; do
    [ -e "$a" ] || continue
    crashes=$((crashes + 1))
    cp "$a" "tests/fuzz/regressions/$t/"
    echo "fuzz: $t found $(basename "$a"), saved in tests/fuzz/regressions/$t/ (log: $log)" >&2
  done
  if [ "$rc" -ne 0 ] && [ "$crashes" -eq 0 ]; then
    echo "fuzz: $t exited $rc without a finding; its log:" >&2
    tail -20 "$log" >&2
    crashes=1
  fi
  [ "$crashes" -gt 0 ] && failed=1
  printf '| %s | %s | %s | %s | %s | %s | %s |\n' "$t" "$seconds" "$execs" "$rate" "${cov:-?}" "$corpus" "$crashes" >> "$work/summary.md"
done
cat "$work/summary.md"
exit $failed
