"""Subscribe to a live twin's robot state and tracked people with only `eclipse-zenoh` from
PyPI, and decode them by hand: the wire is ROS 2 CDR (little endian), laid out as the
`twin_msgs/msg/*` definitions say (see `twin_protocol::ros2`).

    pip install eclipse-zenoh
    twin run --listen tcp/127.0.0.1:7447 &
    python examples/python/live_state.py --connect tcp/127.0.0.1:7447 --count 50

Prints one JSON object a line: {"key": ..., "type": ..., ...fields}.
"""
import argparse
import json
import math
import struct
import threading

import zenoh

# the contract's names, generated from the Rust vocabulary (twin_names.py beside this file)
from twin_names import ERRORS, ROBOT_MODES, SEGMENTS, STEPPINGS


class Cdr:
    """A little-endian CDR reader; alignment counts from the end of the 4-byte header."""

    def __init__(self, data):
        if data[0:2] != b"\x00\x01":
            raise ValueError("not little-endian CDR")
        self.b, self.pos = data, 4

    def _align(self, n):
        self.pos += (-(self.pos - 4)) % n

    def _take(self, fmt, size):
        self._align(size)
        v = struct.unpack_from("<" + fmt, self.b, self.pos)[0]
        self.pos += size
        return v

    def u8(self):
        v = self.b[self.pos]
        self.pos += 1
        return v

    def i32(self):
        return self._take("i", 4)

    def u32(self):
        return self._take("I", 4)

    def u64(self):
        return self._take("Q", 8)

    def f64(self):
        return self._take("d", 8)

    def f64s(self, n):
        return [self.f64() for _ in range(n)]

    def string(self):
        n = self.u32()
        s = self.b[self.pos : self.pos + n - 1].decode()
        self.pos += n
        return s

    def header(self):
        sec, nanosec = self.i32(), self.u32()
        return {"stamp": sec + nanosec * 1e-9, "frame_id": self.string()}


def robot_state(r):
    """twin_msgs/msg/RobotState: sensor_msgs/msg/JointState's fields, then the twin's."""
    m = {"header": r.header()}
    m["name"] = [r.string() for _ in range(r.u32())]
    m["position"] = r.f64s(r.u32())
    m["velocity"] = r.f64s(r.u32())
    m["effort"] = r.f64s(r.u32())
    m["seq"] = r.u64()
    m["time_s"] = r.f64()
    m["dq_c"], m["ddq_c"] = r.f64s(7), r.f64s(7)
    m["flange_position"], m["flange_orientation"] = r.f64s(3), r.f64s(4)
    m["mode"], m["error"], m["stepping"] = (
        ROBOT_MODES[r.u8()], ERRORS[r.u8()], STEPPINGS[r.u8()]
    )
    m["missed_cycles"], m["last_command_seq"] = r.u32(), r.u64()
    return m


def finite_or_none(x):
    """JSON has no NaN or infinity: the wire's "none" markers print as null."""
    return x if math.isfinite(x) else None


def body_capsules(r):
    """twin_msgs/msg/BodyCapsules: one person as capsules in panda_link0."""
    m = {"header": r.header(), "seq": r.u64(), "person": r.string()}
    m["time_s"], m["recording_time_s"] = r.f64(), r.f64()
    # when the next frame is due (inf on the wire, null here: none follows);
    # no capsules: the person left
    m["next_time_s"] = finite_or_none(r.f64())
    # the tracker's own measure of the fastest point's speed (NaN on the wire,
    # null here: none measured, the controller differences the poses)
    m["measured_speed_m_s"] = finite_or_none(r.f64())
    caps = []
    for _ in range(r.u32()):
        seg = r.u8()
        caps.append({
            "segment": SEGMENTS[seg] if seg < len(SEGMENTS) else seg,
            "a": r.f64s(3),
            "b": r.f64s(3),
            "radius": r.f64(),
        })
    m["capsules"] = caps
    return m


DECODERS = {"twin.RobotState": robot_state, "twin.BodyCapsules": body_capsules}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", action="append", default=[], help="zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--prefix", default="twin")
    p.add_argument("--count", type=int, default=0, help="exit after this many messages (0: never)")
    p.add_argument("--timeout-s", type=float, default=60.0)
    a = p.parse_args()

    conf = zenoh.Config()
    if a.connect:
        conf.insert_json5("connect/endpoints", json.dumps(a.connect))
        conf.insert_json5("scouting/multicast/enabled", "false")
    done = threading.Event()
    lock = threading.Lock()
    printed = [0]

    def on_sample(sample):
        # the encoding is application/cdr;twin.Type/VERSION
        schema = str(sample.encoding).split(";", 1)[-1]
        name = schema.rsplit("/", 1)[0]
        decode = DECODERS.get(name)
        if decode is None:
            return
        m = decode(Cdr(bytes(sample.payload.to_bytes())))
        with lock:
            if done.is_set():
                return
            print(json.dumps({"key": str(sample.key_expr), "type": name, **m}, allow_nan=False), flush=True)
            printed[0] += 1
            if a.count and printed[0] >= a.count:
                done.set()

    with zenoh.open(conf) as session:
        subs = [
            session.declare_subscriber(f"{a.prefix}/robot/state", on_sample),
            session.declare_subscriber(f"{a.prefix}/human/capsules/*", on_sample),
        ]
        done.wait(a.timeout_s)
        for s in subs:
            s.undeclare()
    if a.count and printed[0] < a.count:
        raise SystemExit(f"only {printed[0]} of {a.count} messages within {a.timeout_s} s")


if __name__ == "__main__":
    main()
