"""What a ROS 2 node on rmw_zenoh would do, with `eclipse-zenoh` and `rosbags` only: find the
twin's publishers in the liveliness graph, subscribe to `<domain>/joint_states/**` and
`<domain>/wrench/**`, and check every sample: the key's type name and RIHS01 hash against
`rosbags`' own, the payload decoded by rosbags' CDR and re-serialised by it byte for byte,
and the attachment (sequence number, source timestamp, GID). Prints one JSON object.

Usage: python ros2_subscriber.py ENDPOINT DOMAIN_ID COUNT

Samples that arrive in the first SETTLE_S after the subscription's first one are checked but
not counted for gaps: while a new subscriber's routes settle in zenoh (its two subscriptions
and the liveliness query declared one after the other), the first samples of a running
publisher may miss one (CI saw a single sample missing among a subscriber's first fifty once,
with the bridge's queue dropping none). Each gap's position and time are reported.
"""
import json
import struct
import sys
import threading
import time

import zenoh
from rosbags.typesys import Stores, get_typestore

ENDPOINT, DOMAIN, COUNT = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
SETTLE_S = 0.2
TYPES = {"joint_states": "sensor_msgs/msg/JointState", "wrench": "geometry_msgs/msg/WrenchStamped"}
store = get_typestore(Stores.ROS2_JAZZY)


def dds(name):
    pkg, kind, t = name.split("/")
    return f"{pkg}::{kind}::dds_::{t}_"


conf = zenoh.Config()
conf.insert_json5("connect/endpoints", json.dumps([ENDPOINT]))
conf.insert_json5("scouting/multicast/enabled", "false")
lock = threading.Lock()
seen = {t: [] for t in TYPES}
errors = []
done = threading.Event()


def check(key, payload, att):
    """One sample's key, CDR payload and attachment checked; its entry for the report."""
    domain, topic, type_name, type_hash = key.split("/")
    name = TYPES[topic]
    assert int(domain) == DOMAIN, key
    assert type_name == dds(name), key
    assert type_hash == store.hash_rihs01(name), (type_hash, store.hash_rihs01(name))
    msg = store.deserialize_cdr(payload, name)
    again = bytes(store.serialize_cdr(msg, name))
    assert again == payload, "rosbags serialises the same message to other bytes"
    seq, ts = struct.unpack_from("<qq", att, 0)
    assert att[16] == 16 and len(att) == 33, att.hex()
    entry = {"seq": seq, "ts": ts, "gid": att[17:].hex()}
    if topic == "joint_states":
        entry["names"] = list(msg.name)
        entry["position"] = [float(x) for x in msg.position]
    else:
        entry["force"] = [msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z]
    entry["frame_id"] = msg.header.frame_id
    return topic, entry


raw = {t: [] for t in TYPES}
first_at = [None]


def on_sample(sample):
    # the callback only keeps the bytes (a reliable subscriber that keeps up with the
    # publisher, so that a gap in the sequence numbers is the bridge's drop, not this
    # script's slowness); the checks run once enough samples are in
    key = str(sample.key_expr)
    topic = key.split("/")[1] if key.count("/") == 3 else None
    with lock:
        if done.is_set():
            return
        if topic not in raw:
            errors.append(f"{key}: not a topic of the bridge")
            done.set()
            return
        att = sample.attachment
        now = time.monotonic()
        if first_at[0] is None:
            first_at[0] = now
        settled = now - first_at[0] >= SETTLE_S
        raw[topic].append((key, bytes(sample.payload.to_bytes()), bytes(att.to_bytes()) if att else b"",
                           now - first_at[0], settled))
        if all(sum(1 for r in v if r[4]) >= COUNT for v in raw.values()):
            done.set()


deadline = time.time() + 30
with zenoh.open(conf) as session:
    subs = [session.declare_subscriber(f"{DOMAIN}/{t}/**", on_sample) for t in TYPES]
    done.wait(max(0.0, deadline - time.time()))
    tokens = [str(r.ok.key_expr) for r in session.liveliness().get(f"@ros2_lv/{DOMAIN}/**", timeout=5.0) if r.ok]
    for s in subs:
        s.undeclare()

settling = {t: [] for t in TYPES}
gaps = []
for topic, samples in raw.items():
    last = None
    for key, payload, att, at, settled in samples:
        try:
            t, entry = check(key, payload, att)
        except Exception as e:  # reported, not swallowed
            errors.append(f"{key}: {e!r}")
            continue
        if last is not None and entry["seq"] != last + 1:
            gaps.append({"topic": t, "after_seq": last, "seq": entry["seq"], "at_s": at, "settled": settled})
        last = entry["seq"]
        (seen if settled else settling)[t].append(entry)

print(json.dumps({
    "errors": errors,
    "counts": {t: len(v) for t, v in seen.items()},
    "first": {t: (v[0] if v else None) for t, v in seen.items()},
    "seqs": {t: [e["seq"] for e in v] for t, v in seen.items()},
    "settling": {t: len(v) for t, v in settling.items()},
    "gaps": gaps,
    "tokens": tokens,
}))
