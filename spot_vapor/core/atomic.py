"""Atomic file writes: every artefact (model, checkpoint, dataset, world, plot, table) is written to a temp file in
the same directory and renamed over the target, so a crash leaves either the old file or the new one, never half.
The temp file a killed write left behind is removed at the next write of the same target.

Append-only files (JSON lines) are opened through ``open_append``, which first cuts a line that a crash left
without its newline, so the next record starts on a line of its own.
"""

from __future__ import annotations

import glob
import os
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Iterator

STALE_TEMP_S = 60.0   # a temp file of a target older than this is what a killed write left (writes take seconds)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temp file's path beside ``path``, for a writer that opens its file by name (the raw-log writer); on a clean
    exit the file written there replaces ``path``, on an error it is removed. The writer flushes and closes it.

    The file gets the usual permissions (mkstemp's 0600 would make shipped and shared artefacts unreadable).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_temps(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


@contextmanager
def atomic_file(path: str | os.PathLike, mode: str = "w", *, fsync: bool = False) -> Iterator[IO]:
    """Open a temp file beside ``path`` for writing; on a clean exit it replaces ``path``, on an error it is removed."""
    with atomic_path(path) as tmp:
        with open(tmp, mode) as fh:
            yield fh
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())


def _remove_stale_temps(path: Path) -> None:
    """Remove the temp files that writes of ``path`` killed mid-way left beside it (older than STALE_TEMP_S)."""
    now = time.time()
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        try:
            if now - tmp.stat().st_mtime > STALE_TEMP_S:
                tmp.unlink()
        except OSError:
            pass    # gone already, or not ours to remove


def open_append(path: str | os.PathLike) -> IO:
    """Open a JSON-lines file for appending (text, UTF-8), first cutting a torn last line: the bytes after the last
    newline, which a crash during a write leaves behind. Without the cut the next record would be glued onto it."""
    path = Path(path)
    if path.exists():
        with open(path, "rb+") as fh:
            size = fh.seek(0, os.SEEK_END)
            keep = size
            while keep > 0:
                step = min(keep, 65536)
                fh.seek(keep - step)
                chunk = fh.read(step)
                at = chunk.rfind(b"\n")
                if at >= 0:
                    keep = keep - step + at + 1
                    break
                keep -= step
            if keep != size:
                fh.truncate(keep)
    return open(path, "a", encoding="utf-8")


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    with atomic_file(path, "w") as fh:
        fh.write(text)
    return Path(path)


def save_figure_atomic(fig, path: str | os.PathLike, **savefig_kwargs) -> Path:
    """``fig.savefig`` to ``path`` atomically (PNG unless ``format`` says otherwise)."""
    savefig_kwargs.setdefault("format", "png")
    with atomic_file(path, "wb") as fh:
        fig.savefig(fh, **savefig_kwargs)
    return Path(path)
