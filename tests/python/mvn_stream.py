"""Xsens MVN's real-time network stream (MXTP), written from the published specification
(Xsens MV0305P, "MVN real-time network streaming protocol specification", Rev N) with the
corrections MVN's own senders need (68-byte tracker items, a length before the time code's 12
characters, a 36-byte centre of mass), in Python's standard library only: no code shared with
the Rust side, so each checks the other.

    python mvn_stream.py receive PORT COUNT OUT.json   decode COUNT datagrams from UDP PORT
    python mvn_stream.py encode OUT.bin OUT.json       write the reference datagrams and values
    python mvn_stream.py golden OUT.bin                the 23-segment type-02 golden datagram
    python mvn_stream.py hermes IN.bin OUT.json        decode with pysio-hermes-mvn's parser

Datagram files hold each datagram as a 4-byte big-endian length and its bytes.
"""
import json
import math
import socket
import struct
import sys

HEADER = struct.Struct(">4s2sIBBIBBBBHH")  # 24 bytes
assert HEADER.size == 24

BODY = ["Pelvis", "L5", "L3", "T12", "T8", "Neck", "Head", "RightShoulder", "RightUpperArm",
        "RightForeArm", "RightHand", "LeftShoulder", "LeftUpperArm", "LeftForeArm", "LeftHand",
        "RightUpperLeg", "RightLowerLeg", "RightFoot", "RightToe", "LeftUpperLeg", "LeftLowerLeg",
        "LeftFoot", "LeftToe"]


def header(data):
    magic, kind, sample, counter, items, time_ms, character, segs, props, fingers, _res, size = \
        HEADER.unpack_from(data, 0)
    return {
        "magic": magic.decode("latin-1"), "type": int(kind.decode("ascii")), "sample": sample,
        "fragment": counter & 0x7F, "last": bool(counter & 0x80), "items": items,
        "time_ms": time_ms, "character": character, "body_segments": segs, "props": props,
        "fingers": fingers, "payload_size": size,
    }


def string_at(p, at):
    (n,) = struct.unpack_from(">i", p, at)
    return p[at + 4:at + 4 + n].decode("utf-8"), at + 4 + n


def decode(data):
    """One datagram as a dict: its header and its payload's fields."""
    h = header(data)
    p = data[24:]
    if h["payload_size"] and h["payload_size"] != len(p):
        raise ValueError("payload size %d, %d bytes follow" % (h["payload_size"], len(p)))
    t = h["type"]
    out = {"header": h}
    if t == 2:
        assert len(p) % 32 == 0
        out["segments"] = [
            {"id": i, "position": list(pos), "quaternion": list(q)}
            for i, *rest in [struct.unpack_from(">i3f4f", p, k) for k in range(0, len(p), 32)]
            for pos, q in [(rest[0:3], rest[3:7])]
        ]
    elif t == 21:
        assert len(p) % 40 == 0
        out["segments"] = [
            {"id": v[0], "position": list(v[1:4]), "velocity": list(v[4:7]),
             "acceleration": list(v[7:10])}
            for v in [struct.unpack_from(">i9f", p, k) for k in range(0, len(p), 40)]
        ]
    elif t == 22:
        assert len(p) % 44 == 0
        out["segments"] = [
            {"id": v[0], "quaternion": list(v[1:5]), "angular_velocity": list(v[5:8]),
             "angular_acceleration": list(v[8:11])}
            for v in [struct.unpack_from(">i10f", p, k) for k in range(0, len(p), 44)]
        ]
    elif t == 23:
        size = 68 if len(p) % 68 == 0 else 44
        out["trackers"] = [
            {"id": struct.unpack_from(">i", p, k)[0],
             "quaternion": list(struct.unpack_from(">4f", p, k + 4))}
            for k in range(0, len(p), size)
        ]
        out["item_len"] = size
    elif t == 24:
        v = struct.unpack_from(">%df" % (len(p) // 4), p, 0)
        out["position"] = list(v[0:3])
        if len(v) == 9:
            out["velocity"], out["acceleration"] = list(v[3:6]), list(v[6:9])
    elif t == 25:
        out["time_code"], end = string_at(p, 0)
        assert end == len(p)
    elif t == 12:
        text, end = string_at(p, 0)
        assert end == len(p)
        out["meta"] = dict(l.split(":", 1) for l in text.splitlines() if ":" in l)
    elif t == 13:
        (n,) = struct.unpack_from(">i", p, 0)
        at, segs = 4, []
        for _ in range(n):
            name, at = string_at(p, at)
            segs.append({"name": name, "origin": list(struct.unpack_from(">3f", p, at))})
            at += 12
        (points,) = struct.unpack_from(">i", p, at)
        out["scale"] = segs
        out["points"] = points
    return out


def write_header(kind, sample, counter, items, time_ms, character, segs, props, fingers, payload):
    return HEADER.pack(b"MXTP", b"%02d" % kind, sample, counter, items, time_ms, character,
                       segs, props, fingers, 0, len(payload)) + payload


def f32(x):
    return struct.unpack(">f", struct.pack(">f", x))[0]


def reference_pose():
    """23 segments of known values (single precision, unit quaternions)."""
    segs = []
    for i in range(1, 24):
        pos = [f32(0.01 * i), f32(-0.02 * i), f32(0.9 + 0.001 * i)]
        a = 0.05 * i
        q = [math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]
        segs.append({"id": i, "position": pos, "quaternion": [f32(x) for x in q]})
    return segs


def pose_payload(segs):
    return b"".join(struct.pack(">i3f4f", s["id"], *s["position"], *s["quaternion"]) for s in segs)


def golden():
    return write_header(2, 1111, 0x80, 23, 41672, 0, 23, 0, 0, pose_payload(reference_pose()))


def reference():
    """The datagrams a Rust decoder must read, and the values in them."""
    segs = reference_pose()
    out, values = [], []
    out.append(golden())
    values.append({"type": 2, "sample": 1111, "time_ms": 41672, "character": 0, "segments": segs})
    # linear and angular kinematics, 23 segments
    lin = b"".join(struct.pack(">i9f", s["id"], *s["position"], 0.5, -0.25, 0.125, 0, 0, -9.81)
                   for s in segs)
    out.append(write_header(21, 1112, 0x80, 23, 41680, 0, 23, 0, 0, lin))
    values.append({"type": 21, "sample": 1112, "velocity": [0.5, -0.25, 0.125]})
    ang = b"".join(struct.pack(">i10f", s["id"], *s["quaternion"], 0.1, 0.2, 0.3, 0, 0, 0)
                   for s in segs)
    out.append(write_header(22, 1112, 0x80, 23, 41680, 0, 23, 0, 0, ang))
    values.append({"type": 22, "sample": 1112, "angular_velocity": [f32(0.1), f32(0.2), f32(0.3)]})
    # 17 trackers of 68 bytes, as MVN sends them
    ids = [1, 5, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 20, 21, 22]
    trk = b"".join(struct.pack(">i4f12f", i, 1, 0, 0, 0, *([0.0] * 12)) for i in ids)
    out.append(write_header(23, 1112, 0x80, 17, 41680, 0, 23, 0, 0, trk))
    values.append({"type": 23, "trackers": 17, "item_len": 68})
    com = struct.pack(">9f", 0.1, 0.2, 0.95, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    out.append(write_header(24, 1112, 0x80, 1, 41680, 0, 23, 0, 0, com))
    values.append({"type": 24, "position": [f32(0.1), f32(0.2), f32(0.95)]})
    tc = "00:00:41.680".encode("ascii")
    out.append(write_header(25, 1112, 0x80, 1, 41680, 0, 23, 0, 0, struct.pack(">i", 12) + tc))
    values.append({"type": 25, "time_code": "00:00:41.680"})
    meta = "name:Alice\nxmid:1a2b\ncolor:FF0000\n".encode()
    out.append(write_header(12, 1112, 0x80, 1, 41680, 0, 23, 0, 0, struct.pack(">i", len(meta)) + meta))
    values.append({"type": 12, "name": "Alice"})
    # the scale: the 23 body segments' T-pose origins, no points
    body = b"".join(struct.pack(">i", len(n)) + n.encode() + struct.pack(">3f", *o)
                    for n, o in [(BODY[k], (0.0, 0.01 * k, 0.1 * k)) for k in range(23)])
    out.append(write_header(13, 1112, 0x80, 23, 41680, 0, 23, 0, 0,
                            struct.pack(">i", 23) + body + struct.pack(">i", 0)))
    values.append({"type": 13, "segments": 23})
    # a pose split in three: 8, 8 and 7 segments, the last flagged
    pl = pose_payload(segs)
    for k, (a, b) in enumerate([(0, 8), (8, 16), (16, 23)]):
        counter = k | (0x80 if k == 2 else 0)
        out.append(write_header(2, 1113, counter, b - a, 41688, 0, 23, 0, 0, pl[32 * a:32 * b]))
    values.append({"type": 2, "sample": 1113, "split": 3, "segments": segs})
    # a sender before MVN 2018: counts and payload size zero
    old = bytearray(write_header(2, 1114, 0x80, 23, 41696, 0, 0, 0, 0, pl))
    old[17:24] = bytes(7)
    out.append(bytes(old))
    values.append({"type": 2, "sample": 1114, "old_sender": True, "segments": segs})
    return out, values


def write_datagrams(path, datagrams):
    with open(path, "wb") as f:
        for d in datagrams:
            f.write(struct.pack(">I", len(d)) + d)


def read_datagrams(path):
    data, at, out = open(path, "rb").read(), 0, []
    while at < len(data):
        (n,) = struct.unpack_from(">I", data, at)
        out.append(data[at + 4:at + 4 + n])
        at += 4 + n
    return out


def receive(port, count, out):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    s.bind(("127.0.0.1", port))
    s.settimeout(30.0)
    print("ready", flush=True)
    decoded = []
    for _ in range(count):
        data, _ = s.recvfrom(65535)
        decoded.append({"hex": data.hex(), "decoded": decode(data)})
    json.dump(decoded, open(out, "w"))


def hermes(inp, out):
    """pysio-hermes-mvn's own parser (MvnAnalyzeProducer's methods) on each datagram: its
    package imports a framework that its newest release on PyPI does not match, so the parser's
    module is loaded with those framework imports stubbed; the parsing is the package's own."""
    import importlib.util
    import types
    try:
        spec = importlib.util.find_spec("hermes.mvn")
    except Exception as e:  # noqa: BLE001
        spec = None
        why = repr(e)
    if spec is None:
        json.dump({"skip": "pysio-hermes-mvn is not installed"}, open(out, "w"))
        return
    import os
    root = os.path.dirname(spec.origin)
    stubs = {}
    for name in ["hermes.utils.time_utils", "hermes.utils.types", "hermes.utils.zmq_utils",
                 "hermes.base.nodes.producer", "hermes.base.stream"]:
        m = types.ModuleType(name)
        m.get_time = lambda: 0.0
        m.get_time_s_from_utc_time_no_date_str = lambda *a, **k: 0.0
        m.LoggingSpec = dict
        m.NewDataDict = dict
        m.Producer = object
        m.Stream = object
        m.__getattr__ = lambda attr: 0
        stubs[name] = m
    saved = {k: sys.modules.get(k) for k in stubs}
    sys.modules.update(stubs)
    try:
        def load(name, file):
            s = importlib.util.spec_from_file_location(name, os.path.join(root, file))
            m = importlib.util.module_from_spec(s)
            sys.modules[name] = m
            s.loader.exec_module(m)
            return m
        load("hermes.mvn.stream", "stream.py")
        producer = load("hermes.mvn.producer", "producer.py")
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v
    cls = producer.MvnAnalyzeProducer
    p = object.__new__(cls)
    setup = producer.MVN_SEGMENT_SETUP["full_body"]
    p._segment_id_mapping = dict(zip(setup.keys(), range(len(setup))))
    p._num_segments = len(setup)
    sensors = producer.MVN_SENSOR_SETUP["full_body"]
    p._sensor_id_mapping = dict(zip(sensors.keys(), range(len(sensors))))
    p._num_sensors = len(sensors)
    joints = producer.MVN_JOINT_SETUP["full_body"]
    p._joint_id_mapping = dict(zip(joints.keys(), range(len(joints))))
    p._num_joints = len(joints)
    p._num_fingers = None
    p._xsens_sample_index = None
    p._xsens_message_start_time_s = 0.0
    p._xsens_timestep_receive_time_s = 0.0
    p.topic = "mvn"
    got = []
    p._publish = lambda tag, process_time_s, data: got.append(data)
    results = []
    for d in read_datagrams(inp):
        got.clear()
        p._buffer = d
        p._process_buffer()
        entry = {"parsed": bool(got)}
        if got and "xsens_pose_quaternion" in got[0]:
            q = got[0]["xsens_pose_quaternion"]
            entry["position"] = q["position"][0].tolist()
            entry["quaternion"] = q["quaternion"][0].tolist()
            entry["counter"] = int(q["counter"][0][0])
        results.append(entry)
    json.dump({"results": results}, open(out, "w"))


def main():
    mode = sys.argv[1]
    if mode == "receive":
        receive(int(sys.argv[2]), int(sys.argv[3]), sys.argv[4])
    elif mode == "encode":
        datagrams, values = reference()
        write_datagrams(sys.argv[2], datagrams)
        json.dump(values, open(sys.argv[3], "w"))
    elif mode == "golden":
        open(sys.argv[2], "wb").write(golden())
    elif mode == "hermes":
        hermes(sys.argv[2], sys.argv[3])
    else:
        raise SystemExit("unknown mode " + mode)


if __name__ == "__main__":
    main()
