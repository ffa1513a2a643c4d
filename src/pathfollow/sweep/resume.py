"""A sweep's result folder before anything is written (:func:`check_out`): rows of
another sweep, or of this one without ``--resume``, are refused; with ``--resume`` it
says which variants are done and which row files are damaged."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path
from typing import Any

from pathfollow.errors import InputError
from pathfollow.sweep.mappings import _canonical
from pathfollow.sweep.results import scan_rows
from pathfollow.sweep.variants import Sweep


def first_difference(old: Any, new: Any, prefix: str = "") -> str | None:
    """The dotted key of the first place two plain mappings differ (sorted keys), or None."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in sorted(set(old) | set(new), key=str):
            where = f"{prefix}.{key}" if prefix else str(key)
            if key not in old or key not in new:
                return where
            found = first_difference(old[key], new[key], where)
            if found is not None:
                return found
        return None
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new, strict=True)):
            found = first_difference(a, b, f"{prefix}[{i}]")
            if found is not None:
                return found
        return None
    return None if _canonical(old) == _canonical(new) else (prefix or "(the whole definition)")


def _read_record(folder: Path) -> dict[str, Any] | None:
    """``sweep.json`` of a folder, or None when there is none or it cannot be read."""
    try:
        record = json.loads((folder / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def _alive_elsewhere(record: dict[str, Any]) -> int | None:
    """The pid of the process that wrote a ``running`` record, if it still runs here."""
    pid = record.get("pid")
    if record.get("status") != "running" or record.get("host") != socket.gethostname():
        return None
    if not isinstance(pid, int) or pid == os.getpid():
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except OSError:  # another user's process: it exists
        return pid
    return pid


def _show(value: Any) -> str:
    text = _canonical(value) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _dig(data: Any, dotted: str) -> Any:
    for part in dotted.replace("[", ".[").split("."):
        if part.startswith("[") and isinstance(data, list):
            data = data[int(part[1:-1])]
        elif isinstance(data, dict) and part in data:
            data = data[part]
        else:
            return "(absent)"
    return data


def check_out(out: Path, resume: bool, sweep: Sweep | None = None) -> dict[str, Any]:
    """Refuse to mix two sweeps in one folder; say what ``--resume`` finds there.

    Without ``resume`` a folder that holds rows is refused. With it, the folder must be
    this sweep's: the definition its ``sweep.json`` records
    (:meth:`~pathfollow.sweep.variants.Sweep.fingerprint`) must equal this one, or,
    without a readable ``sweep.json``, every row must be a variant of this sweep; a sweep
    still running in it (its pid alive on this host) is refused too.

    Returns
    -------
    dict
        ``done`` (ids with a row), ``damaged`` (unreadable row files and why),
        ``previous`` (the folder's ``sweep.json``, or None).

    Raises
    ------
    InputError
        ``--out`` or ``--resume``, naming what differs and the fix.
    """
    done, damaged = scan_rows(out)
    found = {"done": done, "damaged": damaged, "previous": _read_record(out)}
    if not resume:
        if done or damaged:
            raise InputError(
                "--out",
                f"'{out}' holds rows of a sweep already; add --resume to finish it, or "
                "choose another --out",
            )
        return found
    previous = found["previous"]
    if previous is not None and (pid := _alive_elsewhere(previous)) is not None:
        raise InputError(
            "--out",
            f"a sweep (pid {pid}) is running in '{out}' now; wait for it, or choose another --out",
        )
    if sweep is None:
        return found
    recorded = (previous or {}).get("fingerprint")
    if isinstance(recorded, dict):
        key = first_difference(recorded, sweep.fingerprint())
        if key is not None:
            there, here = _dig(recorded, key), _dig(sweep.fingerprint(), key)
            raise InputError(
                "--resume",
                f"'{out}' holds another sweep: {key} is {_show(there)} there, "
                f"{_show(here)} here; resume it with its own file, or choose another --out",
            )
    elif isinstance((previous or {}).get("sweep"), dict):
        # A folder of an earlier pathfollow: its sweep.json has the file, not the fingerprint.
        fields = ("base", "overrides", "axes")
        old = {k: previous["sweep"].get(k) for k in fields}
        new = {k: sweep.definition().get(k) for k in fields}
        key = first_difference(old, new)
        if key is not None:
            raise InputError(
                "--resume",
                f"'{out}' holds another sweep: {key} differs ({_show(_dig(old, key))} there, "
                f"{_show(_dig(new, key))} here); choose another --out",
            )
    if previous is None and done:
        ids = {f"{int(x):016x}" for x in sweep.variants.ids}
        foreign = len(done - ids)
        if foreign:
            raise InputError(
                "--resume",
                f"'{out}' holds rows of {foreign} variants that are not in this sweep (and "
                "no readable sweep.json): it is another sweep's folder; choose another --out",
            )
    return found


__all__ = [
    "check_out",
    "first_difference",
]
