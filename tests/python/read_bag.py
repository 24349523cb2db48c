"""Decodes every message of a bag with two independent rosbag2 readers and prints JSON.

  read_bag.py BAG_DIR            every message, decoded, as JSON (for small bags)
  read_bag.py --summary BAG_DIR  per topic: messages decoded by each reader, and how many of
                                 them `rosbags` serialises back to the exact stored bytes

Output: {"rosbags": {topic: [message, ...]}, "mcap_ros2": {topic: [message, ...]},
         "types": {topic: type}} where each message is a plain JSON value (dicts, lists, numbers,
strings; byte arrays as lists of ints). `rosbags` reads the bag directory (metadata.yaml and the
MCAP schemas); `mcap-ros2-support` decodes the MCAP file from its ros2msg schemas.
"""

import json
import sys
from pathlib import Path


def plain(value):
    """Turns reader-specific message objects into JSON values."""
    if hasattr(value, "tolist"):  # numpy arrays
        return value.tolist()
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if hasattr(value, "__dataclass_fields__"):
        names = [n for n in value.__dataclass_fields__ if not n.startswith("__")]
    elif hasattr(value, "__slots__"):
        names = [n for n in value.__slots__ if not n.startswith("_")]
    else:
        names = [n for n in vars(value) if not n.startswith("_")]
    # rosbags lists a message's constants (TASK_BOX_PUSHING, ...) with its fields; they are not data.
    return {n: plain(getattr(value, n)) for n in names if not n.isupper()}


def read_rosbags(bag):
    from rosbags.highlevel import AnyReader

    out = {}
    with AnyReader([bag]) as reader:
        for conn, _ts, raw in reader.messages():
            out.setdefault(conn.topic, []).append(plain(reader.deserialize(raw, conn.msgtype)))
    return out


def read_mcap_ros2(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, types = {}, {}
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, channel, _message, decoded in reader.iter_decoded_messages():
                out.setdefault(channel.topic, []).append(plain(decoded))
                types[channel.topic] = schema.name
    return out, types


def summary(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    out = {}
    with AnyReader([bag]) as reader:
        for conn, _ts, raw in reader.messages():
            t = out.setdefault(conn.topic, {"type": conn.msgtype, "rosbags": 0, "rosbags_exact": 0, "mcap_ros2": 0})
            msg = reader.deserialize(raw, conn.msgtype)
            t["rosbags"] += 1
            if bytes(reader.typestore.serialize_cdr(msg, conn.msgtype)) == bytes(raw):
                t["rosbags_exact"] += 1
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as f:
            for _schema, channel, _message, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                out[channel.topic]["mcap_ros2"] += 1
    print(json.dumps(out))


def main():
    if sys.argv[1] == "--summary":
        summary(Path(sys.argv[2]))
        return
    bag = Path(sys.argv[1])
    mcap_msgs, types = read_mcap_ros2(bag)
    print(json.dumps({"rosbags": read_rosbags(bag), "mcap_ros2": mcap_msgs, "types": types}))


if __name__ == "__main__":
    main()
