"""Artefacts are written atomically: a failed write leaves the previous file intact and no temp file behind."""

import pytest

from spot_vapor.core.atomic import atomic_file, write_text_atomic


def test_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "model.txt"
    write_text_atomic(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_file(target, "w") as fh:
            fh.write("half of the new")
            raise RuntimeError("crash mid-write")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["model.txt"]


def test_written_file_is_readable_by_others(tmp_path):
    target = write_text_atomic(tmp_path / "sub" / "table.md", "x")
    assert target.read_text() == "x"
    assert target.stat().st_mode & 0o044  # not mkstemp's private 0600


def test_the_temp_files_of_killed_writes_are_removed_at_the_next_write(tmp_path):
    """A process killed mid-write (SIGKILL: no cleanup) leaves its temp file; the next save of that target removes
    the stale ones, not a recent one (a write in progress), nor those of other targets."""
    import os
    import time

    from spot_vapor.core.atomic import STALE_TEMP_S
    from spot_vapor.models.checkpoint import atomic_torch_save

    old = time.time() - STALE_TEMP_S - 5
    names = {".checkpoint.pt.k1ll3d.tmp": old, ".checkpoint.pt.0ld.tmp": old, ".checkpoint.pt.n0w.tmp": None,
             ".model.pt.0ld.tmp": old}
    for name, mtime in names.items():
        (tmp_path / name).write_bytes(b"half a checkpoint")
        if mtime is not None:
            os.utime(tmp_path / name, (mtime, mtime))
    atomic_torch_save({"format": "x"}, tmp_path / "checkpoint.pt")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".checkpoint.pt.n0w.tmp", ".model.pt.0ld.tmp",
                                                          "checkpoint.pt"]


def test_open_append_cuts_a_torn_last_line(tmp_path):
    from spot_vapor.core.atomic import open_append

    path = tmp_path / "rows.jsonl"
    for text, kept in (('{"a": 1}\n{"a": 2', '{"a": 1}\n'), ('{"a": 1}\n', '{"a": 1}\n'), ('{"a', ''),
                       ("x" * 200_000 + '\n{"b"', "x" * 200_000 + "\n")):
        path.write_text(text)
        with open_append(path) as fh:
            fh.write('{"c": 3}\n')
        assert path.read_text() == kept + '{"c": 3}\n'
    with open_append(tmp_path / "new.jsonl") as fh:
        fh.write("1\n")
    assert (tmp_path / "new.jsonl").read_text() == "1\n"
