"""The model in force at a sample time is fixed by stamps alone, whatever the arrival order."""

import pytest

from fwgp_ros.ik.delayed_model import DelayedModels


def test_the_model_in_force_is_the_newest_stamped_before_t_minus_the_delay() -> None:
    models: DelayedModels[str] = DelayedModels(0.03)
    models.add(-1.0, "untrained")
    assert not models.known(0.002)  # a model stamped in (t - 0.03, ...] may still come
    models.add(0.002, "m1")
    assert models.known(0.002)
    assert models.take(0.002) == "untrained"
    assert models.take(0.004) is None  # nothing newer is due yet
    models.add(0.022, "m2")
    assert models.take(0.031) is None  # m1 is due only from 0.032 s
    assert models.take(0.032) == "m1"
    assert not models.known(0.052) and models.known(0.051)
    models.add(0.042, "m3")
    assert models.take(0.1) == "m3"  # m2 is skipped: m3 is due too


def test_a_restarted_learner_replaces_the_models_stamped_after_its_own() -> None:
    models: DelayedModels[str] = DelayedModels(0.0)
    models.add(0.10, "old")
    models.add(0.20, "old, later")
    models.add(0.15, "restarted")
    assert models.newest_stamp == 0.15
    assert models.take(0.3) == "restarted"


def test_a_negative_delay_is_refused() -> None:
    with pytest.raises(ValueError, match="delay"):
        DelayedModels(-0.01)
