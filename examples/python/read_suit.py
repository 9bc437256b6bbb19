"""Reads a suit recording (human-tracker import ... --out suit.mcap) with only the `mcap`
package from PyPI, and prints a JSON summary: frames, rate, segments, the body's height and
one frame's orientations and positions.

    pip install mcap
    python examples/python/read_suit.py suit.mcap [FRAME]
"""

import json
import sys

from mcap.reader import make_reader


def read_suit(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        suit = {m.name: m.metadata for m in reader.iter_metadata()}["suit"]
        body = {a.name: json.loads(a.data) for a in reader.iter_attachments()}["body.json"]
        frames = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/suit/frames"])]
        imu = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/suit/imu"])]
    return suit, body, frames, imu


def main():
    path = sys.argv[1]
    k = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    suit, body, frames, imu = read_suit(path)
    segments = suit["segments"].split(",")
    print(json.dumps({
        "frames": len(frames),
        "rate_hz": float(suit["rate_hz"]),
        "segments": segments,
        "height_m": body["height"],
        "time_s": frames[k]["time_s"],
        # segment name -> [w, x, y, z] and [x, y, z] (m), suit frame
        "orientations": dict(zip(segments, frames[k]["orientations"])),
        "positions": dict(zip(segments, frames[k]["positions"])),
        "imu_frames": len(imu),
    }))


if __name__ == "__main__":
    main()
