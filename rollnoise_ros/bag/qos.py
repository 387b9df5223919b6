"""QoS profiles of bag topics: rclpy profiles to rosbag2 v9 dicts, and their YAML.

The (de)serialisation is rosbags' (``parse_qos``: v9 lists and the YAML strings of v4-8,
integer or string enums; ``dump_qos_v9``); profiles are handled here as rosbag2 v9 dicts,
which is what metadata.yaml lists and what the MCAP channel metadata
``offered_qos_profiles`` holds as YAML text.
"""

from __future__ import annotations

import yaml

from rollnoise_ros.bag.errors import BagMetadataError

__all__ = ["qos_to_dict", "dump_qos_profiles", "parse_qos_profiles", "qos_dicts"]

_INF_SEC, _INF_NSEC = 9223372036, 854775807  # RMW_DURATION_INFINITE as rosbag2 writes it


def _qos_time(d):
    """rosbags QosTime of an rclpy Duration (or int ns); infinite as rosbag2 writes it."""
    from rosbags.interfaces import QosTime

    ns = d if isinstance(d, int) else int(d.nanoseconds)
    if ns >= 2**63 - 1 or ns < 0:
        return QosTime(_INF_SEC, _INF_NSEC)
    return QosTime(*divmod(ns, 10**9))


def _enum(cls, value: int):
    try:
        return cls(int(value))
    except ValueError:
        return cls.UNKNOWN


def qos_to_dict(profile) -> dict:
    """rosbag2 v9 dict of an rclpy QoSProfile (string enums, {sec,nsec} durations).

    rclpy's enum values are rmw's, which rosbags' Qos enums mirror."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
    from rosbags.rosbag2.metadata import dump_qos_v9

    q = Qos(
        _enum(QosHistory, profile.history),
        int(profile.depth),
        _enum(QosReliability, profile.reliability),
        _enum(QosDurability, profile.durability),
        _qos_time(profile.deadline),
        _qos_time(profile.lifespan),
        _enum(QosLiveliness, profile.liveliness),
        _qos_time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )
    return dump_qos_v9([q])[0]


def dump_qos_profiles(profiles: list[dict]) -> str:
    """The YAML text rosbag2 stores in the MCAP channel metadata ``offered_qos_profiles``."""
    if not profiles:
        return "[]"
    return yaml.safe_dump(list(profiles), sort_keys=False, default_flow_style=False).strip()


_QOS_DEFAULTS = {
    "history": "unknown",
    "depth": 0,
    "reliability": "unknown",
    "durability": "unknown",
    "deadline": {"sec": 0, "nsec": 0},
    "lifespan": {"sec": 0, "nsec": 0},
    "liveliness": "system_default",
    "liveliness_lease_duration": {"sec": 0, "nsec": 0},
    "avoid_ros_namespace_conventions": False,
}


def _complete_qos(d: dict) -> dict:
    """A profile with every key rosbags' parse_qos reads (missing ones: unknown / default)."""
    return {**_QOS_DEFAULTS, **d}


def parse_qos_profiles(value) -> list[dict]:
    """offered_qos_profiles of metadata.yaml or MCAP channel metadata (a v9 list, or the YAML
    text of v4-8 and of channel metadata) as v9 dicts; integer enums (v8 and older) become
    the v9 strings. Raises BagMetadataError (one line) for an unreadable value."""
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

    if value is None or value == "" or value == []:
        return []
    try:
        if isinstance(value, str):
            value = yaml.safe_load(value)
        if isinstance(value, list):
            value = [_complete_qos(d) if isinstance(d, dict) else d for d in value]
        return dump_qos_v9(parse_qos(value))
    except yaml.YAMLError as exc:
        raise BagMetadataError(
            f"offered_qos_profiles is not valid YAML: {' '.join(str(exc).split())}"
        ) from None
    except ReaderError as exc:
        raise BagMetadataError(str(exc)) from None
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        raise BagMetadataError(
            f"offered_qos_profiles is not a list of QoS profiles ({type(exc).__name__}: {exc})"
        ) from None


def qos_dicts(qos_list) -> list[dict]:
    """v9 dicts of rosbags' Qos objects (what its Reader gives a connection)."""
    from rosbags.rosbag2.metadata import dump_qos_v9

    return dump_qos_v9(list(qos_list))
