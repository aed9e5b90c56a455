"""Hostile input (issue 12): one regression per class of attack or failure. The rule: exit 0, or exit 2
with one line naming what and why; no traceback; nothing written outside what the user asked for;
nothing left running. Probes that could blow memory run in a subprocess under a 4 GB address-space
limit."""
import base64
import errno
import io
import json
import math
import os
import pickle
import re
import resource
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
import slosh_pin.bundled
from slosh_pin import SloshModelError, budget, files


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


# --- running the command line as a hostile user would ----------------------------------------------

AS_LIMIT = 4 * 2 ** 30
_MAIN = "import sys; from slosh_pin.cli import main; sys.exit(main(sys.argv[1:]))"


def _limit_as():
    resource.setrlimit(resource.RLIMIT_AS, (AS_LIMIT, AS_LIMIT))


def cli(*args, cwd=None, env=None, timeout=120, limit=True):
    """slosh-pin in a subprocess (under a 4 GB address-space limit unless limit=False)."""
    return subprocess.run([sys.executable, "-c", _MAIN, *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env={**os.environ, **(env or {})},
                          preexec_fn=_limit_as if limit else None)


def one_line_error(r, *expect):
    """Exit 2, one line on stderr naming what and why, no traceback."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr[-2000:])
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    for part in expect:
        assert part in lines[0], (part, lines[0])
    return lines[0]


def stack(n: int, mass="1") -> str:
    """A core with ``n`` small pendulums (an extreme but valid stack)."""
    parts = ['<robot name="many"><link name="core"><inertial><mass value="3000"/>'
             '<inertia ixx="1800" iyy="1800" izz="600"/></inertial></link>']
    for i in range(n):
        parts.append(f'<link name="b{i}"><inertial><origin xyz="0 0 -0.1"/><mass value="{mass}"/>'
                     '<inertia ixx="0.001" iyy="0.001" izz="0.001"/></inertial></link>'
                     f'<joint name="j{i}" type="floating"><parent link="core"/><child link="b{i}"/>'
                     f'<origin xyz="0 0 {0.5 + 0.001 * i:.4f}"/></joint>'
                     f'<slosh joint="j{i}" model="pendulum" stiffness="50" damping="1"/>')
    return "".join(parts) + "</robot>"


# --- finding 3: memory estimated from nv before Pinocchio allocates ------------------------------

def test_memory_estimate_matches_pinocchio():
    """The estimate bounds what Pinocchio's Data really takes (RSS of createData), within 2x."""
    code = ("import os, pinocchio as pin, slosh_pin as sp\n"
            "def rss(): return int(open('/proc/self/statm').read().split()[1]) * os.sysconf('SC_PAGE_SIZE')\n"
            "m = pin.Model(); r = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), 'r')\n"
            "for i in range(40): m.addJoint(r, pin.JointModelSpherical(), pin.SE3.Identity(), f'j{i}')\n"
            "a = rss(); d = m.createData(); print(m.nv, rss() - a)\n")
    nv, used = map(int, subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                       check=True).stdout.split())
    per_data = budget.model_bytes(nv) / budget.DATA_COPIES
    assert nv == 126 and 0.8 * per_data < used <= per_data


def test_huge_stack_refused_before_allocating(tmp_path):
    """300 slosh bodies (54 GB of Pinocchio data) are refused at load, under a 4 GB address space,
    with the estimate; the limit can be lowered by the environment."""
    big = tmp_path / "many.urdf"
    big.write_text(stack(300))
    one_line_error(cli("timeconst", big), "300 slosh bodies", "nv = 906", "needs about 53.5 GB",
                   "memory limit")
    small = tmp_path / "few.urdf"
    small.write_text(stack(20))
    with pytest.raises(SloshModelError, match=r"20 slosh bodies .* above the memory limit 1e\+03 B|memory limit 1"):
        os.environ[budget.ENV] = "1K"
        try:
            sp.load(small)
        finally:
            del os.environ[budget.ENV]
    # view holds about four Data (measured 3.7), so it checks again: 20 bodies are 21 MB for
    # timeconst, 41 MB for view
    lim = {budget.ENV: "30M"}
    assert cli("timeconst", small, env=lim).returncode == 0
    one_line_error(cli("view", small, "--html", tmp_path / "v.html", env=lim), "(4 x 36 B x nv^3)",
                   "needs about 41.4 MB", "set by SLOSH_PIN_MEMORY_LIMIT")
    with pytest.raises(SloshModelError, match=budget.ENV):
        os.environ[budget.ENV] = "lots"
        try:
            budget.memory_limit()
        finally:
            del os.environ[budget.ENV]


# --- finding 5: parse time bounded -----------------------------------------------------------------

def test_huge_attribute_refused_quickly(tmp_path):
    """A 7 MB attribute is refused after one linear parse (expat fed in pieces is quadratic here)."""
    p = tmp_path / "long.urdf"
    p.write_text(f'<robot name="{"a" * (7 * 2 ** 20)}"><link name="core"/></robot>')
    t0 = time.perf_counter()
    with pytest.raises(SloshModelError, match=r"<robot name=...>: value of 7340032 characters"):
        sp.load(p)
    assert time.perf_counter() - t0 < 5  # a generous bound on a probe that took 2.6 s per 16 MB before


def test_huge_file_refused_unread(tmp_path):
    p = tmp_path / "sparse.urdf"
    with open(p, "wb") as f:
        f.truncate(200 * 2 ** 20)  # 200 MB, sparse: refused from its size, never read
    with pytest.raises(SloshModelError, match=r"209715200 bytes, larger than the 8388608"):
        sp.load(p)


# --- finding 9: one number syntax, the one Pinocchio's parser reads too ----------------------------

def _pinocchio_mass(path):
    return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()).inertias[1].mass


@pytest.mark.parametrize("text", ["145", "1.45e2", "+145", "145.", "0145", "&#49;45", "14.5E+1"])
def test_numbers_both_parsers_read_agree(tmp_path, text):
    p = tmp_path / "m.urdf"
    p.write_text(stack(1).replace('<mass value="3000"/>', f'<mass value="{text}"/>'))
    assert sp.load(p).model.inertias[1].mass == _pinocchio_mass(p) == 145.0


@pytest.mark.parametrize("text", ["١٤٥", "1_45", "0x91", "&#1633;&#1636;&#1637;", "145 ", "１４５", "1e400"])
def test_numbers_pinocchio_rejects_are_refused(tmp_path, text):
    p = tmp_path / "m.urdf"
    p.write_text(stack(1).replace('<mass value="3000"/>', f'<mass value="{text}"/>'))
    with pytest.raises(SloshModelError, match=r"link 'core' <inertial> mass=.*(not a number|not finite)"):
        sp.load(p)
    assert _pinocchio_mass(p) != 145.0  # Pinocchio's parser drops it (logs an error, mass 0)


@pytest.mark.parametrize("option, text", [("--rpm", "1_45"), ("--rpm", "\u0661\u0664\u0665"),
                                          ("--rpm", "\uff16\uff10"), ("--nutation-deg", "1_0")])
def test_command_line_numbers_use_the_same_syntax(option, text):
    """float() takes '1_45' and other scripts' digits; the command line reads only the URDF's syntax."""
    one_line_error(cli("timeconst", "triana_slug", "--method", "simulate", option, text), option, text)


def test_slosh_parameters_use_the_same_syntax(tmp_path):
    p = tmp_path / "m.urdf"
    p.write_text(stack(1).replace('damping="1"', 'damping="1_0"'))
    with pytest.raises(SloshModelError, match=r"damping='1_0': not a number"):
        sp.load(p)
    with pytest.raises(SloshModelError, match="not a number"):
        sp.load("triana_pendulum").with_params(tank_pivot_damping="٤")


@pytest.mark.parametrize("where", ["mass", "box"])
def test_overflowing_numbers_are_one_line(tmp_path, where):
    """1e308 in a mass or a <box size> (the viewer's geometry): a SloshModelError, no LinAlgError."""
    src = (Path(sp.bundled.__file__).parent / "triana_pendulum.urdf").read_text()
    bad = (src.replace('<mass value="49.44"/>', '<mass value="1e308"/>') if where == "mass"
           else src.replace('box size="0.8 0.04 0.6"', 'box size="1e308 0.04 0.6"'))
    p = tmp_path / "m.urdf"
    p.write_text(bad)
    r = cli("view", p, "--html", tmp_path / "v.html", "--duration", "5")
    one_line_error(r, str(p))
    assert not (tmp_path / "v.html").exists()


# --- finding 8: crafted history files are checked from their headers before loading ----------------

def _history(n=10, nj=1, **override):
    rng = np.random.default_rng(0)
    kw = dict(t=np.linspace(0, 1, n), nutation=rng.random(n), spin_rate=rng.random(n), energy=rng.random(n),
              momentum=rng.random((n, 3)), linear_momentum=rng.random((n, 3)),
              joint_angles=rng.random((n, nj, 3)), joint_rates=rng.random((n, nj, 3)),
              q=rng.random((n, 7 + 4 * nj)), v=rng.random((n, 6 + 3 * nj)), spin_axis=np.array([0, 0, 1.0]),
              joint_names=tuple(f"j{i}" for i in range(nj)), model="m", source="m.urdf", w=6.28, dt=0.01,
              integrator="rkmk4")
    kw.update(override)
    return sp.History(**kw)


def _npz_with(path, hist, name, member: bytes, compress=zipfile.ZIP_DEFLATED):
    """``hist`` saved, then member ``name`` replaced by the raw bytes ``member``."""
    hist.save(path)
    with zipfile.ZipFile(path) as z:
        others = {i.filename: z.read(i) for i in z.infolist() if i.filename != f"{name}.npy"}
    with zipfile.ZipFile(path, "w", compress) as z:
        for fn, data in others.items():
            z.writestr(fn, data)
        z.writestr(f"{name}.npy", member)


def _npy_header(shape, dtype="<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False, "shape": shape})
    return buf.getvalue()


def test_history_round_trip_and_checks(tmp_path):
    h = _history()
    h.save(tmp_path / "h")  # numpy's rule: .npz appended
    back = sp.History.load(tmp_path / "h.npz")
    assert np.array_equal(back.q, h.q) and back.joint_names == h.joint_names and back.w == h.w


HISTORY_ATTACKS = {
    "header claims 7 PiB": lambda p: _npz_with(p, _history(), "q", _npy_header((10, 7 * 2 ** 50 // 80))),
    "array-valued w": lambda p: _history(w=np.array([1.0, 2.0])).save(p),
    "object dtype": lambda p: _npz_with(p, _history(), "t", _npy_header((10,), "|O")),
    "shapes disagree": lambda p: _history(nutation=np.zeros(11)).save(p),
    "missing field": lambda p: np.savez(p, t=np.zeros(3)),
    "not a zip": lambda p: p.write_bytes(b"\x93NUMPY" + b"\0" * 200),
}


@pytest.mark.parametrize("attack", list(HISTORY_ATTACKS))
def test_crafted_history_refused_from_headers(tmp_path, attack):
    p = tmp_path / "h.npz"
    HISTORY_ATTACKS[attack](p)
    r = cli("view", "triana_pendulum", "--history", p, "--html", tmp_path / "v.html")
    one_line_error(r, str(p))
    assert not (tmp_path / "v.html").exists()


def test_zip_bomb_history_refused_unread(tmp_path):
    """300 MB of zeros compressed 1000x into 0.3 MB: refused from the zip directory, under 4 GB."""
    p = tmp_path / "bomb.npz"
    n, k = 10, 300 * 2 ** 20 // 80
    _history(n=n).save(p)
    with zipfile.ZipFile(p) as z:
        others = {i.filename: z.read(i) for i in z.infolist() if i.filename != "q.npy"}
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as z:
        for fn, data in others.items():
            z.writestr(fn, data)
        with z.open("q.npy", "w", force_zip64=True) as f:
            f.write(_npy_header((n, k)))
            for _ in range(n * k * 8 // 2 ** 20):
                f.write(bytes(2 ** 20))
    assert p.stat().st_size < 2 ** 20
    one_line_error(cli("view", "triana_pendulum", "--history", p, "--html", tmp_path / "v.html"),
                   "compressed", "not sampled data")


# --- findings 2, 6, 7, 10 in view: what a page carries, how long it runs, where it is written ------

TRIANA = Path(sp.bundled.__file__).parent / "triana_pendulum.urdf"
PNG = b"\x89PNG\r\n\x1a\n" + bytes(64)
DAE = """<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
<library_images><image id="tex"><init_from>TEXTURE</init_from></image></library_images>
<library_geometries><geometry id="g"><mesh>
<source id="p"><float_array id="pa" count="9">0 0 0 1 0 0 0 1 0</float_array><technique_common>
<accessor source="#pa" count="3" stride="3"><param name="X" type="float"/><param name="Y" type="float"/>
<param name="Z" type="float"/></accessor></technique_common></source>
<vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
<triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2</p></triangles>
</mesh></geometry></library_geometries>
<library_visual_scenes><visual_scene id="s"><node id="n"><instance_geometry url="#g"/></node>
</visual_scene></library_visual_scenes><scene><instance_visual_scene url="#s"/></scene></COLLADA>"""


def _with_mesh(folder: Path, mesh: str) -> Path:
    """The Triana model in ``folder`` with its solar panel drawn by ``mesh``."""
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "m.urdf"
    p.write_text(TRIANA.read_text().replace('<geometry><box size="0.8 0.04 0.6"/></geometry>',
                                            f'<geometry><mesh filename="{mesh}"/></geometry>'))
    return p


def _page_bytes(page: Path) -> bytes:
    """Every command a page replays, decoded (the page stores them as base64 msgpack)."""
    cmds = json.loads(re.search(r"var cmds = (\[.*?\]);", page.read_text()).group(1))
    return b"".join(base64.b64decode(c) for c in cmds)


def test_page_embeds_only_files_from_the_model_folder(tmp_path):
    secret = tmp_path / "elsewhere" / "secret.obj"
    secret.parent.mkdir()
    secret.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n# SECRET-TOKEN\n")
    page = tmp_path / "v.html"
    urdf = _with_mesh(tmp_path / "model", str(secret))
    one_line_error(cli("view", urdf, "--html", page, "--duration", "2"), str(secret), "outside the model's folder")
    (tmp_path / "model" / "link.obj").symlink_to(secret)  # a link inside the folder is resolved first
    one_line_error(cli("view", _with_mesh(tmp_path / "model", "link.obj"), "--html", page, "--duration", "2"),
                   "outside")
    assert not page.exists()
    r = cli("view", urdf, "--html", page, "--duration", "2", "--mesh-dir", secret.parent)
    assert r.returncode == 0, r.stderr
    assert b"SECRET-TOKEN" in _page_bytes(page)  # named by the user: embedded as before
    dae = tmp_path / "model" / "panel.dae"
    (tmp_path / "model" / "skin.png").write_bytes(PNG)
    dae.write_text(DAE.replace("TEXTURE", "skin.png"))
    r = cli("view", _with_mesh(tmp_path / "model", "panel.dae"), "--html", page, "--duration", "2", "--force")
    assert r.returncode == 0, r.stderr
    assert base64.b64encode(PNG) in _page_bytes(page)


@pytest.mark.parametrize("texture", ["/etc/passwd", "../elsewhere/notes.png", "fake.png"])
def test_collada_textures_outside_or_not_images_refused(tmp_path, texture):
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "notes.png").write_bytes(PNG)
    (tmp_path / "model").mkdir()
    (tmp_path / "model" / "fake.png").write_text("root:x:0:0:root:/root:/bin/bash\n")
    (tmp_path / "model" / "panel.dae").write_text(DAE.replace("TEXTURE", texture))
    page = tmp_path / "v.html"
    r = cli("view", _with_mesh(tmp_path / "model", "panel.dae"), "--html", page, "--duration", "2")
    one_line_error(r, texture, "not an image" if texture == "fake.png" else "outside")
    assert not page.exists()


def test_view_duration_bounded(tmp_path):
    r = cli("view", "triana_pendulum", "--html", tmp_path / "v.html", "--duration", "1e6", timeout=30)
    one_line_error(r, "--duration 1e+06 s", "4e+07 integrator steps", "about 5.56 h")


@pytest.mark.parametrize("kind", ["fifo", "device", "symlink"])
def test_view_never_replaces_special_files(tmp_path, kind):
    """--html at a FIFO returns at once (it used to block reading it); --force replaces only a regular
    file, never a FIFO, a device or a symlink's target."""
    victim = tmp_path / "victim"
    victim.write_text("precious")
    target = {"fifo": tmp_path / "f.html", "device": Path("/dev/null"), "symlink": tmp_path / "l.html"}[kind]
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "symlink":
        target.symlink_to(victim)
    for force in ((), ("--force",)):
        r = cli("view", "triana_pendulum", "--html", target, "--duration", "2", *force, timeout=60)
        one_line_error(r, str(target), "refusing")
    assert victim.read_text() == "precious"
    assert kind != "fifo" or stat.S_ISFIFO(os.lstat(target).st_mode)
    assert kind != "device" or stat.S_ISCHR(os.lstat(target).st_mode)


def test_view_on_a_full_disk_leaves_nothing(tiny_fs):
    r = cli("view", "triana_pendulum", "--html", tiny_fs / "v.html", "--duration", "5")
    one_line_error(r, "--html", "No space left on device")
    assert list(tiny_fs.iterdir()) == []


# --- findings 1, 7, 11 in the other commands -------------------------------------------------------

def test_sweep_follows_no_planted_link(tmp_path):
    """Links planted at the old fixed scratch names are left alone; a link at the final name is
    refused (before the sweep runs); nothing outside --out changes."""
    out, victim = tmp_path / "out", tmp_path / "victim"
    out.mkdir()
    victim.write_text("precious")
    for name in (".sweep_rpm.csv.tmp", ".sweep_rpm.tmp.png"):
        (out / name).symlink_to(victim)
    r = cli("sweep", "triana_pendulum", "--vary", "rpm", "--values", "50,60", "--out", out)
    assert r.returncode == 0, r.stderr
    assert victim.read_text() == "precious" and (out / "sweep_rpm.csv").is_file()
    assert not (out / "sweep_rpm.csv").is_symlink() and _leftovers(out) == [".sweep_rpm.csv.tmp"]  # ours: gone
    (out / "sweep_rpm.png").unlink()
    (out / "sweep_rpm.png").symlink_to(victim)
    one_line_error(cli("sweep", "triana_pendulum", "--vary", "rpm", "--values", "50,60", "--out", out),
                   "sweep_rpm.png: is a symbolic link")
    assert victim.read_text() == "precious"


@pytest.mark.parametrize("where", ["/proc/x", "missing/dir/v.html", "m" * 300 + ".html", "/dev/full"])
def test_write_failures_are_one_line(tmp_path, where):
    """--out and --html that cannot be written: exit 2, one line naming the path and the reason, and
    no file left behind."""
    target = where if where.startswith("/") else tmp_path / where
    if where.endswith(".html") or where == "/dev/full":
        r = cli("view", "triana_pendulum", "--html", target, "--duration", "2", "--force")
    else:
        r = cli("sweep", "triana_pendulum", "--vary", "rpm", "--values", "60", "--out", target)
    one_line_error(r, str(target)[:60])
    assert [p.name for p in tmp_path.iterdir()] == []


def test_rigid_stack_has_no_time_constant(tmp_path):
    p = tmp_path / "rigid.urdf"
    p.write_text('<robot name="rigid"><link name="core"><inertial><mass value="3000"/>'
                 '<inertia ixx="1800" iyy="1800" izz="600"/></inertial></link></robot>')
    for extra in ((), ("--json",)):
        one_line_error(cli("timeconst", p, *extra), "no slosh body: no time constant")


def test_json_is_valid_and_a_closed_pipe_is_quiet(tmp_path):
    r = cli("timeconst", "triana_pendulum", "--json")
    assert json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"invalid JSON constant {c}"))
    code = f"{_MAIN.replace('sys.argv[1:]', repr(['timeconst', 'triana_pendulum', '--json']))}"
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # as `| head -c0` does
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 0 and err == "", err


def _undamped_growth_stack(tmp_path):
    """An independent review's random stack (seed 323 of its generator): three undamped pendulums, two
    of them unsprung, on a prolate core. Spun at 21.418... rpm its nutation mode grows without any
    damper (a conservative instability: an undamped slosh mode coupled to it), linear tau = 26.25 s."""
    from slosh_pin import builder
    tanks = [builder.Pendulum(f"p{i}", f"b{i}", pivot, (0, 0, -arm), mass, (0.1, 0.1, 0.05), (k, k, k),
                              (0.0, 0.0, 0.0))
             for i, (pivot, arm, mass, k) in enumerate((
                 ((0.397403204144, -0.670129015014, 0.388783553239), 0.298075810755, 62.6036222874, 0.0),
                 ((0.0818155601568, -0.0239301109343, -0.0894504470254), 0.208398209968, 55.6479754178,
                  8.9324571986),
                 ((0.0136664697193, 0.0442478966881, -0.676293538697), 0.222642645733, 44.4442105685, 0.0)))]
    core = builder.RigidPart("core", 900.0, (0, 0, 0), (588.596302453, 583.719926928, 246.94463142))
    path = tmp_path / "undamped_growth.urdf"
    path.write_text(builder.write_urdf("k323", core, tanks))
    return sp.load(path)


def test_a_simulated_time_constant_with_no_linear_growth_is_refused(tmp_path, triana_pendulum):
    """Where the linearisation's growth rate is zero within its rounding bound (a rigid core; every
    damping zero; a damper only on the axis a pendulum on the spin axis does not swing about), there is
    no growth to fit: the simulation is refused up front with that reason (it used to run 600 s and
    report tau = -2e12 +/- 3e12 s, or 4.7e9 +/- 1.1e8 s, advising a longer run: independent reviews), and
    --method both keeps the linear answer with the reason as its warning. A stack that grows without
    any damper (the review's conservative instability) still runs, and agrees with linear."""
    from slosh_pin import builder
    from slosh_pin.timeconst import NoGrowthToFit, time_constants
    core = builder.RigidPart("core", 500.0, (0, 0, 0), (300.0, 300.0, 200.0))
    rigid, dead = tmp_path / "rigid.urdf", tmp_path / "dead.urdf"
    rigid.write_text(builder.write_urdf("rigid", core, []))
    dead.write_text(builder.write_urdf("dead", core, [builder.Pendulum(
        "p0", "b0", (0, 0, 0.3), (0, 0, -0.2), 20.0, (0.1, 0.1, 0.05), (10.0, 10.0, 0.0), (0.0, 0.0, 5.0))]))
    for sm in (sp.load(rigid), triana_pendulum.with_params(tank_pivot_damping=0.0), sp.load(dead)):
        lin = sp.time_constant(sm, 60.0, "linear")
        assert lin.tau_s == math.inf or lin.tau_err_s > abs(lin.tau_s) > 1e12
        with pytest.raises(NoGrowthToFit, match="zero within its rounding bound") as e:
            sp.time_constant(sm, 60.0, "simulate")
        assert sm.source in str(e.value) and isinstance(e.value, sp.SloshModelError)
        again = pickle.loads(pickle.dumps(e.value))  # (studies' worker processes send errors back)
        assert str(again) == str(e.value) and again.reason == e.value.reason
        both = time_constants(sm, 60.0, "both")
        assert [r.method for r in both] == ["linear"] and "no growth to fit" in both[0].warning
    sm, rpm = _undamped_growth_stack(tmp_path), 21.418184439613032
    lin, sim = sp.time_constant(sm, rpm, "linear"), sp.time_constant(sm, rpm, "simulate")
    assert not any(j.damping != (0.0, 0.0, 0.0) for j in sm.slosh)
    assert 0 < lin.tau_s < 100 and abs(sim.tau_s - lin.tau_s) <= 2 * sim.tau_err_s
    assert math.isfinite(sp.time_constant(triana_pendulum, 60.0, "simulate").tau_s)
