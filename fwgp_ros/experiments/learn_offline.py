"""``fwgp_learn_offline``: learn the forward model from a bag, as ``forward_model_learner``
would have learnt it online, and save a model file it (``initial_model``) or the IK can start
from.

The bag's ``joint_states`` and ``task_space/measured`` are fed in log-time order, i.e. the order
they reached the recorder, through the learner's own stamp pairing and into a sparse online GP
built from the learner's parameters (its defaults, or its section of a parameter file), so the
same pairs give the same model.

    fwgp_learn_offline BAG -o model.npz [--params-file config/figure_eight.yaml]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fwgp_ros import builders
from fwgp_ros.bag.errors import BagError, CorruptBagError
from fwgp_ros.bag.reader import BagReader
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, plausible_joints, plausible_point
from fwgp_ros.models.model_io import ModelFileError, load_model, save_model
from fwgp_ros.models.online_learner import Learnt, OnlineLearner
from fwgp_ros.pairing import StampPairer
from fwgp_ros.ros.message_types import decode
from fwgp_ros.ros.messages import JointStateDecoder
from fwgp_ros.schemas.forward_model_learner import PARAMS
from fwgp_ros.timing import stamp_seconds

NODE = "forward_model_learner"
Pair = tuple[tuple[int, int], np.ndarray, np.ndarray]


class LearnError(ValueError):
    """Learner parameters that the node would have refused."""


def learner_parameters(
    params_file: Path | None = None, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The learner's parameters: its defaults, then its section of ``params_file`` (any
    ``…/forward_model_learner`` key), then ``overrides``; validated as the node does."""
    values = {p.name: p.default for p in PARAMS}
    if params_file is not None:
        try:
            sections = yaml.safe_load(params_file.read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise LearnError(f"cannot read {params_file}: {str(exc).splitlines()[0]}") from exc
        for key, section in sections.items() if isinstance(sections, dict) else ():
            if str(key).rstrip("/").split("/")[-1] == NODE and isinstance(section, dict):
                values.update(section.get("ros__parameters") or {})
    values.update(overrides or {})
    for p in PARAMS:
        for check in p.checks:
            problem = check(values[p.name])
            if problem:
                raise LearnError(f"parameter '{p.name}' = {values[p.name]!r}: {problem}")
    if len(values["kernel_width"]) not in (1, 7):
        raise LearnError(f"parameter 'kernel_width': {len(values['kernel_width'])} values, "
                         f"expected 1 or 7")
    return values


@dataclass
class Counts:
    pairs: int = 0
    updates: int = 0
    rejected_updates: int = 0
    bad_states: int = 0
    bad_points: int = 0
    outliers: int = 0
    malformed: int = 0  # messages that do not decode as their topic's type: skipped
    dropped: dict[str, int] = field(default_factory=dict)


def pairs_from_bag(
    reader: BagReader, joints_topic: str, point_topic: str, pairer: StampPairer, counts: Counts
) -> Iterator[Pair]:
    """(stamp, θ, x) pairs in the order the learner would have formed them."""
    reader.require(joints_topic, "sensor_msgs/msg/JointState")
    reader.require(point_topic, "geometry_msgs/msg/PointStamped")
    decoder = JointStateDecoder(JOINT_NAMES)
    for m in reader.messages([joints_topic, point_topic]):
        try:
            msg = decode(m.type, m.data)
        except CorruptBagError:  # one forged message: skipped and counted, as the learner does
            counts.malformed += 1
            continue
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if m.topic == joints_topic:
            try:
                theta = decoder.decode(msg, "position")
            except ValueError:
                counts.bad_states += 1
                continue
            if not plausible_joints(theta):  # as the learner node refuses them
                counts.bad_states += 1
                continue
            pair = pairer.add_joints(stamp, theta)
        else:
            x = np.array([msg.point.x, msg.point.y, msg.point.z])
            if not plausible_point(x):
                counts.bad_points += 1
                continue
            pair = pairer.add_point(stamp, x)
        if pair is not None:
            counts.pairs += 1
            yield pair
    counts.dropped = dict(pairer.dropped)


def learn(learner: OnlineLearner, pairs: Iterator[Pair], counts: Counts) -> None:
    """Each pair through the learner node's own rule, counting what it refuses."""
    for stamp, theta, x in pairs:
        learnt = learner.learn(stamp_seconds(*stamp), theta, x)
        counts.rejected_updates += learnt is Learnt.REJECTED
        counts.outliers += learnt is Learnt.REFUSED
    counts.updates = learner.updates  # a pair that only entered the mean is not one


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fwgp_learn_offline",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="bag folder")
    parser.add_argument("-o", "--output", type=Path, required=True, help="model file to write")
    parser.add_argument("--params-file", type=Path,
                        help="parameter file with a forward_model_learner section")
    parser.add_argument("--namespace", default="/", help="the robot's namespace in the bag")
    parser.add_argument("--initial-model", type=Path, help="continue from this model file")
    parser.add_argument("--force", action="store_true", help="overwrite an existing output")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    ns = "/" + args.namespace.strip("/") if args.namespace.strip("/") else ""
    if args.output.exists() and not args.force:
        print(f"fwgp_learn_offline: {args.output} exists; --force overwrites it",
              file=sys.stderr)
        return 1
    try:
        p = learner_parameters(args.params_file)
        # the learner's own bound holds for a model it continues, as in the node
        gp = (load_model(args.initial_model, 7, 3, max_size=p["max_basis_size"])
              if args.initial_model
              else builders.sparse_gp(p))
        reader = BagReader(args.bag)
        counts = Counts()
        pairs = pairs_from_bag(reader, f"{ns}/joint_states", f"{ns}/task_space/measured",
                               StampPairer(p["pair_buffer"]), counts)
        learn(builders.online_learner(p, gp), pairs, counts)
        if counts.pairs == 0:
            raise BagError(f"{args.bag}: no joint_states / task_space/measured pairs with "
                           f"equal stamps to learn from")
        if counts.updates == 0:
            raise BagError(f"{args.bag}: none of its {counts.pairs} pairs was learnt (refused,"
                           f" rejected, or fewer than sample_average {p['sample_average']:g} s"
                           " fill)")
        save_model(gp, args.output, replace_any=args.force)
    except (BagError, LearnError, ModelFileError, OSError) as exc:
        print(f"fwgp_learn_offline: {exc}", file=sys.stderr)
        return 1
    print(f"fwgp_learn_offline: {counts.updates} updates from {counts.pairs} pairs "
          f"(rejected {counts.rejected_updates}, outliers {counts.outliers}, bad states "
          f"{counts.bad_states}, bad points {counts.bad_points}, malformed {counts.malformed}, "
          f"unpaired {counts.dropped}); "
          f"basis {gp.size}; saved {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
