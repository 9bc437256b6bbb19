"""Reads an Xsens MVNX file with the `mvnx` package from PyPI and prints a JSON summary: the
frame rate, segment and sensor labels, the number of normal frames, and one frame's segment
orientations (w x y z) and positions, so a test can compare them with the twin's reader.

    pip install mvnx
    python examples/python/read_mvnx.py FILE.mvnx [FRAME]
"""

import json
import sys

import mvnx


def main():
    path = sys.argv[1]
    k = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    m = mvnx.load(path)
    print(json.dumps({
        "frame_rate": float(m.frameRate),
        "segment_count": int(m.segmentCount),
        "segments": [m.segments[i] for i in sorted(m.segments, key=int)],
        "sensors": m.sensors,
        "frames": int(m.orientation.shape[0]),
        "orientation": m.orientation[k].tolist(),
        "position": m.position[k].tolist(),
        "sensor_free_acceleration": m.sensorFreeAcceleration[k].tolist(),
        "time_ms": [float(t) for t in m.time[: k + 1]],
    }))


if __name__ == "__main__":
    main()
