"""Reads a twin recording with the `mcap` and `mcap-ros2-support` packages only: every channel
with its schema, every message decoded by its ROS 2 definition (no code of the twin's).
Prints one JSON object: per channel the schema and the count decoded, and a few field values
for the Rust test to check against its own decoding.

Usage: python read_recording.py FILE.mcap
"""
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path):
    channels = {}
    last_state = None
    last_capsules = None
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for c in summary.channels.values():
            schema = summary.schemas[c.schema_id]
            assert schema.encoding == "ros2msg", schema.encoding
            assert c.message_encoding == "cdr", c.message_encoding
            channels[c.topic] = {"schema": schema.name, "decoded": 0}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            channels[channel.topic]["decoded"] += 1
            if schema.name == "twin_msgs/msg/RobotState":
                last_state = decoded
            elif schema.name == "twin_msgs/msg/BodyCapsules":
                last_capsules = decoded
    out = {
        "channels": channels,
        "last_state_seq": last_state.seq,
        "last_state_position": list(last_state.position),
        "last_capsules_count": len(last_capsules.capsules) if last_capsules else 0,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
