"""A hostile sender for the security tests, run as its own process: ``attacker.py MODE KEYS PORT OUT [SPY]``.

MODE ``nocert``: TLS that trusts the robot's CA but presents no certificate, then publishes well-formed
arm frames to the robot at PORT; ``capture``: a peer with valid credentials that listens on SPY (the
operator connects to it too) and records every arm frame it gets into OUT, until killed; ``replay``: with
valid credentials, publishes the frames in OUT to the robot again, in order, then reversed; ``extreme``:
with valid credentials, learns the robot's boot id from its state and sends 90 frames of absurd angles
(+-1e6 degrees, null), as a compromised operator could.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import zenoh

from telearm.net.messages import ArmFrame, encode_arm, new_id
from telearm.net.transport import NetConfig, arm_key, best_effort_publisher, endpoint, zenoh_config

CHANNELS = tuple(f"{arm}.{a}" for arm in ("right", "left") for a in ("alpha", "beta", "gamma", "delta"))


def main() -> None:
    mode, keys, port, out = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3]), Path(sys.argv[4])
    listen = (f"127.0.0.1:{sys.argv[5]}",) if len(sys.argv) > 5 else ()
    cfg = zenoh_config(NetConfig("operator", keys, listen=listen, connect=(f"127.0.0.1:{port}",)))
    if mode == "nocert":
        for k in ("listen_private_key", "listen_certificate", "connect_private_key", "connect_certificate"):
            cfg.insert_json5(f"transport/link/tls/{k}", "null")
        cfg.insert_json5("transport/link/tls/enable_mtls", "false")
        cfg.insert_json5("connect/endpoints", json.dumps([endpoint(f"127.0.0.1:{port}")]))
    session = zenoh.open(cfg)
    key = arm_key("robot")
    if mode == "capture":
        with out.open("a") as fh:
            session.declare_subscriber(key, lambda s: (fh.write(s.payload.to_bytes().hex() + "\n"), fh.flush()))
            print("capturing", flush=True)
            while True:
                time.sleep(0.1)
    pub = best_effort_publisher(session, key)
    time.sleep(1.0)
    if mode == "nocert":
        # It cannot hear the robot's boot id, so it tries every way a frame could be addressed.
        sid = new_id()
        for seq in range(60):
            values = np.full(len(CHANNELS), 10.0 + seq)
            for robot in ("", new_id()):
                frame = ArmFrame(
                    sid, robot, seq, time.time_ns(), seq / 30, CHANNELS, values, np.ones(len(CHANNELS))
                )
                pub.put(encode_arm(frame))
            time.sleep(1 / 30)
        print(f"sent 120 frames, peers {len(list(session.info.peers_zid()))}", flush=True)
    elif mode == "extreme":
        boot: list[str] = []
        session.declare_subscriber(
            "telearm/robot/state", lambda s: boot.append(json.loads(s.payload.to_bytes())["robot"])
        )
        deadline = time.monotonic() + 10
        while not boot and time.monotonic() < deadline:
            time.sleep(0.05)
        sid = new_id()
        for seq in range(90):
            v = [1e6, -1e6, None, 1e6 if seq % 2 else -1e6][seq % 4]
            values = np.full(len(CHANNELS), np.nan if v is None else v)
            values[::3] = -values[::3]
            frame = ArmFrame(
                sid, boot[-1], seq, time.time_ns(), seq / 30, CHANNELS, values, np.ones(len(CHANNELS)),
                time.monotonic_ns(),
            )  # fmt: skip
            pub.put(encode_arm(frame))
            time.sleep(1 / 30)
        print(f"sent 90 extreme frames to {boot[-1][:8]}", flush=True)
    elif mode == "replay":
        # Reliable and blocking, as an attacker may choose: every replayed frame reaches the robot (best effort
        # loses some on a loaded machine), so the test can count each one refused.
        pub.undeclare()
        pub = session.declare_publisher(
            key, congestion_control=zenoh.CongestionControl.BLOCK, reliability=zenoh.Reliability.RELIABLE
        )
        frames = [bytes.fromhex(line) for line in out.read_text().split()]
        for data in [*frames, *reversed(frames)]:
            pub.put(data)
            time.sleep(0.005)
        print(f"replayed {2 * len(frames)} frames, peers {len(list(session.info.peers_zid()))}", flush=True)
    time.sleep(0.5)
    session.close()


if __name__ == "__main__":
    main()
