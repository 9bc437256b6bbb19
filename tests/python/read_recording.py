"""Reads a twin recording with the `mcap`, `mcap-ros2-support` and `mcap-protobuf-support`
packages only: every channel with its schema, every message decoded by its ROS 2 definition
or, on Foxglove's own channels, by the published protobuf schema (no code of the twin's).
Prints one JSON object: per channel the schema and the count decoded, and a few field values
for the Rust test to check against its own decoding.

Usage: python read_recording.py FILE.mcap
"""
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory


def main(path):
    channels = {}
    last_state = None
    last_capsules = None
    last_scene = None
    last_tf = None
    urdf = None
    with open(path, "rb") as f:
        reader = make_reader(
            f, decoder_factories=[Ros2DecoderFactory(), ProtobufDecoderFactory()]
        )
        summary = reader.get_summary()
        for c in summary.channels.values():
            schema = summary.schemas[c.schema_id]
            assert (schema.encoding, c.message_encoding) in (
                ("ros2msg", "cdr"),
                ("protobuf", "protobuf"),
            ), (schema.encoding, c.message_encoding)
            channels[c.topic] = {"schema": schema.name, "decoded": 0}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            channels[channel.topic]["decoded"] += 1
            if schema.name == "twin_msgs/msg/RobotState":
                last_state = decoded
            elif schema.name == "twin_msgs/msg/BodyCapsules":
                last_capsules = decoded
            elif schema.name == "foxglove.SceneUpdate":
                last_scene = decoded
            elif schema.name == "foxglove.FrameTransforms":
                last_tf = decoded
            elif channel.topic == "/robot_description":
                urdf = decoded.data
    out = {
        "channels": channels,
        "last_state_seq": last_state.seq,
        "last_state_position": list(last_state.position),
        "last_capsules_count": len(last_capsules.capsules) if last_capsules else 0,
        "scene_entities": sorted(e.id for e in last_scene.entities) if last_scene else [],
        "arm_cylinders": next(
            (len(e.cylinders) for e in last_scene.entities if e.id == "arm"), 0
        )
        if last_scene
        else 0,
        "tf_children": [t.child_frame_id for t in last_tf.transforms] if last_tf else [],
        "urdf_links": urdf.count("<link ") if urdf else 0,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
