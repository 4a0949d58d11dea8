"""QoS between rclpy and bags: what to record a topic with, what to replay it with.

A reliable reader never matches a best-effort writer and a transient-local reader never matches
a volatile one, so the recorder asks for the strongest policies that every current publisher
offers (as rosbag2 does): reliable only if all are reliable, transient local only if all are.
Its queue is deep, because keep-last drops the oldest sample when a burst arrives after a
stall. Replay offers what the recorded publishers offered, so the same subscribers match.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.topic_endpoint_info import TopicEndpointInfo

from fwgp_ros.bag.metadata import Offer, offer


def _ns(d: Duration) -> int:
    return min(d.nanoseconds, 2**63 - 1)


def offer_of(profile: QoSProfile) -> Offer:
    """A publisher's QoS as rosbag2 stores it (policy names lower case, as rmw spells them)."""
    return offer(
        reliability=ReliabilityPolicy(profile.reliability).name.lower(),
        durability=DurabilityPolicy(profile.durability).name.lower(),
        history=HistoryPolicy(profile.history).name.lower(),
        depth=profile.depth,
        deadline_ns=_ns(profile.deadline),
        lifespan_ns=_ns(profile.lifespan),
        liveliness=LivelinessPolicy(profile.liveliness).name.lower(),
        lease_ns=_ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def recording_profile(publishers: Sequence[TopicEndpointInfo], depth: int) -> QoSProfile:
    """A subscription QoS that matches every publisher in ``publishers``."""
    profiles = [p.qos_profile for p in publishers]
    reliable = bool(profiles) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def matches(profile: QoSProfile, publisher: QoSProfile) -> bool:
    """Whether a subscription with ``profile`` receives from a publisher offering ``publisher``."""
    if (profile.reliability == ReliabilityPolicy.RELIABLE
            and publisher.reliability != ReliabilityPolicy.RELIABLE):
        return False
    return not (profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and publisher.durability != DurabilityPolicy.TRANSIENT_LOCAL)


def replay_profile(offers: Sequence[Offer], depth: int) -> QoSProfile:
    """The QoS to replay a topic with: reliable unless every recorded publisher was best effort
    (a reliable writer matches both kinds of reader), transient local only if every one was,
    keep-last ``depth``."""
    reliable = not offers or any(o.get("reliability") == "reliable" for o in offers)
    latched = bool(offers) and all(o.get("durability") == "transient_local" for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
