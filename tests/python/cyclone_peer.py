"""A ROS 2 peer built on Cyclone DDS (the rmw of many Jazzy installs), for the interop tests.

It declares the ROS 2 IDL types of the messages under test with their real DDS type names
(`pkg::msg::dds_::Type_`); Cyclone matches readers and writers on topic *and* type name, so a
wrong name on either side shows up as no data.

  cyclone_peer.py read FIXTURE.json --domain D [--timeout-s S]
      Reads /robopack/particles and /robopack/state_estimate and prints one JSON object with the
      decoded values (the PointCloud2 bytes unpacked by this script, independently of Rust).
  cyclone_peer.py write FIXTURE.json --domain D [--times N] [--rate HZ]
      Builds both messages from the fixture values and publishes them.
"""

import argparse
import json
import struct
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float32, int32, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class PointField(IdlStruct, typename="sensor_msgs::msg::dds_::PointField_"):
    name: str = ""
    offset: uint32 = 0
    datatype: uint8 = 0
    count: uint32 = 0


@dataclass
class PointCloud2(IdlStruct, typename="sensor_msgs::msg::dds_::PointCloud2_"):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    fields: sequence[PointField] = field(default_factory=list)
    is_bigendian: bool = False
    point_step: uint32 = 0
    row_step: uint32 = 0
    data: sequence[uint8] = field(default_factory=list)
    is_dense: bool = False


@dataclass
class StateEstimate(IdlStruct, typename="robopack_msgs::msg::dds_::StateEstimate_"):
    header: Header = field(default_factory=Header)
    step: uint32 = 0
    particles: PointCloud2 = field(default_factory=PointCloud2)
    num_objects: uint32 = 0
    physics_dim: uint32 = 0
    physics: sequence[float32] = field(default_factory=list)


FLOAT32, UINT32 = 7, 6


def reliable_qos():
    return Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(10))


def cloud_columns(cloud):
    """Unpacks x y z (float32) and object (uint32) from the raw PointCloud2 bytes."""
    if cloud.is_bigendian:
        raise ValueError("big-endian cloud")
    offsets = {f.name: (f.offset, f.datatype) for f in cloud.fields}
    data = bytes(cloud.data)
    out = []
    for i in range(cloud.width * cloud.height):
        base = i * cloud.point_step
        row = []
        for name, code in (("x", "<f"), ("y", "<f"), ("z", "<f"), ("object", "<I")):
            off, dt = offsets[name]
            if dt != (UINT32 if name == "object" else FLOAT32):
                raise ValueError(f"field {name} has datatype {dt}")
            row.append(struct.unpack_from(code, data, base + off)[0])
        out.append(row)
    return out


def build_cloud(fx):
    fields = [PointField(n, 4 * i, FLOAT32 if n != "object" else UINT32, 1) for i, n in enumerate(["x", "y", "z", "object"])]
    data = b"".join(struct.pack("<fffI", *p) for p in fx["points"])
    header = Header(Time(fx["stamp_sec"], fx["stamp_nanosec"]), fx["frame_id"])
    n = len(fx["points"])
    return PointCloud2(header, 1, n, fields, False, 16, 16 * n, list(data), True)


def header_json(h):
    return {"sec": h.stamp.sec, "nanosec": h.stamp.nanosec, "frame_id": h.frame_id}


def read(args):
    dp = DomainParticipant(args.domain)
    readers = {
        "particles": DataReader(dp, Topic(dp, "rt/robopack/particles", PointCloud2), qos=reliable_qos()),
        "estimate": DataReader(dp, Topic(dp, "rt/robopack/state_estimate", StateEstimate), qos=reliable_qos()),
    }
    got = {}
    deadline = time.monotonic() + args.timeout_s
    while len(got) < 2 and time.monotonic() < deadline:
        for key, reader in readers.items():
            if key in got:
                continue
            for sample in reader.take(1):
                if key == "particles":
                    got[key] = {"header": header_json(sample.header), "points": cloud_columns(sample)}
                else:
                    got[key] = {
                        "header": header_json(sample.header),
                        "step": sample.step,
                        "num_objects": sample.num_objects,
                        "physics_dim": sample.physics_dim,
                        "physics": list(sample.physics),
                        "points": cloud_columns(sample.particles),
                    }
        time.sleep(0.02)
    print(json.dumps(got))
    return 0 if len(got) == 2 else 3


def write(args, fx):
    dp = DomainParticipant(args.domain)
    w_cloud = DataWriter(dp, Topic(dp, "rt/robopack/particles", PointCloud2), qos=reliable_qos())
    w_est = DataWriter(dp, Topic(dp, "rt/robopack/state_estimate", StateEstimate), qos=reliable_qos())
    cloud = build_cloud(fx)
    est = StateEstimate(cloud.header, fx["step"], cloud, fx["num_objects"], fx["physics_dim"], fx["physics"])
    for _ in range(args.times):
        w_cloud.write(cloud)
        w_est.write(est)
        time.sleep(1.0 / args.rate)
    return 0


def main():
    p = argparse.ArgumentParser()
    p.add_argument("mode", choices=["read", "write"])
    p.add_argument("fixture")
    p.add_argument("--domain", type=int, required=True)
    p.add_argument("--timeout-s", type=float, default=30.0)
    p.add_argument("--times", type=int, default=100)
    p.add_argument("--rate", type=float, default=10.0)
    args = p.parse_args()
    with open(args.fixture) as f:
        fx = json.load(f)
    return read(args) if args.mode == "read" else write(args, fx)


if __name__ == "__main__":
    sys.exit(main())
