"""The meshcat viewer (slosh_pin.viz): what it sends is the simulation, and the overlays are physics.

Short runs (tens of seconds simulated) with a small nutation, magnified where a picture needs it.
"""
import base64
import math
import re
import socket
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin.cli import main
from slosh_pin.viz import animate, page, scene
from slosh_pin.viz.command import probe_server, simulate_for_view

meshcat = pytest.importorskip("meshcat")
umsgpack = pytest.importorskip("umsgpack")


@pytest.fixture(scope="module")
def pendulum_run(triana_pendulum):
    """20 s of the Triana pendulum model at 60 rpm from 2 deg, sampled 8 times per spin exactly."""
    return triana_pendulum, simulate_for_view(triana_pendulum, 60.0, 2.0, 20.0)


def _record(stage, hist, **kw):
    win = page.StaticWindow()
    vis = meshcat.Visualizer(window=win)
    shown = animate.show(vis, stage, hist, **kw)
    return win, shown


def _animation(win):
    """{path: {track name: [(time s, value)]}} of the recorded set_animation command."""
    (blob,) = [b for b in win.commands() if umsgpack.unpackb(b)["type"] == "set_animation"]
    out = {}
    for entry in umsgpack.unpackb(blob)["animations"]:
        clip = entry["clip"]
        tracks = {t["name"]: [(k["time"] / clip["fps"], k["value"]) for k in t["keys"]] for t in clip["tracks"]}
        out[entry["path"]] = tracks
    return out


def _se3(position, quat_xyzw):
    return pin.SE3(pin.Quaternion(np.asarray(quat_xyzw, float)).toRotationMatrix(), np.asarray(position, float))


def _independent_pose(sm, geom_obj, q):
    """World pose of a visual from q by hand (free-flyer pose, joint placement, joint quaternion), not
    by forward kinematics."""
    root = pin.XYZQUATToSE3(q[:7])
    jid = geom_obj.parentJoint
    if jid == 1:
        return root * geom_obj.placement
    sj = next(j for j in sm.slosh if j.joint_id == jid)
    rot = pin.Quaternion(q[sj.idx_q:sj.idx_q + 4]).normalized().toRotationMatrix()
    return root * sm.model.jointPlacements[jid] * pin.SE3(rot, np.zeros(3)) * geom_obj.placement


def test_frames_sent_are_the_simulation_states(pendulum_run):
    """Every keyframe meshcat receives for a core or pendulum visual is that body's pose in the
    recorded state at that sample time (playback time = (t - t0) / speed)."""
    sm, hist = pendulum_run
    stage = scene.Stage(sm)
    win, shown = _record(stage, hist, speed=2.0)
    anim = _animation(win)
    assert len(shown.frames) >= 20
    assert all(fr.index >= 0 for fr in shown.frames)  # real samples, not interpolations
    bodies = {o.name: o for o in stage.geom.geometryObjects}
    assert {"core_0", "core_1", "core_2", "pendulum_0", "tank_pivot_arm"} <= set(bodies)
    worst = 0.0
    for name, obj in bodies.items():
        tracks = anim["/meshcat/" + shown.geometry_paths[name]]
        pos, quat = tracks[".position"], tracks[".quaternion"]
        assert len(pos) == len(shown.frames)
        for fr, (tp, p), (_, qv) in zip(shown.frames, pos, quat):
            assert tp == pytest.approx((hist.t[fr.index] - hist.t[0]) / 2.0, abs=1e-9)
            want = _independent_pose(sm, obj, hist.q[fr.index])
            got = _se3(p, qv)
            worst = max(worst, np.linalg.norm(pin.log6(want.actInv(got)).vector))
    assert worst < 1e-6
    # and the pendulum really moves relative to the core (the picture would show it)
    swing = [np.linalg.norm(pin.log3(pin.Quaternion(q[7:11]).toRotationMatrix())) for q in hist.q]
    assert max(swing) > 1e-4


def test_overlays_momentum_fixed_in_world_spin_axis_fixed_in_body(pendulum_run):
    sm, hist = pendulum_run
    stage = scene.Stage(sm)
    win, shown = _record(stage, hist)
    anim = _animation(win)
    h_dirs = np.array([_se3(p, q).rotation[:, 2] for (_, p), (_, q) in
                       zip(anim["/meshcat/" + animate.MOMENTUM][".position"],
                           anim["/meshcat/" + animate.MOMENTUM][".quaternion"])])
    h_ref = hist.momentum[0] / np.linalg.norm(hist.momentum[0])
    assert np.abs(h_dirs - h_ref).max() < 1e-7           # inertially fixed, along H about the CM
    origins = np.array([p for _, p in anim["/meshcat/" + animate.MOMENTUM][".position"]])
    assert np.abs(origins - origins[0]).max() < 1e-6      # from the (fixed) system CM
    assert np.allclose(origins[0], sp.stack_axes(sm).com, atol=1e-6)
    spin_world = [_se3(p, q).rotation[:, 2] for (_, p), (_, q) in
                  zip(anim["/meshcat/" + animate.SPIN_AXIS][".position"],
                      anim["/meshcat/" + animate.SPIN_AXIS][".quaternion"])]
    for fr, s in zip(shown.frames, spin_world):
        root = pin.XYZQUATToSE3(hist.q[fr.index][:7])
        assert np.allclose(root.rotation.T @ s, hist.spin_axis, atol=1e-7)   # fixed in the body
        angle = math.atan2(np.linalg.norm(np.cross(s, h_ref)), s @ h_ref)
        assert angle == pytest.approx(hist.nutation[fr.index], rel=1e-5)     # the recorded nutation
    # the trace is the spin-axis tip at every sample: on the cone of the nutation angle about H
    rel = shown.trace - sp.stack_axes(sm).com
    cone = np.arctan2(np.linalg.norm(np.cross(rel, h_ref), axis=1), rel @ h_ref)
    assert np.allclose(cone, hist.nutation, rtol=1e-5)
    assert np.allclose(np.linalg.norm(rel, axis=1), stage.length, rtol=1e-6)


def test_exaggeration_magnifies_nutation_and_swing_only(pendulum_run):
    sm, hist = pendulum_run
    n = 7.0
    stage = scene.Stage(sm, exaggerate=n)
    plain = scene.Stage(sm)
    times = hist.t[::9]
    big, true = stage.frames(hist, times), plain.frames(hist, times)
    for b, t in zip(big, true):
        displayed = math.atan2(np.linalg.norm(np.cross(b.spin_axis, b.momentum)), b.spin_axis @ b.momentum)
        assert displayed == pytest.approx(n * t.nutation, rel=1e-9)
        assert b.nutation == t.nutation                     # the readout stays true
        # same plane (H, s): the spin phase of the cone is not changed
        assert abs(np.cross(t.momentum, t.true_spin_axis) @ b.spin_axis) < 1e-12
        # the core is turned rigidly about the CM: the CM does not move, distances are kept
        core_b, core_t = b.placements["core_0"], t.placements["core_0"]
        assert np.linalg.norm(core_b[:3, 3] - b.com) == pytest.approx(np.linalg.norm(core_t[:3, 3] - t.com))
    # pendulum swing: angle of the arm from its neutral direction (core frame) is n times the true one
    rng = np.random.default_rng(4)
    arm = np.array([0.0, 0.0, -1.0])
    for _ in range(20):
        rot = pin.exp3(rng.normal(scale=0.02, size=3))
        new = scene.swing_scaled(rot, arm, n)
        phi = math.acos(np.clip(arm @ rot @ arm, -1, 1))
        assert math.acos(np.clip(arm @ new @ arm, -1, 1)) == pytest.approx(n * phi, rel=1e-6)
        # twist about the arm unchanged: new = rot up to a swing
        assert np.allclose(scene.swing_scaled(new, arm, 1 / n), rot, atol=1e-12)
    with pytest.raises(sp.SloshModelError, match="exaggerate"):
        scene.Stage(sm, exaggerate=60.0).frames(hist, hist.t[-1:])  # 2 deg x 60 > 80 deg


def test_strobe_freezes_the_spin_faithful_shows_it(pendulum_run):
    """One frame per spin period: a body-fixed marker barely moves between frames (it turns 2 pi per
    body period up to O(theta)), while frames at 8 per spin show it going round."""
    sm, hist = pendulum_run
    stage = scene.Stage(sm)
    period = 2 * math.pi / hist.w
    ts = scene.frame_times(hist, 1.0, strobe=True)
    assert np.allclose(np.diff(ts), period)
    strobe = stage.frames(hist, ts)
    assert all(fr.index >= 0 for fr in strobe)   # the view simulation samples land on the periods
    faithful = stage.frames(hist, scene.frame_times(hist, 1.0, strobe=False))

    h = hist.momentum[0] / np.linalg.norm(hist.momentum[0])
    e1 = np.cross(h, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(h, e1)

    def phase_steps(frames):
        """Spin phase of the body about H (azimuth of the marker's transverse axis), per frame, deg."""
        x = np.array([fr.placements["spin_marker"][:3, 2] for fr in frames])  # the boom's own axis
        phase = np.unwrap(np.arctan2(x @ e2, x @ e1))
        return np.degrees(np.abs(np.diff(phase)))
    assert phase_steps(faithful).min() > 40.0      # 360 / 8 deg per sample: the spin goes round
    assert phase_steps(strobe).max() < 0.5         # frozen (2 pi per period up to O(theta^2))
    # in the page, each strobe frame is held until the next (no slerp across a spin period)
    win, shown = _record(stage, hist, speed=1.0, strobe=True)
    keys = _animation(win)["/meshcat/" + animate.SPIN_AXIS][".quaternion"]
    assert len(keys) == 2 * len(shown.frames) - 1
    for (ta, qa), (tb, qb) in zip(keys[0::2], keys[1::2]):
        assert qa == qb and 0 < tb - ta < 1.0
    # at high speed the strobe skips whole periods so as not to exceed the frame rate
    fast = scene.frame_times(hist, 60.0, strobe=True, fps=30.0)
    assert np.allclose(np.diff(fast), 2 * period)


def test_replayed_history_strobes_by_lie_group_interpolation(triana_slug, tmp_path):
    """A history from simulate() (samples not on spin-period multiples: a fixed dt that does not divide
    the sample interval) replays; strobe frames fall between samples and are pin.interpolate'd, close
    to the true state there."""
    hist = sp.simulate(triana_slug, 60.0, 2.0, duration=8.0, stop_growth=None, samples_per_spin=16, dt=0.011)
    path = tmp_path / "h.npz"
    hist.save(path)
    back = sp.History.load(path)
    stage = scene.Stage(triana_slug)
    frames = stage.frames(back, scene.frame_times(back, 1.0, strobe=True))
    assert any(fr.index < 0 for fr in frames)
    fine = sp.simulate(triana_slug, 60.0, 2.0, duration=8.0, stop_growth=None, samples_per_spin=64)
    for fr in frames:
        j = int(np.argmin(np.abs(fine.t - fr.t)))
        if abs(fine.t[j] - fr.t) < 0.01:
            s_true = pin.XYZQUATToSE3(fine.q[j][:7]).rotation @ fine.spin_axis
            assert np.linalg.norm(fr.true_spin_axis - s_true) < 2e-3


def test_default_visuals_match_the_inertia():
    """FUSE has no <visual>: the core is drawn as the uniform cylinder of its mass and moments, the
    slug as the sphere of its inertia (2/5 m r^2)."""
    sm = sp.load("fuse_prefire")
    geom = scene.visual_model(sm)
    objs = {o.name: o for o in geom.geometryObjects}
    core, slug = objs["core_default"].geometry, objs["slug_default"].geometry
    body = sm.model.inertias[1]
    m, i_ax, i_tr = body.mass, body.inertia[2, 2], body.inertia[0, 0]
    r, h = core.radius, 2 * core.halfLength
    assert m * r ** 2 / 2 == pytest.approx(i_ax, rel=1e-9)
    assert m * (3 * r ** 2 + h ** 2) / 12 == pytest.approx(i_tr, rel=1e-9)
    sb = sm.model.inertias[2]
    assert 0.4 * sb.mass * slug.radius ** 2 == pytest.approx(sb.inertia[0, 0], rel=1e-9)
    assert "spin_marker" in objs


def test_triana_visuals_come_from_the_urdf(triana_pendulum):
    """The URDF's <visual> shapes are loaded by Pinocchio at their heights (GUS, SRM, observatory and
    its off-axis panel, which makes the spin visible)."""
    geom = scene.visual_model(triana_pendulum)
    core = [o.placement.translation for o in geom.geometryObjects if o.name.startswith("core_")]
    assert sorted(t[2] for t in core) == pytest.approx([0.15, 0.78, 1.45, 1.45])
    assert max(t[0] for t in core) == pytest.approx(1.2)
    tank = next(o for o in geom.geometryObjects if o.name == "fixed_propellant_0")
    assert tank.placement.translation[2] == pytest.approx(1.47617)   # the tank centre, from SEP


def test_html_is_self_contained_and_labelled(tmp_path, capsys):
    out = tmp_path / "v.html"
    rc = main(["view", "triana_slug", "--duration", "12", "--nutation-deg", "1", "--exaggerate", "5",
               "--strobe", "--html", str(out)])
    assert rc == 0
    text = out.read_text()
    assert "wrote" in capsys.readouterr().out
    assert re.search(r"<title>[^<]*x5 \(exaggerated\)</title>", text)
    assert "EXAGGERATED: nutation angle and pendulum swing x5" in text
    # nothing to fetch: no src/href attribute in the markup, no URL but an XML namespace name anywhere
    # (what the scripts request at run time is checked in a real browser: test_viz_browser.py)
    markup = re.sub(r"<script>.*?</script>", "", text, flags=re.S)
    assert markup.count("<script") == 0 and not re.search(r"""\b(src|href)\s*=""", markup)
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", text))
    assert urls <= {"http://www.w3.org/1999/xhtml"}, urls
    assert "viewer.handle_command_bytearray" in text and "new MeshCat.Viewer" in text
    # the page's commands decode to our scene: stack visuals, overlays, one animation
    blobs = re.search(r"var cmds = (\[.*?\]);", text).group(1)
    cmds = [umsgpack.unpackb(base64.b64decode(b)) for b in eval(blobs)]
    paths = {c["path"] for c in cmds if c["type"] == "set_object"}
    assert "/meshcat/slosh/stack/visuals/slug_0" in paths
    assert "/meshcat/slosh/overlays/momentum/shaft" in paths
    assert [c["type"] for c in cmds].count("set_animation") == 1
    assert cmds[-1]["type"] == "set_animation"
    # rewriting our own page is fine; any other file is refused and left alone
    assert main(["view", "triana_slug", "--duration", "5", "--html", str(out)]) == 0
    other = tmp_path / "notes.html"
    other.write_text("mine")
    assert main(["view", "triana_slug", "--duration", "5", "--html", str(other)]) == 2
    assert other.read_text() == "mine"
    assert "refusing to overwrite" in capsys.readouterr().err
    assert main(["view", "triana_slug", "--duration", "5", "--html", str(tmp_path)]) == 2
    assert main(["view", "triana_slug", "--duration", "5", "--html", str(tmp_path / "no" / "x.html")]) == 2


@pytest.mark.parametrize("opts, msg", [
    (["--speed", "0"], "--speed"), (["--speed", "nan"], "--speed"), (["--exaggerate", "0.5"], "--exaggerate"),
    (["--history", "/nonexistent/h.npz"], "no such file"), (["--strobe", "--duration", "0.5"], "strobe"),
])
def test_bad_view_input_is_one_line_exit_2(tmp_path, capsys, opts, msg):
    rc = main(["view", "triana_slug", "--duration", "3", *opts, "--html", str(tmp_path / "x.html")])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and "Traceback" not in err and err.count("\n") == 1
    assert not (tmp_path / "x.html").exists()


def test_replay_refuses_a_history_of_another_model(triana_slug, tmp_path, capsys):
    hist = sp.simulate(triana_slug, 60.0, 1.0, duration=3.0, stop_growth=None)
    hist.save(tmp_path / "slug.npz")
    assert main(["view", "triana_pendulum", "--history", str(tmp_path / "slug.npz"),
                 "--html", str(tmp_path / "x.html")]) == 2
    assert "replay it with the model it was made with" in capsys.readouterr().err
    assert main(["view", "triana_slug", "--history", str(tmp_path / "slug.npz"),
                 "--html", str(tmp_path / "x.html")]) == 0


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def meshcat_server():
    """A real meshcat server (ZMQ + web) on localhost, ended after the test."""
    url = f"tcp://127.0.0.1:{_free_port()}"
    proc = subprocess.Popen([sys.executable, "-u", "-m", "meshcat.servers.zmqserver", "--zmq-url", url],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        zmq_line = proc.stdout.readline()
        web_line = proc.stdout.readline()
        assert zmq_line.startswith("zmq_url="), zmq_line
        yield url, web_line.strip().partition("=")[2]
    finally:
        proc.kill()
        proc.wait()


def _server_blobs(url):
    import zmq
    sock = zmq.Context.instance().socket(zmq.REQ)
    sock.setsockopt(zmq.RCVTIMEO, 10000)
    sock.connect(url)
    sock.send(b"get_scene")
    html = sock.recv().decode()
    sock.close()
    return [base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)\"\)", html)]


def test_static_window_keeps_what_a_meshcat_server_keeps(meshcat_server, triana_slug):
    """The same commands sent to a real meshcat server and to StaticWindow: the server's
    static_html scene holds exactly the recorder's commands."""
    url, _ = meshcat_server
    live = meshcat.Visualizer(zmq_url=url)
    rec = page.StaticWindow()

    class Tee:
        def send(self, cmd):
            live.window.send(cmd)
            rec.send(cmd)
    vis = meshcat.Visualizer(window=Tee())
    hist = simulate_for_view(triana_slug, 60.0, 1.0, 4.0)
    animate.show(vis, scene.Stage(triana_slug), hist)
    vis["slosh/overlays/trace/000"].delete()          # the server's rules for delete and re-set
    vis["slosh/overlays/spin_axis/head"].set_property("visible", False)
    assert sorted(_server_blobs(url)) == sorted(rec.commands())


def test_live_mode_sends_the_scene_to_a_server(meshcat_server, capsys):
    url, web = meshcat_server
    assert main(["view", "triana_pendulum", "--duration", "6", "--exaggerate", "4", "--zmq-url", url]) == 0
    out = capsys.readouterr().out
    assert web in out and "nutation x4 (exaggerated)" in out
    kinds = [umsgpack.unpackb(b) for b in _server_blobs(url)]
    paths = {c["path"] for c in kinds if c["type"] == "set_object"}
    assert "/meshcat/slosh/stack/visuals/pendulum_0" in paths
    assert animate.HUD in paths                    # the on-screen label in meshcat's own page
    assert any(c["type"] == "set_animation" for c in kinds)


def test_unreachable_server_is_a_clear_error():
    with pytest.raises(sp.SloshModelError, match="no meshcat server answered"):
        probe_server(f"tcp://127.0.0.1:{_free_port()}", timeout=0.3)
    with pytest.raises(sp.SloshModelError, match="expected tcp://"):
        probe_server("localhost:6000")


def test_core_library_does_not_import_meshcat():
    code = ("import sys, slosh_pin as sp, slosh_pin.cli as c; c.build_parser(); "
            "sm = sp.load('triana_slug'); sp.simulate(sm, 60, 1, duration=1); "
            "print('meshcat' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_trace_fades_after_three_turns_of_the_inertial_coning(pendulum_run):
    """The tip turns around H at the rigid precession rate H / I_T = I_spin w / I_T (small angles), so
    a trace piece stays 3 such periods: 3 * 2 pi I_T / (I_spin w); its visibility keys say so."""
    sm, hist = pendulum_run
    ax = sp.stack_axes(sm)
    stage = scene.Stage(sm)
    win, shown = _record(stage, hist, speed=1.0)
    tail = shown.info["trace_tail_s"]
    i_t = float(ax.transverse @ ax.inertia @ ax.transverse)
    assert tail == pytest.approx(3 * 2 * math.pi * i_t / (ax.i_spin * hist.w), rel=0.02)
    anim = _animation(win)
    for path, tb in shown.info["trace_chunks"][1:]:
        keys = anim["/meshcat/" + path][".visible"]
        on = [t for t, v in keys if v]
        off = [t for t, v in keys[1:] if not v]
        assert on == [pytest.approx(tb - hist.t[0])]
        if tb + tail <= hist.t[-1]:
            assert off == [pytest.approx(tb + tail - hist.t[0])]
    assert any("over the last" in ln for ln in shown.legend)
