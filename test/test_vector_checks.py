"""The compiled vector tests decide as numpy's reductions do, NaN and Inf included."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from fwgp_ros.share import SOURCE_ROOT
from fwgp_ros.vector_checks import (
    all_finite,
    all_within,
    any_abs_above,
    clipped,
    finite_within_radius,
    largest_ratio,
    max_abs_difference,
    stepped,
)


def vectors() -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    cases = [rng.normal(0.0, 2.0, 7) for _ in range(200)]
    for bad in (np.nan, np.inf, -np.inf, 1e200):
        for i in (0, 3, 6):
            v = rng.normal(0.0, 2.0, 7)
            v[i] = bad
            cases.append(v)
    return cases


@np.errstate(invalid="ignore", over="ignore")  # inf − inf, 1e200², on purpose
def test_each_test_agrees_with_numpy() -> None:
    lower, upper = np.full(7, -2.0), np.full(7, 2.5)
    bound = np.linspace(0.5, 3.5, 7)
    for v in vectors():
        other = v[::-1].copy()
        assert all_finite(v) == bool(np.isfinite(v).all())
        assert all_within(v, lower, upper) == bool(((v >= lower) & (v <= upper)).all())
        assert any_abs_above(v, bound) == bool((np.abs(v) > bound).any())
        expected = np.abs(v - other).max()
        got = max_abs_difference(v, other)
        assert got == expected or (np.isnan(got) and np.isnan(expected))
        if np.isfinite(v).all():  # (a NaN ratio it passes over, where np.max gives NaN)
            assert largest_ratio(v, bound) == max(0.0, np.max(np.abs(v) / bound))
            want = other + np.clip(np.clip(v, lower, upper) - other, -bound, bound)
            got = np.array([stepped(o, c, b) for o, c, b in
                            zip(other, np.clip(v, lower, upper), bound, strict=True)])
            assert got.tobytes() == want.tobytes()
        for radius in (1.0, 4.0, 1e300):
            assert finite_within_radius(v, radius) == bool(
                np.isfinite(v).all() and v @ v <= radius * radius)


def test_clipped_is_numpys_clip_to_the_bit_on_every_special_value() -> None:
    """The compiled control arithmetic clips with it where numpy clipped arrays: signed zeros,
    NaN of the value or of a bound, and crossed bounds must come out as numpy's do."""
    specials = (-np.inf, -1.0, -0.0, 0.0, 1.0, np.inf, np.nan)
    for x in specials:
        for lo in specials:
            for hi in specials:
                want = np.minimum(np.maximum(np.array([x]), lo), hi)[0]
                got = clipped(x, lo, hi)
                assert np.array([got]).tobytes() == np.array([want]).tobytes(), (x, lo, hi)


def test_kernels_are_cached_in_the_user_cache_even_if_numba_was_imported_first(
        tmp_path: Path) -> None:
    """A user's script may import numba before fwgp_ros: the cache must still go to the
    writable user folder, not next to an installed package (or nowhere: a compile per run)."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    script = ("import numba, numpy as np\n"
              "from fwgp_ros.vector_checks import all_finite\n"
              "assert all_finite(np.zeros(3))\n")
    subprocess.run([sys.executable, "-c", script], env=env, check=True, timeout=300,
                   cwd=SOURCE_ROOT)
    assert list((tmp_path / "fwgp_ros" / "numba").rglob("*vector_checks*.nbi"))


def test_the_cache_folder_changes_with_any_kernel_source_and_only_with_one(
        tmp_path: Path) -> None:
    """numba keys a cached kernel by its own file only: a changed callee in another file must
    give another cache folder, or the caller's stale copy (the old callee inlined) is loaded."""
    from fwgp_ros import jit

    package = tmp_path / "pkg"
    package.mkdir()
    (package / "callee.py").write_text("@njit\ndef clipped(x): return x\n")
    (package / "caller.py").write_text("@njit\ndef f(x): return clipped(x)\n")
    (package / "plain.py").write_text("def g(): pass\n")
    first = jit.kernel_sources_digest([package])
    (package / "plain.py").write_text("def g(): return 1\n")
    (package / ".#caller.py").symlink_to(tmp_path / "gone")  # an editor's lock: no module
    assert jit.kernel_sources_digest([package]) == first  # no kernel there
    (package / "callee.py").write_text("@njit\ndef clipped(x): return -x\n")
    assert jit.kernel_sources_digest([package]) != first


def test_a_user_s_cache_folder_gets_the_per_version_folders_and_a_child_its_own(
        tmp_path: Path) -> None:
    from fwgp_ros import jit

    default = {"XDG_CACHE_HOME": str(tmp_path)}
    assert jit.cache_base(default) == tmp_path / "fwgp_ros" / "numba"
    assert jit.cache_base({"NUMBA_CACHE_DIR": "/x/cache"}) == Path("/x/cache")
    # a child of a process that set it: the base again, not the parent's version
    child = {"NUMBA_CACHE_DIR": "/x/cache/0123abcd", jit.BASE_VARIABLE: "/x/cache"}
    assert jit.cache_base(child) == Path("/x/cache")
    # a child whose caller chose another folder: that one
    moved = {"NUMBA_CACHE_DIR": "/y/elsewhere", jit.BASE_VARIABLE: "/x/cache"}
    assert jit.cache_base(moved) == Path("/y/elsewhere")
