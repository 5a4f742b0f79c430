"""ROS 2 on the wire without a ROS installation: DDS through Eclipse Cyclone DDS (``cyclonedds`` on PyPI, one of
ROS 2's tier-1 middlewares), following ROS 2's conventions (REP 2011's topic and type mangling; rmw's QoS).

- Types: a ROS 2 message ``pkg/msg/Name`` is the DDS type ``pkg::msg::dds_::Name_``. :func:`dds_type` generates its
  Cyclone IDL class from rosbags' type store (ROS 2 Jazzy's definitions), one generator for every message, fields
  in order: base types to Cyclone's fixed-size types, strings to ``str``, arrays and sequences, nested messages
  recursively. Nothing is written by hand per message.
- Data: sarbot keeps rosbags' message objects (``io/rosmsg.py``); a message crosses DDS as its CDR bytes, which
  are the same for rosbags and Cyclone (tested for every type used), so :class:`Publisher` and
  :class:`Subscription` convert through them.
- Topics: ``/scan`` is the DDS topic ``rt/scan``; QoS profiles as rmw's: sensor data (best effort, keep last 5),
  the default (reliable, keep last 10), latched (reliable, transient local, keep last 1: /map, /tf_static).
- The network: ``ROS_DOMAIN_ID`` picks the domain; :func:`loopback_config` is a Cyclone configuration bound to
  127.0.0.1 with multicast off and only loopback peers, which every test uses (``CYCLONEDDS_URI``).

Cyclone is an optional dependency (the ``ros2`` extra); importing this module without it raises
:class:`DdsUnavailableError` on first use.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import types
from dataclasses import dataclass
from typing import Any

from sarbot.io.rosmsg import TYPESTORE


class DdsUnavailableError(RuntimeError):
    """cyclonedds is not installed: the message says how to install it."""


def _cyclone() -> Any:
    try:
        import cyclonedds.idl
        import cyclonedds.idl.types
    except ImportError as exc:
        raise DdsUnavailableError("ROS 2 over DDS needs the optional 'ros2' extra: pip install 'sarbot[ros2]'") from exc
    return cyclonedds


def dds_type_name(msgtype: str) -> str:
    """``sensor_msgs/msg/LaserScan`` -> ``sensor_msgs::msg::dds_::LaserScan_`` (ROS 2's type mangling)."""
    pkg, kind, name = msgtype.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def topic_name(ros_topic: str) -> str:
    """``/scan`` -> ``rt/scan`` (ROS 2's topic prefix for plain topics)."""
    return "rt/" + ros_topic.lstrip("/")


_BASE = {
    "bool": "bool",
    "byte": "uint8",
    "char": "uint8",
    "octet": "uint8",
    "int8": "int8",
    "uint8": "uint8",
    "int16": "int16",
    "uint16": "uint16",
    "int32": "int32",
    "uint32": "uint32",
    "int64": "int64",
    "uint64": "uint64",
    "float32": "float32",
    "float64": "float64",
}


def _field_type(node: tuple[Any, Any]) -> Any:
    """The Cyclone annotation for one rosbags field node (nodetype, details)."""
    cdds = _cyclone()
    t = cdds.idl.types
    kind, details = node
    kind = int(kind)
    if kind == 1:  # BASE: (name, string bound)
        name, bound = details
        if name == "string":
            return t.bounded_str[bound] if bound else str
        if name == "bool":
            return bool
        if name not in _BASE:
            raise TypeError(f"no DDS type for the ROS base type {name!r}")
        return getattr(t, _BASE[name])
    if kind == 2:  # NAME: a nested message
        return dds_type(details)
    if kind == 3:  # ARRAY: (element node, length)
        elem, length = details
        return t.array[_field_type(elem), length]
    if kind == 4:  # SEQUENCE: (element node, bound)
        elem, bound = details
        return t.sequence[_field_type(elem), bound] if bound else t.sequence[_field_type(elem)]
    raise TypeError(f"unknown rosbags node type {kind}")


@functools.cache
def dds_type(msgtype: str) -> Any:
    """The Cyclone IDL class of a ROS 2 message type, generated from rosbags' definition (cached)."""
    cdds = _cyclone()
    _, fields = TYPESTORE.fielddefs[msgtype]
    annotations = {name: _field_type(node) for name, node in fields}
    if (
        not annotations
    ):  # an empty message still has one octet on the wire (rosidl's structure_needs_at_least_one_member)
        annotations = {"structure_needs_at_least_one_member": cdds.idl.types.uint8}
    cls_name = dds_type_name(msgtype).split("::")[-1]

    def body(ns: dict[str, Any]) -> None:
        ns["__annotations__"] = annotations
        ns["__module__"] = __name__

    cls = types.new_class(cls_name, (cdds.idl.IdlStruct,), {"typename": dds_type_name(msgtype)}, body)
    return dataclasses.dataclass(cls)


def to_dds(msg: Any, msgtype: str) -> Any:
    """A rosbags message as its Cyclone object (through the CDR bytes, which both sides share)."""
    return dds_type(msgtype).deserialize(bytes(TYPESTORE.serialize_cdr(msg, msgtype)))


def from_dds(sample: Any, msgtype: str) -> Any:
    """A Cyclone object as the rosbags message."""
    return TYPESTORE.deserialize_cdr(sample.serialize(), msgtype)


@dataclass(frozen=True, slots=True)
class QosProfile:
    reliable: bool
    depth: int
    transient_local: bool = False


SENSOR_DATA = QosProfile(reliable=False, depth=5)  # rmw_qos_profile_sensor_data
DEFAULT = QosProfile(reliable=True, depth=10)  # rmw_qos_profile_default
LATCHED = QosProfile(reliable=True, depth=1, transient_local=True)  # /map, /tf_static


def _qos(profile: QosProfile) -> Any:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    reliable = Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100))
    policies = [
        reliable if profile.reliable else Policy.Reliability.BestEffort,
        Policy.History.KeepLast(profile.depth),
        Policy.Durability.TransientLocal if profile.transient_local else Policy.Durability.Volatile,
    ]
    return Qos(*policies)


def loopback_config() -> str:
    """A Cyclone configuration that talks to 127.0.0.1 only: loopback interface, no multicast, loopback peers."""
    return (
        '<CycloneDDS><Domain><General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
        "<AllowMulticast>false</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
        '<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>'
    )


def domain_id(explicit: int | None = None) -> int:
    """The ROS 2 domain: ``explicit``, else ``ROS_DOMAIN_ID``, else 0 (ROS 2's default)."""
    if explicit is not None:
        return explicit
    try:
        return int(os.environ.get("ROS_DOMAIN_ID", "0"))
    except ValueError:
        return 0


class Bus:
    """One DDS participant in a ROS 2 domain: typed publishers and subscriptions by ROS topic name."""

    def __init__(self, domain: int | None = None) -> None:
        _cyclone()
        from cyclonedds.domain import DomainParticipant

        self.domain = domain_id(domain)
        if not 0 <= self.domain <= 232:
            raise ValueError(f"ROS domain {self.domain}: ROS 2 domains are 0..232")
        self.participant = DomainParticipant(self.domain)

    def publisher(self, ros_topic: str, msgtype: str, qos: QosProfile = DEFAULT) -> Publisher:
        return Publisher(self, ros_topic, msgtype, qos)

    def subscription(self, ros_topic: str, msgtype: str, qos: QosProfile = DEFAULT) -> Subscription:
        return Subscription(self, ros_topic, msgtype, qos)


class Publisher:
    def __init__(self, bus: Bus, ros_topic: str, msgtype: str, qos: QosProfile) -> None:
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        self.msgtype = msgtype
        self.topic: Any = Topic(bus.participant, topic_name(ros_topic), dds_type(msgtype), qos=_qos(qos))
        self.writer = DataWriter(bus.participant, self.topic, qos=_qos(qos))

    def publish(self, msg: Any) -> None:
        self.writer.write(to_dds(msg, self.msgtype))

    def matched(self) -> int:
        """How many subscriptions this publisher has found."""
        return len(self.writer.get_matched_subscriptions())


class Subscription:
    def __init__(self, bus: Bus, ros_topic: str, msgtype: str, qos: QosProfile) -> None:
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.msgtype = msgtype
        self.ros_topic = ros_topic
        self.topic: Any = Topic(bus.participant, topic_name(ros_topic), dds_type(msgtype), qos=_qos(qos))
        self.reader = DataReader(bus.participant, self.topic, qos=_qos(qos))

    def take(self) -> list[Any]:
        """Every message received since the last call, oldest first, as rosbags messages."""
        # a writer that goes away leaves an invalid sample (its instance disposed): no data, skipped. Cyclone
        # hands a batch back newest first: put it in the order it was sent (the stamps' where there are some)
        msgs = [from_dds(s, self.msgtype) for s in reversed(self.reader.take(N=256)) if hasattr(s, "serialize")]
        if msgs and hasattr(msgs[0], "header"):
            msgs.sort(key=lambda m: (m.header.stamp.sec, m.header.stamp.nanosec))
        elif msgs and hasattr(msgs[0], "clock"):
            msgs.sort(key=lambda m: (m.clock.sec, m.clock.nanosec))
        return msgs

    def matched(self) -> int:
        """How many publishers this subscription has found."""
        return len(self.reader.get_matched_publications())
