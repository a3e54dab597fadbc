"""Writing results: atomic files, folders written whole, JSON to a path or stdout."""

from __future__ import annotations

import csv
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .interrupts import signals_deferred


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def to_json(data: Any) -> str:
    """Serialise ``data`` (NumPy arrays and scalars allowed) as indented JSON."""
    return json.dumps(data, indent=2, default=_jsonable, allow_nan=True)


def umask() -> int:
    """The process's umask (read by setting it and setting it back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], None]) -> Path:
    """Write a file so that it is either complete or absent, never half-written.

    Args:
        path: the destination.
        write: called with a temporary path in the same folder; it must write the content
            there. The temporary file then replaces ``path`` in one step.
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=dest.suffix, dir=dest.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        # mkstemp creates the file private (0600); a result is meant to be shared, so it
        # gets the mode a plain open() would give it: 0666 less the umask.
        os.chmod(tmp_path, 0o666 & ~umask())
        os.replace(tmp_path, dest)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()
    return dest


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""

    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    return atomic_write(path, write)


def write_json(target: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as JSON to a file (atomically), or to stdout when ``target`` is ``-``."""
    text = to_json(data) + "\n"
    if str(target) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_text(target, text)


def write_csv(
    path: str | os.PathLike[str],
    rows: Sequence[dict[str, Any]],
    columns: Sequence[str] | None = None,
) -> Path:
    """``rows`` as a CSV file with a header, ``\n``-terminated, written whole or not at all
    (:func:`atomic_write`). The columns are ``columns`` (a row's other keys left out), or the
    union of the rows' keys in first-seen order; an absent or ``None`` value is an empty
    cell, which pandas reads as NaN."""
    names = (
        list(columns) if columns is not None else list(dict.fromkeys(k for r in rows for k in r))
    )

    def write(tmp: Path) -> None:
        with tmp.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(
                f, fieldnames=names, restval="", extrasaction="ignore", lineterminator="\n"
            )
            writer.writeheader()
            writer.writerows(rows)  # csv writes None as an empty cell

    return atomic_write(path, write)


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """Save a Matplotlib figure atomically (the format follows the suffix of ``path``)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt))


@contextmanager
def staged_folder(
    out: str | os.PathLike[str], clear: Callable[[Path], None] | None = None
) -> Iterator[Path]:
    """A private folder beside ``out`` for everything a command writes into ``out``.

    When the block completes, what it wrote is moved into ``out`` in one step: the staging
    folder renamed to ``out`` where ``out`` does not exist, else (after ``clear(out)``, which
    removes what the new contents replace) each file renamed over its namesake in ``out``
    (other files of ``out`` are left alone), with SIGINT and SIGTERM held back meanwhile.
    When the block raises (an error, Ctrl-C, SIGTERM), the staging folder is removed:
    ``out`` is left as it was, new or previous, never half-written.
    """
    dest = Path(out)
    dest.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{dest.name}.partial-", dir=dest.parent))
    try:
        yield stage
        with signals_deferred():
            if clear is not None and dest.is_dir():
                clear(dest)
            _publish(stage, dest)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _publish(stage: Path, dest: Path) -> None:
    """Move the contents of ``stage`` into ``dest`` (see :func:`staged_folder`)."""
    mode = 0o777 & ~umask()  # mkdtemp's folder is private (0700), a result is shared
    if not dest.exists():
        os.chmod(stage, mode)
        os.rename(stage, dest)
        return
    for path in sorted(stage.rglob("*")):
        target = dest / path.relative_to(stage)
        if path.is_dir():
            target.mkdir(mode=mode, exist_ok=True)
        else:
            os.replace(path, target)


__all__ = [
    "atomic_write",
    "save_figure",
    "staged_folder",
    "to_json",
    "umask",
    "write_csv",
    "write_json",
    "write_text",
]
