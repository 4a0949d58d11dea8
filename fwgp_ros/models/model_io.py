"""Sparse online GP model files: one ``.npz`` holding arrays and a JSON metadata entry, no pickle.

Layout (format version 2): arrays ``basis`` (m×n), ``M`` (m×D, the posterior mean at the basis),
``S`` (m×m, its covariance), ``Q`` (m×m) — the model's own arrays, so a loaded model predicts
bit-identically to the saved one (:mod:`fwgp_ros.models.sogp`, "State") — and
``metadata`` — UTF-8 JSON as a uint8 array — with the format name and version, kernel name,
hyper-parameters, input/output dimensions, basis size and samples seen. Metadata lives inside the
npz rather than in a sidecar so that a file is one atomic unit: it is written to a temporary file
in the same directory and moved over the target with ``os.replace``, so a reader sees either the
old or the new model, never half of one.

Loading builds a *new* model; anything wrong with the file (missing, truncated, corrupt, another
version, kernel or dimension) raises :class:`ModelFileError`, and the caller's current model is
untouched because nothing is swapped until the load has succeeded. Files of format 1 (``alpha``
and ``C`` in place of ``M`` and ``S``) still load, to within round-off.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.models.sogp import SparseOnlineGP

FORMAT = "fwgp_ros.sparse_online_gp"
FORMAT_VERSION = 2
ARRAYS = ("basis", "M", "S", "Q")
ARRAYS_BY_VERSION = {1: ("basis", "alpha", "C", "Q"), FORMAT_VERSION: ARRAYS}
# What numpy's npz reader raises on missing, truncated or corrupt files and on pickled entries.
MAX_ENTRY_BYTES = 64 * 2**20  # a 2000-point model's S and Q take 32 MB each
READ_ERRORS = (OSError, EOFError, KeyError, ValueError, TypeError, zipfile.BadZipFile, zlib.error)


class ModelFileError(Exception):
    """A model file cannot be used: unreadable, corrupt, or not the model the caller expects."""


def save_model(model: SparseOnlineGP, path: str | os.PathLike[str],
               replace_any: bool = False) -> None:
    """Write ``model`` to ``path`` (used as given, no suffix added) atomically. A file already
    there is replaced only if it is a model file, unless ``replace_any`` (a user's ``--force``):
    a path set by anyone on the ROS domain (the learner's live ``model_file``) must not let
    them overwrite any other file."""
    path = Path(path)
    if path.exists() and not replace_any and not is_model_file(path):
        raise ModelFileError(f"{path}: exists and is not a fwgp_ros model file; not replaced")
    state = model.state()
    metadata = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "kernel": model.kernel.name,
        "hyperparameters": hyperparameters(model),
        "input_dim": model.input_dim,
        "output_dim": model.output_dim,
        "size": model.size,
        "n_seen": model.n_seen,
        "refinements": model.refinements,
        "since_added": model.since_added,
    }
    blob = np.frombuffer(json.dumps(metadata).encode("utf-8"), dtype=np.uint8)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, metadata=blob, **{key: state[key] for key in ARRAYS})
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def hyperparameters(model: SparseOnlineGP) -> dict[str, Any]:
    """What a model file stores of how ``model`` learns (JSON types)."""
    return {
        "amplitude": model.kernel.amplitude,
        "width": model.state()["width"].tolist(),
        "noise_var": model.noise_var,
        "eps_tol": model.eps_tol,
        "max_size": model.max_size,
        "removal_floor": model.removal_floor,
        "refine_after": model.refine_after,
    }


# a file's hyper-parameter → the learner's parameter it comes from (max_size is checked apart)
LEARNER_PARAMETERS = {"amplitude": "kernel_amplitude", "width": "kernel_width",
                      "noise_var": "noise_var", "eps_tol": "novelty_threshold",
                      "removal_floor": "removal_floor", "refine_after": "novelty_refine_after"}


def differing_hyperparameters(loaded: SparseOnlineGP, configured: SparseOnlineGP) -> list[str]:
    """The learner's parameters in which a loaded model differs from the node's own untrained
    one, as "name file (parameter value)": the file's arrays were computed with its values, so
    they are the ones used, and a user who set others should hear so. ε_tol is compared as it
    was before the loaded model's refinements halved it."""
    mine, theirs = hyperparameters(configured), hyperparameters(loaded)
    theirs["eps_tol"] = loaded.eps_tol * 2.0 ** loaded.refinements
    if np.size(theirs["width"]) != np.size(mine["width"]):  # one width against one per joint
        theirs["width"], mine["width"] = (np.broadcast_to(w, loaded.input_dim).tolist()
                                          for w in (theirs["width"], mine["width"]))
    return [f"{name} {theirs[key]} ({mine[key]})" for key, name in LEARNER_PARAMETERS.items()
            if not np.allclose(np.asarray(theirs[key] if theirs[key] is not None else np.nan),
                               np.asarray(mine[key] if mine[key] is not None else np.nan),
                               rtol=1e-12, atol=0.0, equal_nan=True)]


def load_model(
    path: str | os.PathLike[str],
    input_dim: int | None = None,
    output_dim: int | None = None,
    max_size: int | None = None,
) -> SparseOnlineGP:
    """A new model read from ``path``; ModelFileError if it is unusable, of other dimensions,
    or (with ``max_size``, the caller's own limit) unbounded or larger than that."""
    if not Path(path).is_file():  # a FIFO or a device would block the open
        raise ModelFileError(f"{path}: not a readable model file (no regular file there)")
    try:
        _check_sizes(path)
        # Our own handle: np.load(path) leaks its file when the zip directory is unreadable.
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as npz:
            metadata = json.loads(bytes(npz["metadata"]).decode("utf-8"))
            problem = _metadata_problem(metadata) or _bound_problem(metadata, max_size)
            if problem:
                raise ModelFileError(f"{path}: {problem}")
            names = ARRAYS_BY_VERSION[metadata["version"]]
            arrays = {key: np.asarray(npz[key]) for key in names}
    except READ_ERRORS as e:
        raise ModelFileError(f"{path}: not a readable model file ({e})") from e
    n, d, m = metadata["input_dim"], metadata["output_dim"], metadata["size"]
    for key, value in (("input", (n, input_dim)), ("output", (d, output_dim))):
        if value[1] is not None and value[0] != value[1]:
            raise ModelFileError(f"{path}: model has {value[0]} {key}s, expected {value[1]}")
    expected = {"basis": (m, n), "M": (m, d), "alpha": (m, d), "S": (m, m), "C": (m, m),
                "Q": (m, m)}
    for key in arrays:
        if arrays[key].shape != (shape := expected[key]):
            raise ModelFileError(f"{path}: {key} has shape {arrays[key].shape}, expected {shape}")
    hyper = metadata["hyperparameters"]
    state = {
        **arrays,
        "amplitude": hyper["amplitude"],
        "width": hyper["width"],
        "noise_var": hyper["noise_var"],
        "eps_tol": hyper["eps_tol"],
        "max_size": hyper["max_size"] or 0,
        "n_seen": metadata["n_seen"],
        # files written before it learned with the plain removal score (None)
        "removal_floor": -1.0 if hyper.get("removal_floor") is None else hyper["removal_floor"],
        # files written before the refinement never refine
        "refine_after": hyper.get("refine_after", 0),
        "refinements": metadata.get("refinements", 0),
        "since_added": metadata.get("since_added", 0),
    }
    try:
        return SparseOnlineGP.from_state(state)
    except (ValueError, TypeError) as exc:
        raise ModelFileError(f"{path}: inconsistent model ({exc})") from exc


def is_model_file(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a regular file whose metadata names this format (the arrays are
    not read: a stale or foreign-version model is still ours to replace)."""
    if not Path(path).is_file():
        return False
    try:
        _check_sizes(path)
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as npz:
            metadata = json.loads(bytes(npz["metadata"]).decode("utf-8"))
    except Exception:  # whatever stops it being read as a model, it is not one
        return False
    return isinstance(metadata, dict) and metadata.get("format") == FORMAT


def _check_sizes(path: str | os.PathLike[str]) -> None:
    """ModelFileError unless every entry is at most MAX_ENTRY_BYTES, as its zip directory and
    its npy header say, both read before anything is decompressed or allocated (a small file
    can declare a 10⁶ × 10⁶ array, or be a zip bomb)."""
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            if info.file_size > MAX_ENTRY_BYTES:
                raise ModelFileError(f"{path}: entry {info.filename} holds {info.file_size} "
                                     f"bytes, more than {MAX_ENTRY_BYTES}")
            with archive.open(info) as entry:
                read_header = (np.lib.format.read_array_header_1_0
                               if np.lib.format.read_magic(entry) == (1, 0)
                               else np.lib.format.read_array_header_2_0)
                shape, _, dtype = read_header(entry)
            if math.prod(shape) * dtype.itemsize > info.file_size:
                raise ModelFileError(f"{path}: entry {info.filename} declares a {shape} array "
                                     f"in {info.file_size} bytes")


def _bound_problem(metadata: dict[str, Any], max_size: int | None) -> str | None:
    """The file's basis against the caller's limit, from the metadata: before any array is
    read, so that a file declaring a large basis costs nothing."""
    bound, m = metadata["hyperparameters"]["max_size"], metadata["size"]
    if max_size is None or (type(bound) is int and 0 < bound <= max_size and m <= max_size):
        return None
    return (f"basis of {m} points with max_size {bound!r}; this node allows at most "
            f"{max_size} (and a bound)")


def _metadata_problem(metadata: object) -> str | None:
    """What is wrong with the metadata, or None."""
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT:
        return "not a fwgp_ros sparse online GP file"
    if metadata.get("version") not in ARRAYS_BY_VERSION:
        return (f"format version {metadata.get('version')!r} unsupported (reads "
                f"{sorted(ARRAYS_BY_VERSION)})")
    if metadata.get("kernel") != SquaredExponential.name:
        return f"unknown kernel {metadata.get('kernel')!r}"
    optional = {"refinements": 0, "since_added": 0}  # files from before the refinement
    for key in ("input_dim", "output_dim", "size", "n_seen", *optional):
        value = metadata.get(key, optional.get(key))
        if type(value) is not int or value < 0:
            return f"metadata '{key}' must be a non-negative integer, got {value!r}"
    hyper = metadata.get("hyperparameters")
    keys = ("amplitude", "width", "noise_var", "eps_tol", "max_size")
    if not isinstance(hyper, dict) or any(key not in hyper for key in keys):
        return f"metadata 'hyperparameters' must have {keys}"
    floor = hyper.get("removal_floor")
    if floor is not None and (type(floor) not in (int, float) or not 0 < floor < float("inf")):
        return f"metadata 'removal_floor' must be a number > 0 or null, got {floor!r}"
    refine_after = hyper.get("refine_after", 0)
    if type(refine_after) is not int or refine_after < 0:
        return f"metadata 'refine_after' must be a non-negative integer, got {refine_after!r}"
    return None
