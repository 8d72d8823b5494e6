"""Which Zenoh link the stations use, by measurement: TLS (TCP), QUIC streams, QUIC datagrams.

    .venv/bin/python bench/net_transport.py [--json out.json]

Two Zenoh sessions with mutual TLS (the stations' own keys) on loopback; 500 samples of 208 bytes at 200
per second from one to the other, best effort, congestion control DROP. For each link: the one-way latency
(p50/p99, one process, one clock); how many of 300 samples arrive through the loss proxy at 30 % loss
(loss applied after the handshake) and how late; and whether a session without a certificate, or with
one from another CA, receives anything.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from telearm.net.fault_proxy import FaultProxy, Faults
from telearm.net.keys import make_keys, station_files
from telearm.net.rig import free_udp_port, wait_until

LINKS = {
    "tls (TCP)": ("tls", ""),
    "quic streams": ("quic", ""),
    "quic datagrams (mixed_rel=1)": ("quic", "?mixed_rel=1"),
}


def _config(
    keys: Path, role: str, proto: str, opts: str, listen: int = 0, connect: int = 0, cert: bool = True
) -> Any:
    f = station_files(keys, role)
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("listen/endpoints", json.dumps([f"{proto}/127.0.0.1:{listen}{opts}"] if listen else []))
    c.insert_json5("connect/endpoints", json.dumps([f"{proto}/127.0.0.1:{connect}{opts}"] if connect else []))
    tls: dict[str, Any] = {"root_ca_certificate": str(f.ca), "enable_mtls": cert, "verify_name_on_connect": True}
    if cert:
        tls |= {
            "listen_private_key": str(f.private_key), "listen_certificate": str(f.certificate),
            "connect_private_key": str(f.private_key), "connect_certificate": str(f.certificate),
        }  # fmt: skip
    c.insert_json5("transport/link/tls", json.dumps(tls))
    return c


def _publisher(session: Any) -> Any:
    return session.declare_publisher(
        "bench/x", congestion_control=zenoh.CongestionControl.DROP, reliability=zenoh.Reliability.BEST_EFFORT,
        express=True,
    )  # fmt: skip


def latency(keys: Path, proto: str, opts: str) -> dict[str, float]:
    port = free_udp_port()
    got: list[int] = []
    rx = zenoh.open(_config(keys, "robot", proto, opts, listen=port))
    tx = zenoh.open(_config(keys, "operator", proto, opts, connect=port))
    try:
        rx.declare_subscriber(
            "bench/x", lambda s: got.append(time.perf_counter_ns() - int(s.payload.to_bytes()[:20]))
        )
        pub = _publisher(tx)
        wait_until(lambda: bool(list(tx.info.peers_zid())), 10)
        time.sleep(0.5)
        for _ in range(500):
            pub.put(f"{time.perf_counter_ns():020d}".encode() + b"x" * 188)
            time.sleep(0.005)
        time.sleep(0.3)
    finally:
        tx.close()
        rx.close()
    ms = np.array(got) / 1e6
    return {"received": len(got), "p50_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99))}


def through_loss(keys: Path, proto: str, opts: str, loss: float) -> dict[str, float]:
    if proto != "quic":
        return {}  # the UDP proxy cannot carry TCP
    port = free_udp_port()
    got: list[int] = []
    rx = zenoh.open(_config(keys, "robot", proto, opts, listen=port))
    with FaultProxy(port, seed=5) as proxy:
        tx = zenoh.open(_config(keys, "operator", proto, opts, connect=proxy.port))
        try:
            rx.declare_subscriber(
                "bench/x", lambda s: got.append(time.perf_counter_ns() - int(s.payload.to_bytes()[:20]))
            )
            pub = _publisher(tx)
            wait_until(lambda: bool(list(tx.info.peers_zid())), 10)
            time.sleep(0.3)
            proxy.set_faults(Faults(loss=loss))
            for _ in range(300):
                pub.put(f"{time.perf_counter_ns():020d}".encode() + b"y" * 188)
                time.sleep(0.01)
            time.sleep(1.0)
        finally:
            tx.close()
            rx.close()
    ms = np.array(got) / 1e6
    return {"received": len(got), "p50_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99))}


def intruder(keys: Path, other: Path, proto: str, opts: str, kind: str) -> int:
    port = free_udp_port()
    got: list[int] = []
    rx = zenoh.open(_config(keys, "robot", proto, opts, listen=port))
    cfg = _config(
        other if kind == "other CA" else keys, "operator", proto, opts, connect=port, cert=kind != "no cert"
    )
    if kind == "other CA":
        cfg.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(keys / "ca.pem")))
    tx = zenoh.open(cfg)
    try:
        rx.declare_subscriber("bench/x", lambda s: got.append(1))
        time.sleep(1.0)
        for _ in range(50):
            tx.put("bench/x", b"z")
            time.sleep(0.01)
        time.sleep(0.3)
    finally:
        tx.close()
        rx.close()
    return len(got)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="telearm-bench-transport-"))
    make_keys(tmp / "keys")
    make_keys(tmp / "other")
    rows = {}
    for name, (proto, opts) in LINKS.items():
        lat = latency(tmp / "keys", proto, opts)
        rows[name] = lat | {
            "at_30pct_loss": through_loss(tmp / "keys", proto, opts, 0.3),
            "no_cert_received": intruder(tmp / "keys", tmp / "other", proto, opts, "no cert"),
            "other_ca_received": intruder(tmp / "keys", tmp / "other", proto, opts, "other CA"),
        }
    print(
        "| link | received | one-way p50 / p99 (ms) | at 30 % loss: received of 300, p50 / p99 (ms) | "
        "no cert / other CA: received |"
    )
    print("|---|---:|---:|---:|---:|")
    for name, r in rows.items():
        lo = r["at_30pct_loss"]
        lossy = (
            f"{lo['received']}, {lo['p50_ms']:.1f} / {lo['p99_ms']:.1f}"
            if lo
            else "- (TCP: not through the UDP proxy)"
        )
        print(
            f"| {name} | {r['received']}/500 | {r['p50_ms']:.2f} / {r['p99_ms']:.2f} | {lossy} | "
            f"{r['no_cert_received']} / {r['other_ca_received']} |"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
