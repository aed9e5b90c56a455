"""Hostile input (issue 12): one regression per class of attack or failure. The rule: exit 0, or exit 2
with one line naming what and why; no traceback; nothing written outside what the user asked for;
nothing left running. Probes that could blow memory run in a subprocess under a 4 GB address-space
limit."""
import errno
import os
import stat
import subprocess

import pytest

from slosh_pin import SloshModelError, files


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.fixture
def tiny_fs(tmp_path):
    """A 64 KiB tmpfs (a full disk after 64 KiB); skipped where mount is not permitted."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=False)


# --- files.py: the one safe writer (findings 1, 7, 10) ---------------------------------------------

def test_write_replaces_atomically_and_leaves_no_temp(tmp_path):
    p = tmp_path / "out.csv"
    p.write_text("old")
    files.write_text(p, "new\n", label="--out")
    assert p.read_text() == "new\n"
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~_umask()
    assert _leftovers(tmp_path) == []


def _umask():
    m = os.umask(0o22)
    os.umask(m)
    return m


def test_symlink_final_name_refused_and_target_untouched(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    link = tmp_path / "sweep_rpm.csv"
    link.symlink_to(victim)
    with pytest.raises(SloshModelError, match=r"sweep_rpm.csv: is a symbolic link; refusing"):
        files.write_text(link, "x", label="--out")
    assert victim.read_text() == "precious" and link.is_symlink()


def test_planted_links_in_the_folder_are_not_followed(tmp_path):
    """The temporary name is unpredictable and opened O_EXCL: links planted under every fixed name
    the old code used are left alone."""
    victim = tmp_path / "victim"
    victim.write_text("precious")
    for name in (".sweep_rpm.csv.tmp", ".sweep_rpm.tmp.png", f".v.html.tmp{os.getpid()}"):
        (tmp_path / name).symlink_to(victim)
    files.write_text(tmp_path / "sweep_rpm.csv", "rows\n")
    assert victim.read_text() == "precious"
    assert (tmp_path / "sweep_rpm.csv").read_text() == "rows\n"
    assert not (tmp_path / "sweep_rpm.csv").is_symlink()


@pytest.mark.parametrize("kind", ["fifo", "dir", "device"])
def test_non_regular_final_name_refused_without_opening(tmp_path, kind):
    """A FIFO is refused at once (opening it would block), a device or a directory is not replaced."""
    if kind == "fifo":
        p = tmp_path / "v.html"
        os.mkfifo(p)
        expect = "FIFO"
    elif kind == "dir":
        p = tmp_path / "v.html"
        p.mkdir()
        expect = "directory"
    else:
        p, expect = "/dev/null", "character device"
    with pytest.raises(SloshModelError, match=expect):
        files.write_text(p, "x", label="--html")
    assert not files.is_ours(p, b"x")
    if kind == "fifo":
        assert stat.S_ISFIFO(os.lstat(p).st_mode)


def test_is_ours_reads_only_regular_files(tmp_path):
    p = tmp_path / "report.md"
    p.write_text("<!-- marker -->\nbody")
    assert files.is_ours(p, b"<!-- marker -->")
    assert not files.is_ours(p, b"<!-- other -->")
    assert not files.is_ours(tmp_path / "missing", b"x")
    link = tmp_path / "link.md"
    link.symlink_to(p)
    assert not files.is_ours(link, b"<!-- marker -->")


@pytest.mark.parametrize("case", ["missing folder", "name too long", "proc", "folder is a file"])
def test_unwritable_targets_are_one_line_errors(tmp_path, case):
    p = {"missing folder": tmp_path / "no" / "such" / "x.csv",
         "name too long": tmp_path / ("m" * 300 + ".csv"),
         "proc": "/proc/x",
         "folder is a file": tmp_path / "f" / "x.csv"}[case]
    (tmp_path / "f").write_text("")
    with pytest.raises(SloshModelError) as e:
        files.write_text(p, "x", label="--out")
    msg = str(e.value)
    assert "\n" not in msg and str(p)[:40] in msg
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EIO])
def test_os_errors_while_writing_leave_nothing(tmp_path, monkeypatch, err):
    """Whatever the system refuses at the last moment (fsync reports a full disk...), the old file
    stays as it was and no temporary file is left."""
    p = tmp_path / "table.csv"
    p.write_text("old")

    def refuse(fd):
        raise OSError(err, os.strerror(err))
    monkeypatch.setattr(os, "fsync", refuse)
    with pytest.raises(SloshModelError, match=os.strerror(err)):
        files.write_text(p, "new" * 1000, label="--out")
    assert p.read_text() == "old" and _leftovers(tmp_path) == []


def test_batch_is_all_or_nothing(tmp_path):
    """An exception while producing the second file replaces neither."""
    a, b = tmp_path / "a.csv", tmp_path / "b.png"
    a.write_text("old a")
    with pytest.raises(RuntimeError):
        with files.Batch("--out") as batch:
            batch.open(a).write("new a")
            batch.open(b, "wb").write(b"\x89PNG")
            raise RuntimeError("plot failed")
    assert a.read_text() == "old a" and not b.exists() and _leftovers(tmp_path) == []


def test_full_disk_is_one_line_and_leaves_nothing(tiny_fs):
    with pytest.raises(SloshModelError, match="No space left on device"):
        files.write_bytes(tiny_fs / "v.html", b"x" * 200_000, label="--html")
    assert list(tiny_fs.iterdir()) == []


def test_read_only_fs_is_one_line(tiny_fs):
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_fs)], check=True)
    with pytest.raises(SloshModelError, match="read-only|Read-only"):
        files.write_text(tiny_fs / "v.html", "x", label="--html")
