"""A live ``/joint_states`` for ROS 2 without ROS installed: the topic on Zenoh as ``rmw_zenoh`` maps it.

ROS 2 systems that run ``rmw_zenoh_cpp`` (the Zenoh RMW, in ROS 2 since Jazzy) carry every topic on a Zenoh
key expression and find each other through liveliness tokens; publishing the same keys with the same bytes is
all a ROS 2 node needs to see telearm's joints (rmw_zenoh's docs/design.md and its liveliness_utils and
attachment_helpers sources):

* data: ``<domain>/<topic without its leading slash>/<DDS type name>/<type hash>``, e.g.
  ``0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13e...``; the payload is the message as CDR
  (its 4-byte encapsulation header first), written by ``rosbags`` (never by hand), and the attachment is the
  sequence number, the source timestamp (ns) and the 16-byte publisher id, in Zenoh's own serialization
  (``zenoh.ext``): int64, int64, then the id as a length-prefixed byte sequence;
* discovery: a node token ``@ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>`` and
  a publisher token that adds ``MP`` with the entity id, the mangled topic (``/`` -> ``%``), type, hash and
  the QoS (``::,:,:,:,,``: the ROS 2 defaults, reliable, volatile, keep last 10), so ``ros2 topic list``
  and ``ros2 node list`` show them.

The type hash is rosbags' RIHS01 of the message definition. The publisher id is a hash of the publisher's
token (rmw_zenoh takes XXH3-128 of it; a subscriber only compares ids, it never recomputes them). The session
joins the user's Zenoh router (``rmw_zenohd``, ``tcp/127.0.0.1:7447`` by default) as a peer and listens on the
loopback interface only.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Sequence
from types import TracebackType
from typing import Any

from telearm.errors import ExtraMissingError, TelearmError
from telearm.sources.ros2_messages import JOINT_STATE, encode_joint_state, type_hash

INSTALL_HINT = "--ros2-out needs the ros2-zenoh extra: .venv/bin/pip install -e '.[ros2-zenoh]'"
#: Where ``rmw_zenohd`` (the router every rmw_zenoh system runs) listens by default.
DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
TOPIC = "/joint_states"
ADMIN_SPACE = "@ros2_lv"
#: The QoS part of a liveliness token when every policy is ROS 2's default.
DEFAULT_QOS = "::,:,:,:,,"


class Ros2OutError(TelearmError, ConnectionError):
    """The ROS 2 output cannot be set up (its endpoint, its session)."""


def dds_type_name(ros_type: str) -> str:
    """``sensor_msgs/msg/JointState`` -> ``sensor_msgs::msg::dds_::JointState_`` (the DDS name rmw uses)."""
    package, kind, name = ros_type.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    """A ROS name as one chunk of a key expression: every ``/`` becomes ``%``."""
    return name.replace("/", "%")


def topic_key(domain: int, topic: str, ros_type: str, hash_: str) -> str:
    return f"{domain}/{topic.strip('/')}/{dds_type_name(ros_type)}/{hash_}"


def liveliness_tokens(
    domain: int, zid: str, node: str, topic: str, ros_type: str, hash_: str, namespace: str = "/"
) -> tuple[str, str]:
    """The node's and the publisher's liveliness key expressions (node id 0, publisher id 1)."""
    head = f"{ADMIN_SPACE}/{domain}/{zid}/0"
    node_part = f"{mangle('/')}/{mangle(namespace)}/{mangle(node)}"  # enclave "/", namespace, node name
    node_token = f"{head}/0/NN/{node_part}"
    pub_token = (
        f"{head}/1/MP/{node_part}/{mangle(topic)}/{mangle(dds_type_name(ros_type))}/{mangle(hash_)}/{DEFAULT_QOS}"
    )
    return node_token, pub_token


def _nanoseconds(t: float) -> int:
    """Seconds to whole nanoseconds as the header stamp splits them (a float's product with 1e9 is off by
    hundreds of ns at today's epoch)."""
    sec = math.floor(t)
    return sec * 1_000_000_000 + min(round((t - sec) * 1e9), 999_999_999)


def _zenoh() -> Any:
    try:
        import zenoh
        import zenoh.ext
    except ImportError as e:
        raise ExtraMissingError(f"{INSTALL_HINT} ({e})") from None
    return zenoh


class JointStatePublisher:
    """``sensor_msgs/msg/JointState`` on ``/joint_states`` for an rmw_zenoh ROS 2 system (module docstring)."""

    def __init__(
        self,
        connect: str = DEFAULT_ROUTER,
        domain: int = 0,
        node: str = "telearm",
        topic: str = TOPIC,
        wait_s: float = 2.0,
    ) -> None:
        zenoh = _zenoh()
        if not 0 <= domain <= 232:
            raise Ros2OutError(f"ROS domain id must be 0..232, got {domain}")
        if not topic.startswith("/") or "//" in topic or topic.endswith("/"):
            raise Ros2OutError(f"topic must be an absolute ROS name like /joint_states, got {topic!r}")
        self.hash = type_hash(JOINT_STATE)
        self.key = topic_key(domain, topic, JOINT_STATE, self.hash)
        c = zenoh.Config()
        c.insert_json5("mode", json.dumps("peer"))
        c.insert_json5("connect/endpoints", json.dumps([connect]))
        c.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
        c.insert_json5("scouting/multicast/enabled", "false")
        try:
            self.session = zenoh.open(c)
        except zenoh.ZError as e:
            raise Ros2OutError(f"--ros2-out {connect}: cannot open the Zenoh session: {e}") from None
        zid = str(self.session.info.zid())
        self.node_token, self.pub_token = liveliness_tokens(domain, zid, node, topic, JOINT_STATE, self.hash)
        self.gid = hashlib.blake2b(self.pub_token.encode(), digest_size=16).digest()
        self._tokens = [self.session.liveliness().declare_token(k) for k in (self.node_token, self.pub_token)]
        self.publisher = self.session.declare_publisher(self.key, reliability=zenoh.Reliability.RELIABLE)
        self.sequence = 0
        self.failed = 0  #: messages Zenoh refused to send
        self.matched = self._wait_for_subscriber(wait_s)

    def _wait_for_subscriber(self, wait_s: float) -> bool:
        """Wait up to ``wait_s`` for a subscriber to match, so the first joints are not sent into the void."""
        deadline = time.monotonic() + wait_s
        while True:
            if self.publisher.matching_status.matching:
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)

    def publish(self, names: Sequence[str], radians: Sequence[float], stamp: float | None = None) -> None:
        """One JointState, stamped ``stamp`` (seconds since the epoch; default: now, the ROS clock's)."""
        zenoh = _zenoh()
        now = time.time() if stamp is None else stamp
        payload = encode_joint_state(now, names, radians)
        self.sequence += 1
        attachment = zenoh.ext.z_serialize(
            (zenoh.ext.Int64(self.sequence), zenoh.ext.Int64(_nanoseconds(now)), self.gid)
        )
        try:
            self.publisher.put(payload, attachment=attachment)
        except zenoh.ZError:
            self.failed += 1  # the robot's loop goes on: ROS 2 only watches it

    def close(self) -> None:
        self.publisher.undeclare()
        for t in self._tokens:
            t.undeclare()
        self.session.close()

    def __enter__(self) -> JointStatePublisher:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


__all__ = [
    "DEFAULT_ROUTER", "INSTALL_HINT", "TOPIC", "JointStatePublisher", "Ros2OutError", "dds_type_name",
    "liveliness_tokens", "mangle", "topic_key",
]  # fmt: skip
