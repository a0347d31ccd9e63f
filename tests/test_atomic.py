"""Atomic writes: whole or not at all, with an ordinary file's permissions."""

from __future__ import annotations

import os

import pytest

from glovesim.atomic import atomic_path, atomic_write


def test_file_appears_whole(tmp_path):
    target = tmp_path / "sub" / "out.txt"
    with atomic_write(target) as handle:
        handle.write("hello\n")
        assert not target.exists()
    assert target.read_text() == "hello\n"
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.txt"]


def test_failure_leaves_the_old_file(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target) as handle:
        handle.write("new")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_permissions_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "a.png") as tmp:
            tmp.write_bytes(b"x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.png").stat().st_mode & 0o777 == 0o644


def test_a_replaced_file_keeps_its_mode(tmp_path):
    target = tmp_path / "secret.json"
    target.write_text("old")
    target.chmod(0o600)
    with atomic_write(target) as handle:
        handle.write("new")
    assert target.read_text() == "new"
    assert target.stat().st_mode & 0o777 == 0o600


def test_a_symlink_is_followed_and_kept(tmp_path):
    real = tmp_path / "data" / "real.csv"
    real.parent.mkdir()
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    with atomic_write(link) as handle:
        handle.write("new")
    assert link.is_symlink() and real.read_text() == "new"
    assert sorted(p.name for p in real.parent.iterdir()) == ["real.csv"]


def test_devices_and_fifos_are_written_through(tmp_path, monkeypatch):
    import stat
    import tempfile
    import threading

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    with atomic_write("/dev/null") as handle:
        handle.write("gone")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_text()))
    reader.start()
    with atomic_path(fifo) as tmp:
        tmp.write_text("through the pipe")
    reader.join(timeout=10)
    assert received == ["through the pipe"] and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert not list((tmp_path / "tmp").iterdir())


def test_unwritable_places_are_one_line_errors(tmp_path):
    from glovesim.errors import OutputError

    with pytest.raises(OutputError, match="is a directory"), atomic_write(tmp_path):
        pass
    with pytest.raises(OutputError, match="cannot write"), atomic_write("/proc/x.csv"):
        pass


def test_a_long_name_gets_a_legal_temporary_name(tmp_path):
    target = tmp_path / ("n" * 250 + ".csv")
    with atomic_write(target) as handle:
        handle.write("x")
    assert target.read_text() == "x"


def test_a_live_file_takes_its_name_only_when_published(tmp_path):
    from glovesim.atomic import live_file

    target = tmp_path / "s.csv"
    target.write_text("good")
    with live_file(target) as live:
        live.write_line("header")
    assert target.read_text() == "good" and [p.name for p in tmp_path.iterdir()] == ["s.csv"]
    with live_file(target) as live:
        live.write_line("header")
        live.write_line("frame")
        live.publish()
        live.write_line("frame 2")
        assert target.read_text() == "header\nframe\nframe 2\n"
    assert [p.name for p in tmp_path.iterdir()] == ["s.csv"]


def test_a_descriptor_name_writes_into_that_descriptor(tmp_path):
    """`-o /dev/fd/N` (or /dev/stdout redirected to a file) appends to the open descriptor
    instead of reopening, and so truncating, the file behind it."""
    target = tmp_path / "shell.txt"
    with open(target, "w") as shell:
        shell.write("before\n")
        shell.flush()
        with atomic_write(f"/dev/fd/{shell.fileno()}") as handle:
            handle.write("data\n")
        shell.write("after\n")
    assert target.read_text() == "before\ndata\nafter\n"
