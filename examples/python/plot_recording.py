"""Notebook-style: read a twin recording with `mcap` + `mcap-ros2-support` (no code of the
twin's) and plot the robot-human distance, S_p and the null-space activation with matplotlib.

    pip install mcap mcap-ros2-support matplotlib
    twin run --lockstep --record run.mcap
    python examples/python/plot_recording.py run.mcap --out distance.png

Prints a JSON summary: messages per topic, the minimum distance and when.
"""
import argparse
import json

import matplotlib

matplotlib.use("Agg")  # files, no window
import matplotlib.pyplot as plt  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recording")
    p.add_argument("--out", default="distance.png")
    a = p.parse_args()

    # %% read: every diagnostics message, decoded by its ROS 2 definition
    counts = {}
    t, distance, sp, activation = [], [], [], []
    with open(a.recording, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for cid, n in summary.statistics.channel_message_counts.items():
            counts[summary.channels[cid].topic] = n
        # only the controller's diagnostics (the file also has Foxglove's protobuf channels)
        topics = [
            c.topic
            for c in summary.channels.values()
            if summary.schemas[c.schema_id].name == "twin_msgs/msg/Diagnostics"
        ]
        for schema, channel, message, d in reader.iter_decoded_messages(topics=topics):
            # the state each answered, at 1 kHz: the twin's clock, lockstep or not
            t.append(d.seq * 1e-3)
            # no one tracked: the distance is infinite on the wire
            distance.append(d.human_distance_m if d.people > 0 else float("nan"))
            sp.append(d.protective_separation_m)
            activation.append(d.activation)
    if not t:
        raise SystemExit(f"{a.recording}: no twin_msgs/msg/Diagnostics messages")
    t = [x - t[0] for x in t]

    # %% plot: distance and S_p above, the activation below
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(10, 6))
    ax1.plot(t, distance, label="robot-human distance")
    ax1.plot(t, sp, "--", label="S_p (ISO/TS 15066)")
    ax1.set_ylabel("m")
    ax1.legend()
    ax2.plot(t, activation, color="tab:green")
    ax2.set_ylabel("activation s")
    ax2.set_xlabel("twin time (s, cycles at 1 kHz)")
    fig.suptitle(a.recording)
    fig.tight_layout()
    fig.savefig(a.out, dpi=100)

    finite = [(d, k) for k, d in enumerate(distance) if d == d and abs(d) != float("inf")]
    low = min(finite) if finite else (float("nan"), -1)
    print(json.dumps({
        "topics": dict(counts),
        "diagnostics": len(t),
        "min_distance_m": low[0],
        "min_at_index": low[1],
        "out": a.out,
    }))


if __name__ == "__main__":
    main()
