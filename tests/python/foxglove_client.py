"""A Foxglove WebSocket client of our own (the `websockets` package, no Foxglove code): joins a
live twin's view, waits for the channels to be advertised, subscribes to some and decodes what
arrives with the advertised schemas (`mcap-ros2-support` for the contract's CDR,
`mcap-protobuf-support` for Foxglove's protobuf). Prints one JSON object.

Usage: python foxglove_client.py ws://HOST:PORT
"""
import asyncio
import base64
import json
import struct
import sys
import time

import websockets
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

WANTED = ["/scene", "/tf", "/twin/robot/state"]
NEEDED = 5  # messages of each wanted channel


def decoder(channel):
    data = channel["schema"]
    if channel.get("schemaEncoding") == "protobuf" or channel["encoding"] == "protobuf":
        data = base64.b64decode(data)
        factory, encoding = ProtobufDecoderFactory(), "protobuf"
    else:
        data = data.encode()
        factory, encoding = Ros2DecoderFactory(), channel["encoding"]
    schema = Schema(
        id=channel["id"],
        name=channel["schemaName"],
        encoding=channel.get("schemaEncoding") or ("protobuf" if encoding == "protobuf" else "ros2msg"),
        data=data,
    )
    return factory.decoder_for(encoding, schema)


async def main(url):
    deadline = time.time() + 30
    while True:
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None)
            break
        except OSError:
            if time.time() > deadline:
                raise
            await asyncio.sleep(0.2)
    channels, subs, counts, decoded = {}, {}, {}, {}
    async with ws:
        assert ws.subprotocol == "foxglove.sdk.v1", ws.subprotocol
        while time.time() < deadline:
            frame = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.time()))
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    for c in msg["channels"]:
                        channels[c["topic"]] = c
                    fresh = [t for t in WANTED if t in channels and t not in subs.values()]
                    if fresh:
                        base = len(subs) + 1
                        new = {base + k: t for k, t in enumerate(fresh)}
                        subs.update(new)
                        await ws.send(json.dumps({
                            "op": "subscribe",
                            "subscriptions": [
                                {"id": i, "channelId": channels[t]["id"]} for i, t in new.items()
                            ],
                        }))
                continue
            op = frame[0]
            if op != 0x01:  # message data
                continue
            sub_id, _ts = struct.unpack_from("<IQ", frame, 1)
            topic = subs[sub_id]
            payload = frame[13:]
            counts[topic] = counts.get(topic, 0) + 1
            m = decoder(channels[topic])(payload)
            if topic == "/scene":
                decoded["scene_entities"] = sorted(e.id for e in m.entities)
            elif topic == "/tf":
                decoded["tf_children"] = [t.child_frame_id for t in m.transforms]
            else:
                decoded["state_seq"] = m.seq
                decoded["state_names"] = list(m.name)
            if all(counts.get(t, 0) >= NEEDED for t in WANTED):
                break
    print(json.dumps({
        "advertised": sorted(channels),
        "schemas": {t: c["schemaName"] for t, c in channels.items()},
        "counts": counts,
        **decoded,
    }))


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1]))
