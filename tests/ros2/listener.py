"""A ROS 2 subscriber without ROS, run as its own process: Zenoh on the loopback interface, every sample under
``<domain>/**`` decoded as CDR by mcap-ros2-support (not the library that wrote it), every liveliness token
under ``@ros2_lv/<domain>/**``. Prints one JSON line per event; ``ready`` once it listens. Ends after MESSAGES
samples, when the publisher's token goes away, or after TIMEOUT_S.

usage: python listener.py PORT DOMAIN SCHEMA_TEXT_FILE MESSAGES TIMEOUT_S
"""

from __future__ import annotations

import json
import sys
import threading
import time

import zenoh
import zenoh.ext
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory


def main() -> int:
    port, domain, schema_file, want, timeout = sys.argv[1:6]
    with open(schema_file, "rb") as fh:
        schema = Schema(id=1, name="sensor_msgs/msg/JointState", encoding="ros2msg", data=fh.read())
    decoder = DecoderFactory().decoder_for("cdr", schema)
    assert decoder is not None
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    c.insert_json5("scouting/multicast/enabled", "false")
    lock = threading.Lock()
    got = [0]

    def emit(event: dict[str, object]) -> None:
        with lock:
            print(json.dumps(event), flush=True)

    def on_sample(s: zenoh.Sample) -> None:
        msg = decoder(s.payload.to_bytes())
        seq, ts, gid = zenoh.ext.z_deserialize(tuple[zenoh.ext.Int64, zenoh.ext.Int64, bytes], s.attachment)
        emit({"key": str(s.key_expr), "name": list(msg.name), "position": list(msg.position),
              "stamp": msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, "velocity": list(msg.velocity),
              "seq": seq, "source_timestamp": ts, "gid": gid.hex()})
        got[0] += 1

    gone = threading.Event()

    def on_token(s: zenoh.Sample) -> None:
        emit({"token": str(s.key_expr), "kind": str(s.kind)})
        if s.kind == zenoh.SampleKind.DELETE and "/MP/" in str(s.key_expr):
            gone.set()  # the publisher closed: everything it sent has arrived (one session, in order)

    with zenoh.open(c) as session:
        session.declare_subscriber(f"{domain}/**", on_sample)
        session.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", on_token, history=True)
        emit({"ready": True})
        end = time.monotonic() + float(timeout)
        while got[0] < int(want) and not gone.is_set() and time.monotonic() < end:
            time.sleep(0.05)
        gone.wait(timeout=2.0)  # the tokens' undeclarations, when the publisher closes
    emit({"done": got[0]})
    return 0


if __name__ == "__main__":
    sys.exit(main())
