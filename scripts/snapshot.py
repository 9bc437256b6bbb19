#!/usr/bin/env python3
"""Result snapshots of the twin, to show that a change moves no result (or by how much).

    scripts/snapshot.py take BIN DIR     # run every shipped scenario in lockstep, the method
                                         # comparison and the guiding comparison with BIN
    scripts/snapshot.py diff A B         # every figure that differs, with its largest
                                         # relative change; exit 1 if any differs

Each run's JSON is kept with its wall-clock figures taken out (cycle and solve times, loop
latencies, wall time: the machine's, not the run's), so two snapshots of the same code are
equal to the bit and a difference is a result that moved.
"""
import json
import math
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent

# keys whose values are this machine's timing, not the run's result
TIMING = (
    "cycle_time_us",
    "loop_latency_us",
    "loop_transport_us",
    "wall_time_s",
    "twin_step_total_us",
    "controller_total_us",
    "clock_overruns",
    "solve_us",
    "solve_time_us",
    "controller_p99_us",
)


def strip(v):
    if isinstance(v, dict):
        return {
            k: strip(x)
            for k, x in v.items()
            if k not in TIMING and not k.endswith("_us") and "wall" not in k
        }
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v


def keep(src, dst):
    data = json.loads(pathlib.Path(src).read_text())
    pathlib.Path(dst).write_text(json.dumps(strip(data), indent=1, sort_keys=True))


def run(cmd):
    r = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    if r.returncode != 0:
        sys.exit(f"snapshot: {' '.join(map(str, cmd))} failed:\n{r.stderr.decode()[-2000:]}")


def take(bin_, out):
    out = pathlib.Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "raw"
    tmp.mkdir(exist_ok=True)
    for toml in sorted((ROOT / "data" / "scenarios").glob("*.toml")):
        raw = tmp / f"{toml.stem}.json"
        run([bin_, "run", "--lockstep", str(toml), "--report", raw])
        keep(raw, out / f"lockstep-{toml.stem}.json")
        print(f"  {toml.stem}", flush=True)
    raw = tmp / "default.json"
    run([bin_, "run", "--lockstep", "--report", raw])
    keep(raw, out / "lockstep-default.json")
    run([bin_, "compare", "--out", tmp / "compare", "--quiet"])
    keep(tmp / "compare" / "compare.json", out / "compare.json")
    run([bin_, "compare-guiding", "--out", tmp / "guiding", "--quiet"])
    keep(tmp / "guiding" / "compare-guiding.json", out / "compare-guiding.json")


def leaves(v, path=""):
    if isinstance(v, dict):
        for k, x in v.items():
            yield from leaves(x, f"{path}.{k}")
    elif isinstance(v, list):
        # a time series' rows share their figures' names: one name per column
        for i, x in enumerate(v):
            yield from leaves(x, f"{path}[]" if isinstance(x, (dict, list)) else f"{path}[{i}]")
    else:
        yield path, v


def diff(a, b):
    a, b = pathlib.Path(a), pathlib.Path(b)
    moved = 0
    for fa in sorted(a.glob("*.json")):
        fb = b / fa.name
        if not fb.exists():
            print(f"{fa.name}: missing in {b}")
            moved += 1
            continue
        if fa.read_bytes() == fb.read_bytes():
            continue
        la = list(leaves(json.loads(fa.read_text())))
        lb = list(leaves(json.loads(fb.read_text())))
        if len(la) != len(lb):
            print(f"{fa.name}: {len(la)} figures against {len(lb)}")
            moved += 1
            continue
        worst = {}
        for (pa, va), (pb, vb) in zip(la, lb):
            if pa != pb:
                worst[pa] = math.inf
            elif va != vb:
                if isinstance(va, (int, float)) and isinstance(vb, (int, float)):
                    scale = max(abs(va), abs(vb))
                    rel = abs(va - vb) / scale if scale > 0 else 0.0
                else:
                    rel = math.inf
                worst[pa] = max(worst.get(pa, 0.0), rel)
        for p, rel in sorted(worst.items()):
            print(f"{fa.name}: {p} largest relative change {rel:.3e}")
        moved += 1
    print(f"{moved} of {len(list(a.glob('*.json')))} snapshots differ")
    return 1 if moved else 0


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "take":
        take(sys.argv[2], sys.argv[3])
    elif len(sys.argv) == 4 and sys.argv[1] == "diff":
        sys.exit(diff(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)
