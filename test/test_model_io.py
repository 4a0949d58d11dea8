"""Model files: round trip, atomic write, and every kind of bad file giving ModelFileError while
the model in use stays as it was."""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
from gp_cases import assert_identical, learn, near_path, stream

from fwgp_ros.models import model_io
from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.models.model_io import ModelFileError, load_model, save_model
from fwgp_ros.models.sogp import SparseOnlineGP


@pytest.fixture(scope="module")
def model() -> SparseOnlineGP:
    kernel = SquaredExponential(1.0, np.array([0.7, 0.6, 0.7, 0.8, 0.7, 0.9, 0.7]))
    return learn(SparseOnlineGP(7, 3, kernel, max_size=15), *stream(2000))


@pytest.fixture
def saved(model: SparseOnlineGP, tmp_path: Path) -> Path:
    path = tmp_path / "model.npz"
    save_model(model, path)
    return path


def write_npz(path: Path, **entries: object) -> None:
    with path.open("wb") as f:
        np.savez(f, **entries)


def rewrite(path: Path, **changes: object) -> None:
    """Rewrite the npz at ``path`` with entries replaced (arrays) or metadata keys changed."""
    with np.load(path, allow_pickle=False) as npz:
        entries = {key: npz[key] for key in npz.files}
    metadata = json.loads(bytes(entries["metadata"]).decode())
    for key, value in changes.items():
        if key in model_io.ARRAYS:
            entries[key] = value
        else:
            metadata[key] = value
    entries["metadata"] = np.frombuffer(json.dumps(metadata).encode(), dtype=np.uint8)
    write_npz(path, **entries)


def test_round_trip_restores_the_model_bit_identically(model: SparseOnlineGP, saved: Path) -> None:
    loaded = load_model(saved, input_dim=7, output_dim=3)
    assert (loaded.size, loaded.n_seen, loaded.max_size) == (model.size, model.n_seen, 15)
    assert loaded.noise_var == model.noise_var and loaded.eps_tol == model.eps_tol
    np.testing.assert_array_equal(loaded.kernel.width, model.kernel.width)
    assert_identical(loaded, model, near_path(np.random.default_rng(0), 30, 0.05)[0])


def test_format_1_file_still_loads(model: SparseOnlineGP, saved: Path) -> None:
    """A file of format 1 (α and C) loads as its model, to round-off."""
    with np.load(saved, allow_pickle=False) as npz:
        metadata = json.loads(bytes(npz["metadata"]).decode())
    metadata["version"] = 1
    write_npz(saved, metadata=np.frombuffer(json.dumps(metadata).encode(), dtype=np.uint8),
              basis=model.basis, alpha=model.alpha, C=model.C, Q=model.Q)
    loaded = load_model(saved, input_dim=7, output_dim=3)
    thetas = near_path(np.random.default_rng(0), 30, 0.05)[0]
    for a, b in zip(loaded.predict_batch(thetas), model.predict_batch(thetas), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_file_is_plain_arrays_and_json(saved: Path) -> None:
    with np.load(saved, allow_pickle=False) as npz:
        assert set(npz.files) == {"metadata", "basis", "M", "S", "Q"}
        assert all(npz[key].dtype == np.float64 for key in model_io.ARRAYS)
        metadata = json.loads(bytes(npz["metadata"]).decode())
    assert metadata["version"] == model_io.FORMAT_VERSION
    assert metadata["kernel"] == "squared_exponential"
    assert (metadata["input_dim"], metadata["output_dim"], metadata["size"]) == (7, 3, 15)
    assert metadata["hyperparameters"]["amplitude"] == 1.0
    assert len(metadata["hyperparameters"]["width"]) == 7


def test_unlimited_model_round_trips(tmp_path: Path) -> None:
    gp = learn(SparseOnlineGP(7, 3, max_size=None), *stream(300))
    save_model(gp, tmp_path / "m.npz")
    assert load_model(tmp_path / "m.npz").max_size is None


def test_save_is_atomic_and_leaves_no_temporary_files(
    model: SparseOnlineGP, saved: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    original = saved.read_bytes()
    empty = SparseOnlineGP(7, 3)
    save_model(empty, saved)  # overwrite works
    assert load_model(saved).size == 0
    saved.write_bytes(original)

    def fail(*args: object, **kwargs: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(model_io.np, "savez", fail)
    with pytest.raises(OSError, match="disk full"):
        save_model(empty, saved)
    assert saved.read_bytes() == original, "a failed save must not touch the existing file"
    assert [p.name for p in saved.parent.iterdir()] == [saved.name]


def test_save_replaces_a_model_but_no_other_file(model: SparseOnlineGP, tmp_path: Path) -> None:
    """The learner's live model_file is a path anyone on the domain may set: saving there must
    not let them overwrite a file that is not a model (a script, a config, another npz)."""
    others = {"script.npz": b"#!/bin/sh\necho hi\n", "folder.npz": None}
    other_npz = tmp_path / "arrays.npz"
    np.savez(other_npz, x=np.zeros(3))
    for name, content in others.items():
        if content is None:
            (tmp_path / name).mkdir()
        else:
            (tmp_path / name).write_bytes(content)
    for path in (*(tmp_path / name for name in others), other_npz):
        before = path.read_bytes() if path.is_file() else None
        with pytest.raises(ModelFileError, match="not replaced"):
            save_model(model, path)
        assert (path.read_bytes() if path.is_file() else None) == before
    old = tmp_path / "old.npz"
    save_model(SparseOnlineGP(7, 3), old)
    rewrite(old, version=1)  # a model of another version is still ours to replace
    save_model(model, old)
    assert load_model(old).size == model.size
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["arrays.npz", "old.npz", *others])
    save_model(model, tmp_path / "script.npz", replace_any=True)  # a user's --force
    assert load_model(tmp_path / "script.npz").size == model.size


def test_a_fifo_named_like_a_model_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.npz"
    os.mkfifo(fifo)
    with pytest.raises(ModelFileError, match="no regular file"):
        load_model(fifo)


def corrupt_middle(path: Path) -> None:
    data = bytearray(path.read_bytes())
    for i in range(len(data) // 3, len(data) // 3 + 64):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


BAD_FILES = {
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]), "readable"),
    "corrupt": (corrupt_middle, "readable"),
    "empty": (lambda p: p.write_bytes(b""), "readable"),
    "text": (lambda p: p.write_text("not a model"), "readable"),
    "missing": (lambda p: p.unlink(), "readable"),
    "pickled_array": (lambda p: rewrite(p, basis=np.array([{"x": 1}], dtype=object)), "readable"),
    "no_metadata": (lambda p: write_npz(p, basis=np.zeros((1, 7))), "readable"),
    "bad_json": (lambda p: write_npz(p, metadata=np.frombuffer(b"{oops", np.uint8)), "readable"),
    "other_format": (lambda p: rewrite(p, format="something_else"), "not a fwgp_ros"),
    "wrong_version": (lambda p: rewrite(p, version=3), "version 3"),
    "wrong_kernel": (lambda p: rewrite(p, kernel="matern"), "unknown kernel"),
    "size_mismatch": (lambda p: rewrite(p, size=14), "shape"),
    "mean_mismatch": (lambda p: rewrite(p, M=np.zeros((15, 2))), "M has shape"),
    "negative_dim": (lambda p: rewrite(p, input_dim=-7), "non-negative integer"),
    "q_not_inverse": (lambda p: rewrite(p, Q=np.eye(15)), "inconsistent"),
    "nan_mean": (lambda p: rewrite(p, M=np.full((15, 3), np.nan)), "inconsistent"),
    "no_hyperparameters": (lambda p: rewrite(p, hyperparameters={}), "hyperparameters"),
}


@pytest.mark.parametrize("name", BAD_FILES)
def test_bad_file_raises_and_the_current_model_is_untouched(
    name: str, model: SparseOnlineGP, saved: Path
) -> None:
    damage, match = BAD_FILES[name]
    damage(saved)
    current = model
    before = current.state()
    with pytest.raises(ModelFileError, match=match):
        current = load_model(saved, input_dim=7, output_dim=3)
    assert current is model
    for key, value in current.state().items():
        np.testing.assert_array_equal(value, before[key], err_msg=key)


@pytest.mark.parametrize(
    ("dims", "match"),
    [({"input_dim": 6}, "7 inputs, expected 6"), ({"output_dim": 2}, "3 outputs, expected 2")],
)
def test_file_of_other_dimensions_is_rejected(saved: Path, dims: dict, match: str) -> None:
    with pytest.raises(ModelFileError, match=match):
        load_model(saved, **dims)


def test_a_file_declaring_a_huge_array_or_a_zip_bomb_is_refused_before_it_is_read(
    saved: Path, tmp_path: Path
) -> None:
    """Issue 14: a small npz declaring 10⁶ × 10⁶ gave a MemoryError traceback; a 2 MB zip bomb
    took 2.1 GB before it was refused."""
    huge = tmp_path / "huge.npz"
    with zipfile.ZipFile(saved) as archive, zipfile.ZipFile(huge, "w") as out:
        for info in archive.infolist():
            data = archive.read(info)
            if info.filename == "S.npy":  # the same bytes under a header declaring 10⁶ × 10⁶
                header = io.BytesIO()
                np.lib.format.write_array_header_1_0(
                    header, {"descr": "<f8", "fortran_order": False, "shape": (10**6, 10**6)})
                data = header.getvalue() + data[len(header.getvalue()):]
            out.writestr(info.filename, data)
    with pytest.raises(ModelFileError, match="declares a"):
        load_model(huge, 7, 3)
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(saved) as archive, zipfile.ZipFile(
            bomb, "w", compression=zipfile.ZIP_DEFLATED) as out:
        for info in archive.infolist():
            out.writestr(info.filename, archive.read(info))
        out.writestr("padding.npy", bytes(model_io.MAX_ENTRY_BYTES + 1))  # ~65 kB compressed
    assert bomb.stat().st_size < 1_000_000
    with pytest.raises(ModelFileError, match="more than"):
        load_model(bomb, 7, 3)


def test_a_file_without_a_basis_bound_or_beyond_the_callers_is_refused(
    model: SparseOnlineGP, tmp_path: Path
) -> None:
    """Issue 14: a file with max_size 0 (unbounded) started a learner that grew to 53 bases,
    and the IK then refused every model."""
    unbounded = SparseOnlineGP(7, 3, SquaredExponential(1.0, 0.7), max_size=None)
    path = tmp_path / "unbounded.npz"
    save_model(unbounded, path)
    with pytest.raises(ModelFileError, match="allows at most 25"):
        load_model(path, 7, 3, max_size=25)
    bounded = tmp_path / "bounded.npz"
    save_model(model, bounded)  # max_size 15
    assert load_model(bounded, 7, 3, max_size=25).size == model.size
    with pytest.raises(ModelFileError, match="allows at most 10"):
        load_model(bounded, 7, 3, max_size=10)


def test_the_removal_floor_is_saved_and_an_older_or_bad_one_is_handled(tmp_path: Path) -> None:
    gp = learn(SparseOnlineGP(7, 3, max_size=15, removal_floor=0.1), *stream(2000))
    path = tmp_path / "floor.npz"
    save_model(gp, path)
    assert load_model(path, 7, 3).removal_floor == 0.1

    def with_floor(value: object) -> None:
        with np.load(path, allow_pickle=False) as npz:
            metadata = json.loads(bytes(npz["metadata"]).decode())
        if value is ...:
            del metadata["hyperparameters"]["removal_floor"]  # a file from before the floor
        else:
            metadata["hyperparameters"]["removal_floor"] = value
        rewrite(path, hyperparameters=metadata["hyperparameters"])

    with_floor(...)
    assert load_model(path, 7, 3).removal_floor is None  # it learned with the plain score
    for bad in ("0.1", True, [0.1], 0, -1):
        with_floor(bad)
        with pytest.raises(ModelFileError, match="removal_floor"):
            load_model(path, 7, 3)


def test_the_refinement_is_saved_and_an_older_or_bad_one_is_handled(tmp_path: Path) -> None:
    gp = learn(SparseOnlineGP(7, 3, eps_tol=0.1, max_size=40, refine_after=500), *stream(3200))
    assert gp.refinements >= 1 and gp.since_added > 0
    path = tmp_path / "refine.npz"
    save_model(gp, path)
    loaded = load_model(path, 7, 3)
    assert (loaded.refine_after, loaded.refinements, loaded.since_added) == (
        500, gp.refinements, gp.since_added)
    with np.load(path, allow_pickle=False) as npz:
        metadata = json.loads(bytes(npz["metadata"]).decode())
    hyper = {k: v for k, v in metadata["hyperparameters"].items() if k != "refine_after"}
    rewrite(path, hyperparameters=hyper)  # a file from before the refinement
    assert load_model(path, 7, 3).refine_after == 0
    for key, bad in (("refinements", -1), ("since_added", 1.5), ("refinements", "2")):
        rewrite(path, **{key: bad})
        with pytest.raises(ModelFileError, match=key):
            load_model(path, 7, 3)
        rewrite(path, **{key: 0})
    rewrite(path, hyperparameters={**hyper, "refine_after": -5})
    with pytest.raises(ModelFileError, match="refine_after"):
        load_model(path, 7, 3)


def test_a_loaded_model_names_the_learner_parameters_its_file_differs_in(
    model: SparseOnlineGP, saved: Path
) -> None:
    """Its own values are the ones it learns with; the node warns about each that differs
    (ε_tol as before the model's refinements halved it; one width against seven equal ones is
    no difference)."""
    loaded = load_model(saved)

    def configured(amplitude: float, width: object, noise_var: float, floor: float | None,
                   refine_after: int, eps_tol: float = model.eps_tol) -> SparseOnlineGP:
        return SparseOnlineGP(7, 3, SquaredExponential(amplitude, width), noise_var=noise_var,
                              eps_tol=eps_tol, max_size=99, removal_floor=floor,
                              refine_after=refine_after)

    same = configured(model.kernel.amplitude, model.kernel.width, model.noise_var,
                      model.removal_floor, model.refine_after)
    assert model_io.differing_hyperparameters(loaded, same) == []
    other = configured(2.0, 0.5, 1e-3, 0.3, model.refine_after + 1, model.eps_tol * 2)
    named = [d.split()[0] for d in model_io.differing_hyperparameters(loaded, other)]
    assert named == ["kernel_amplitude", "kernel_width", "noise_var", "novelty_threshold",
                     "removal_floor", "novelty_refine_after"]
    one = configured(1.0, 0.7, 1e-4, 0.1, 0)
    seven = configured(1.0, np.full(7, 0.7), 1e-4, 0.1, 0)
    assert model_io.differing_hyperparameters(one, seven) == []
    one.refinements, one.eps_tol = 2, one.eps_tol / 4  # as two halvings leave it
    assert model_io.differing_hyperparameters(one, seven) == []
