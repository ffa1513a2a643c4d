"""Result files written atomically: a temporary file in the same folder, then a rename.

An interrupted run (Ctrl-C, SIGKILL) therefore never leaves a half-written file: either
the previous version or the complete new one is there.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from pathfollow.sim.interruptible import raise_if_signalled

if TYPE_CHECKING:
    from pathfollow.robot.description import RobotLabels

#: Permissions of result files: mkstemp's 0600 would make shared results unreadable.
FILE_MODE = 0o644


def _fsync_dir(folder: Path) -> None:
    # Makes the rename itself durable across a power cut; best effort where the platform
    # cannot open folders.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    The temporary file is hidden (``.<name>.<random><suffix>.tmp``, in the same folder so
    the rename is atomic), flushed to disk before the rename, and removed if the body
    raises anything, including ``KeyboardInterrupt``. Only ``SIGKILL`` or a power cut can
    leave one behind; ``target`` itself is then still the previous, complete version.
    Every temporary name ends in ``.tmp`` (easy to find and clean up), so writers must be
    told the format rather than guess it from the extension; ``suffix`` (e.g. ``".png"``)
    only makes the name say what it holds.
    """
    # A signal whose first raise was lost (in a garbage-collector callback) stops the run
    # here, between two files, rather than never.
    raise_if_signalled()
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp_path: Path | None = None
    try:
        # The name is chosen before the file exists, so a Ctrl-C at any instant from here
        # on (even between creating the file and returning from the call that created it)
        # finds it in tmp_path and removes it; mkstemp offers no such instant.
        while tmp_path is None:
            tmp_path = target.parent / f".{target.name}.{secrets.token_hex(6)}{suffix}.tmp"
            try:
                os.close(os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
            except FileExistsError:
                tmp_path = None  # somebody else's file: not ours to remove
        yield tmp_path
        with open(tmp_path, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp_path, FILE_MODE)
        os.replace(tmp_path, target)
        _fsync_dir(target.parent)
    finally:
        if tmp_path is not None:
            with contextlib.suppress(FileNotFoundError):
                tmp_path.unlink()


def write_text_atomic(target: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``target`` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def write_with_atomic(target: str | os.PathLike[str], writer: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``writer(file_object)`` on a temporary binary file, then rename onto ``target``."""
    with atomic_path(target) as tmp, open(tmp, "wb") as fh:
        writer(fh)
    return Path(target)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if np.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def write_json_atomic(target: str | os.PathLike[str], data: dict) -> Path:
    """Write ``data`` as indented JSON (non-finite floats become null) atomically."""
    return write_text_atomic(target, json.dumps(_jsonable(data), indent=2) + "\n")


def write_npz_atomic(target: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> Path:
    """Write arrays to an uncompressed ``.npz`` atomically (deterministic bytes)."""
    return write_with_atomic(target, lambda fh: np.savez(fh, **arrays))


#: The columns of ``trajectory.csv`` in order: array -> (units, component names), the unit
#: once for every component or one per component; an empty name is the array itself.
#: ``None`` marks the robot's arrays, named by :func:`csv_columns` from the model's labels.
_CSV_LAYOUT: dict[str, tuple[tuple[str, ...], tuple[str, ...]] | None] = {
    "t": (("s",), ("",)),
    "path_param": (("-",), ("",)),
    "speed_factor": (("-",), ("",)),
    "q": None,
    "z": None,
    "z_ref": None,
    "controls": None,
    "controls_demanded": None,
    "d": (("m",), ("1", "2", "3")),
    "d_des": (("m",), ("1", "2", "3")),
    "p": (("m",), ("x", "y", "z")),
    "r": (("m",), ("x", "y", "z")),
    "curvature": (("1/m",), ("",)),
    "torsion": (("1/m",), ("",)),
}
#: Which of a model's labels name the columns of its arrays (``RobotLabels`` fields).
ROBOT_ARRAYS: dict[str, str] = {
    "q": "q", "z": "z", "z_ref": "z", "controls": "u", "controls_demanded": "u",
}  # fmt: skip


def csv_columns(
    labels: RobotLabels | None = None, sizes: Mapping[str, int] | None = None
) -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """The columns of ``trajectory.csv``: array -> (units, component names), in file order.

    Parameters
    ----------
    labels
        The robot's names and units (``model.labels``) for ``q``, ``z``, ``z_ref`` and
        ``controls``.
    sizes
        Without ``labels``: the number of components of those arrays (e.g.
        ``{"q": 9, "z": 8}``); their columns are then numbered from 1 and their unit is
        empty (unknown). Arrays missing from both are left out.

    Returns
    -------
    dict
        ``{array: (units, names)}``: ``units`` has one entry for every component or one
        per component, an empty name stands for the array itself (``t``).
    """
    out: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {}
    for key, layout in _CSV_LAYOUT.items():
        if layout is not None:
            out[key] = layout
        elif labels is not None:
            field = ROBOT_ARRAYS[key]
            out[key] = (getattr(labels, field + "_units"), getattr(labels, field))
        elif sizes is not None and key in sizes:
            out[key] = (("",), tuple(str(j + 1) for j in range(sizes[key])))
    return out


def write_trajectory_csv(
    target: str | os.PathLike[str],
    traj: dict[str, np.ndarray],
    labels: RobotLabels | None = None,
) -> Path:
    """The trajectory as CSV: one flattened column per component, units in a ``#`` line.

    Parameters
    ----------
    target
        The ``.csv`` file, written atomically.
    traj
        The arrays of ``trajectory.npz``; those without a column layout are left out.
    labels
        Names and units of the robot's ``q``, ``z``, ``z_ref`` and ``controls`` columns
        (``model.labels``); without them those columns are numbered and have no unit.

    Raises
    ------
    ValueError
        An array has more or fewer components than its names.
    """
    sizes = {
        key: int(np.prod(np.shape(traj[key])[1:], dtype=int)) for key in ROBOT_ARRAYS if key in traj
    }
    names: list[str] = []
    units: list[str] = []
    cols: list[np.ndarray] = []
    for key, (unit, comps) in csv_columns(labels, sizes).items():
        if key not in traj:
            continue
        arr = np.asarray(traj[key], dtype=float)
        arr2 = arr.reshape(arr.shape[0], -1)
        if arr2.shape[1] != len(comps):
            raise ValueError(
                f"trajectory '{key}' has {arr2.shape[1]} components, its columns name "
                f"{len(comps)} ({', '.join(comps)})"
            )
        for j, comp in enumerate(comps):
            names.append(f"{key}_{comp}" if comp else key)
            units.append(unit[j] if len(unit) > 1 else unit[0])
            cols.append(arr2[:, j])
    data = np.column_stack(cols) if cols else np.zeros((0, 0))

    def writer(fh: IO[bytes]) -> None:
        fh.write(("# units: " + ",".join(units) + "\n").encode())
        fh.write((",".join(names) + "\n").encode())
        # What np.savetxt(fmt="%.17g") writes, byte for byte, at a third less time: Python
        # floats format faster than numpy scalars.
        row = ",".join(["%.17g"] * data.shape[1])
        fh.write("".join(row % tuple(r) + "\n" for r in data.tolist()).encode())

    return write_with_atomic(target, writer)
