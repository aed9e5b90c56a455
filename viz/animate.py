"""Send a stage and its frames to a meshcat Visualizer: objects, overlays, camera and one animation.

The stack's visuals are loaded by Pinocchio's ``MeshcatVisualizer.loadViewerModel``; every frame's
placements come from :class:`slosh_pin.viz.scene.Stage` (Pinocchio forward kinematics and
``updateGeometryPlacements``) and go into a ``meshcat.animation.Animation`` whose key times are
playback seconds: (simulated time - t0) / speed. The same calls work on a live meshcat server and on
:class:`slosh_pin.viz.page.StaticWindow` (self-contained HTML).
"""
from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..history import History
from ..units import rad_s_to_rpm
from .scene import Frame, Stage, _align_z, frame_times, strobe_periods

ROOT = "slosh"                       # everything of ours lives under /meshcat/slosh
STACK = f"{ROOT}/stack"              # Pinocchio's visuals: STACK/visuals/<geometry name>
MOMENTUM = f"{ROOT}/overlays/momentum"
SPIN_AXIS = f"{ROOT}/overlays/spin_axis"
TRACE = f"{ROOT}/overlays/trace"
MOMENTUM_COLOR = 0x22C55E            # green
SPIN_AXIS_COLOR = 0xE11D48           # red
TRACE_COLOR = 0xF59E0B               # amber
FPS = 30.0                           # playback key frames per second (at most)
TRACE_CHUNKS = 400                   # the trace appears (and fades) in at most this many pieces
TRACE_CONES = 3.0                    # the trace shows the tip's last this many turns around H
CAMERA_FOV_DEG = 75.0                # meshcat's perspective camera: vertical field of view
CAMERA_MARGIN = 1.08                 # what is framed fills 1 / this of the view
CAMERA_ASPECT = 4.0 / 3.0            # the narrowest window framed for (width / height)
CAMERA_LOW = 0.15                    # share of the view's height kept clear at the bottom (legend)
EYE = np.array([0.75, -0.50, 0.50])  # direction from the target to the eye (world): side, a little above


@dataclass
class Shown:
    """What was sent: playback duration (s), frames, trace tips (m), labels, meshcat paths."""
    frames: list
    playback_s: float
    speed: float
    strobe: bool
    exaggerate: float
    trace: np.ndarray
    trace_times: np.ndarray
    geometry_paths: dict
    title: str
    legend: list
    info: dict = field(default_factory=dict)


def _rx90() -> np.ndarray:
    """three.js cylinders run along y: turn them onto z."""
    t = np.eye(4)
    t[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
    return t


def _arrow(vis, path: str, length: float, radius: float, color: int) -> None:
    """An arrow along the local +z axis from the origin, ``length`` m long."""
    import meshcat.geometry as mg  # (meshcat, imported only where the scene is drawn)
    mat = mg.MeshLambertMaterial(color=color)
    head = min(0.18 * length, 8 * radius)
    shaft = np.eye(4)
    shaft[:3, :] = (_rx90())[:3, :]
    shaft[2, 3] = 0.5 * (length - head)
    vis[f"{path}/shaft"].set_object(mg.Cylinder(length - head, radius), mat)
    vis[f"{path}/shaft"].set_transform(shaft)
    tip = _rx90()
    tip[2, 3] = length - 0.5 * head
    vis[f"{path}/head"].set_object(mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.5 * radius), mat)
    vis[f"{path}/head"].set_transform(tip)


def arrow_pose(origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """4x4 transform putting the local +z axis along unit ``direction`` at ``origin``."""
    t = np.eye(4)
    t[:3, :3] = _align_z(direction)
    t[:3, 3] = origin
    return t


def _camera(vis, target: np.ndarray, distance: float) -> None:
    """Frame ``target``: meshcat's orbit controls look at the world origin, so the scene (everything
    under ROOT) is shifted to put the target there; the eye is ``distance`` away along EYE (meshcat's
    camera node is y-up)."""
    shift = np.eye(4)
    shift[:3, 3] = -np.asarray(target, float)
    vis[ROOT].set_transform(shift)
    vis["/Cameras/default"].set_transform(np.eye(4))
    eye_world = distance * EYE / np.linalg.norm(EYE)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(eye_world[0]), float(eye_world[2]), float(-eye_world[1])])


def framing(stage: Stage, frames: list, aspect: float = CAMERA_ASPECT) -> tuple[np.ndarray, float]:
    """Camera target (m) and distance (m) that frame the stack, both arrows and the cone the spin-axis
    tip sweeps (its widest displayed angle over the frames), seen from EYE with the vertical field of
    view CAMERA_FOV_DEG in a window ``aspect`` wide per unit height, CAMERA_LOW of the height left
    clear at the bottom (the legend). The target is slid along the momentum to the nearest fit."""
    pts = frame_points(stage, frames)
    mid = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    e = EYE / np.linalg.norm(EYE)
    right = np.cross(-e, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -e)
    t = math.tan(math.radians(CAMERA_FOV_DEG / 2)) / CAMERA_MARGIN
    height = float(np.ptp(pts @ frames[0].momentum))

    def distance(target):  # nearest eye distance with every point inside the view (pinhole camera)
        rel = pts - target
        y, x = rel @ up, rel @ right
        need = np.maximum(np.where(y > 0, y / t, -y / (t * (1.0 - 2.0 * CAMERA_LOW))), np.abs(x) / (t * aspect))
        return float(np.max(rel @ e + need))

    targets = [mid - s * height * frames[0].momentum for s in np.linspace(-0.25, 0.5, 31)]
    best = min(targets, key=distance)
    return best, distance(best)


def frame_points(stage: Stage, frames: list) -> np.ndarray:
    """Points (m, world) bounding what is shown: the stack's end circles widened by its widest tilt
    from the momentum, the cone circle of the spin-axis tip, and the momentum arrow's tip."""
    h = frames[0].momentum
    com = frames[0].com
    cosines = [float(np.clip(fr.spin_axis @ fr.momentum, -1.0, 1.0)) for fr in frames]
    theta = min(math.pi / 2, math.acos(min(cosines)))
    a = np.cross(h, [1.0, 0.0, 0.0] if abs(h[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(h, a)
    ring = np.array([math.cos(p) * a + math.sin(p) * b for p in np.linspace(0, 2 * math.pi, 16, endpoint=False)])
    com_ax = float(com @ stage.axes.spin)
    circles = [(z, stage.radius + abs(z) * math.sin(theta)) for z in (stage.bottom - com_ax, stage.top - com_ax)]
    circles.append((stage.length * math.cos(theta), stage.length * math.sin(theta)))
    pts = [com + z * h + r * ring for z, r in circles]
    pts.append((com + 1.12 * stage.length * h)[None, :])
    return np.vstack(pts)


def describe(stage: Stage, hist: History, speed: float, strobe: bool, playback_s: float) -> tuple[str, list]:
    """Page title and legend lines (plain text) saying what is shown and what is exaggerated."""
    rpm = rad_s_to_rpm(hist.w)
    n = stage.exaggerate
    ex = (f"EXAGGERATED: nutation angle and pendulum swing x{n:g} on screen (display only)"
          if n != 1 else "angles at true scale (no exaggeration)")
    title = f"slosh_pin: {hist.model} at {rpm:.4g} rpm" + (f" - nutation x{n:g} (exaggerated)" if n != 1 else "")
    period = 2.0 * math.pi / hist.w
    m = strobe_periods(speed, period, FPS)
    every = f"per spin period ({period:.4g} s)" if m == 1 else f"every {m} spin periods ({m * period:.4g} s)"
    spin = (f"stroboscopic: one frame {every}, so the body spin looks frozen"
            if strobe else "spin shown at its true rate (aliased when speed is high)")
    legend = [
        f"{hist.model}: {Path(hist.source).name}",  # the file's name only: a page to share has no local paths
        f"{rpm:.4g} rpm, {hist.t[-1] - hist.t[0]:.6g} s simulated, played in {playback_s:.3g} s "
        f"(speed x{speed:.4g})",
        spin,
        ex,
        "green arrow: angular momentum about the CM (inertially fixed)",
        "red arrow: body spin axis; amber: trace of its tip (the nutation cone)",
        "black boom: body-fixed marker (shows the spin)",
    ]
    return title, legend


def _load_stack(vis, stage: Stage) -> tuple[dict, dict]:
    """Pinocchio's visuals of the stack into ``vis``; (viewer path, mesh scale) by geometry name."""
    from pinocchio.visualize import MeshcatVisualizer  # (imports meshcat: only where the scene is drawn)
    pviz = MeshcatVisualizer(stage.model, None, stage.geom, data=stage.data, visual_data=stage.gdata)
    pviz.initViewer(viewer=vis)
    pviz.loadViewerModel(rootNodeName=STACK)
    paths = {o.name: pviz.getViewerNodeName(o, _visual()) for o in stage.geom.geometryObjects}
    scales = {o.name: o.meshScale for o in stage.geom.geometryObjects}
    return paths, scales


def _add_overlays(vis, stage: Stage) -> None:
    """Free space (no floor, no world axes: meshcat's controls can turn them back on) and the arrows."""
    vis["/Axes"].set_property("visible", False)
    vis["/Grid"].set_property("visible", False)
    radius = 0.012 * stage.length
    _arrow(vis, MOMENTUM, 1.12 * stage.length, radius, MOMENTUM_COLOR)
    _arrow(vis, SPIN_AXIS, stage.length, 0.8 * radius, SPIN_AXIS_COLOR)


def _add_trace(vis, tips: np.ndarray, hist: History) -> list[tuple[str, float]]:
    """The spin-axis tip's trace as at most TRACE_CHUNKS lines; (path, simulated end time) of each."""
    import meshcat.geometry as mg  # (meshcat, imported only where the scene is drawn)
    nchunks = int(min(TRACE_CHUNKS, max(1, len(tips) - 1)))
    edges = np.unique(np.linspace(0, len(tips) - 1, nchunks + 1).round().astype(int))
    chunk_paths = []
    for c in range(len(edges) - 1):
        a, b = edges[c], edges[c + 1]
        pts = tips[a:b + 1].T.astype(np.float32)
        p = f"{TRACE}/{c:03d}"
        vis[p].set_object(mg.Line(mg.PointsGeometry(pts), mg.LineBasicMaterial(color=TRACE_COLOR)))
        vis[p].set_property("visible", bool(b == 0))
        chunk_paths.append((p, float(hist.t[b])))
    return chunk_paths


def _poser(paths: dict, scales: dict):
    """put(target, frame): every visual and both arrows at the frame's placements."""
    from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform  # (meshcat)

    def put(target, fr: Frame):
        for name, path in paths.items():
            target[path].set_transform(applyScalingOnHomegeneousTransform(fr.placements[name], scales[name]))
        target[MOMENTUM].set_transform(arrow_pose(fr.com, fr.momentum))
        target[SPIN_AXIS].set_transform(arrow_pose(fr.com, fr.spin_axis))
    return put


def _animate_frames(anim, vis, frames: list[Frame], put, t0: float, speed: float, fps: float,
                    strobe: bool) -> None:
    for k, fr in enumerate(frames):
        with anim.at_frame(vis, (fr.t - t0) / speed * fps) as f:
            put(f, fr)
        if strobe and k + 1 < len(frames):
            # hold each strobe frame until the next: three.js would otherwise slerp across whole spin
            # periods and draw the spin axis inside its cone between the true states
            nxt = (frames[k + 1].t - t0) / speed * fps
            with anim.at_frame(vis, nxt - 0.02 * (nxt - (fr.t - t0) / speed * fps)) as f:
                put(f, fr)


def _animate_trace(anim, vis, chunk_paths, t0: float, t1: float, tail: float, speed: float,
                   fps: float) -> None:
    """A piece of the trace appears when the tip has drawn it and goes once the tip has turned
    TRACE_CONES more times around H: the current cone stays readable however long the run."""
    with anim.at_frame(vis, 0) as f:
        for p, tb in chunk_paths:
            f[p].set_property("visible", "boolean", bool(tb <= t0))
    for p, tb in chunk_paths:
        if tb > t0:
            with anim.at_frame(vis, (tb - t0) / speed * fps) as f:
                f[p].set_property("visible", "boolean", True)
        if tb + tail <= t1:
            with anim.at_frame(vis, (tb + tail - t0) / speed * fps) as f:
                f[p].set_property("visible", "boolean", False)


def show(vis, stage: Stage, hist: History, speed: float | None = None, strobe: bool = False,
         fps: float = FPS, times: np.ndarray | None = None, loop: bool = True) -> Shown:
    """Load the stack and overlays into ``vis`` and set the animation; returns what was sent.

    speed: simulated seconds per playback second (None: the run plays in about 30 s, at least x1).
    times: simulated times of the frames (default :func:`slosh_pin.viz.scene.frame_times`).
    """
    import meshcat.animation as ma  # (meshcat, imported only where the scene is drawn)

    t0, t1 = float(hist.t[0]), float(hist.t[-1])
    if speed is None:
        speed = max(1.0, (t1 - t0) / 30.0)
    times = frame_times(hist, speed, strobe, fps) if times is None else np.asarray(times, float)
    frames: list[Frame] = stage.frames(hist, times)
    playback = (times[-1] - t0) / speed

    paths, scales = _load_stack(vis, stage)
    _add_overlays(vis, stage)
    tips = stage.trace(hist)
    tail = trace_tail(tips, hist, frames[0].momentum, frames[0].com)
    chunk_paths = _add_trace(vis, tips, hist)

    put = _poser(paths, scales)
    put(vis, frames[0])  # the still scene, before (or without) the animation
    anim = ma.Animation(default_framerate=fps)
    _animate_frames(anim, vis, frames, put, t0, speed, fps, strobe)
    _animate_trace(anim, vis, chunk_paths, t0, t1, tail, speed, fps)
    target, distance = framing(stage, frames)
    _camera(vis, target, distance)
    vis.set_animation(anim, play=True, repetitions=math.inf if loop else 1)

    title, legend = describe(stage, hist, speed, strobe, playback)
    if tail < t1 - t0:
        legend = [ln.replace("trace of its tip", f"trace of its tip over the last {tail:.3g} s") for ln in legend]
    return Shown(frames, float(playback), float(speed), bool(strobe), stage.exaggerate, tips,
                 np.asarray(hist.t, float), paths, title, legend,
                 {"t0": t0, "fps": fps, "trace_chunks": chunk_paths, "trace_tail_s": tail,
                  "scene_shift": -target})


HUD = "/Cameras/default/rotated/<object>/slosh_label"  # a child of the camera: stays on screen


def text_png(lines: list[str], width: int = 1400, size: int = 30) -> tuple[bytes, float]:
    """The lines rendered as a PNG (dark text on a translucent white box); returns (png, height/width)."""
    from PIL import Image, ImageDraw, ImageFont  # (Pillow: only the live view's label is a picture)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the small bitmap font
        font = ImageFont.load_default()
    pad, gap = 14, int(0.35 * size)
    height = 2 * pad + len(lines) * (size + gap)
    img = Image.new("RGBA", (width, height), (255, 255, 255, 200))
    draw = ImageDraw.Draw(img)
    for k, line in enumerate(lines):
        color = (185, 28, 28, 255) if line.startswith("EXAGGERATED") else (17, 17, 17, 255)
        draw.text((pad, pad + k * (size + gap)), line, fill=color, font=font)
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue(), height / width


def hud(vis, lines: list[str]) -> None:
    """Put the label on screen in meshcat's own page (live mode): a textured card in front of the
    camera, parented to it, at the top of a 75-degree field of view."""
    import meshcat.geometry as mg  # (meshcat, imported only where the scene is drawn)
    png, aspect = text_png(lines)
    w = 1.0
    h = w * aspect
    tex = mg.ImageTexture(mg.PngImage(png))
    mat = mg.MeshBasicMaterial(map=tex, transparent=True, opacity=1.0, depthTest=False, side=0)
    vis[HUD].set_object(mg.Box([w, h, 1e-4]), mat)
    t = np.eye(4)
    t[:3, 3] = [0.0, math.tan(math.radians(37.5)) - 0.5 * h - 0.02, -1.0]
    vis[HUD].set_transform(t)


def trace_tail(tips: np.ndarray, hist: History, h: np.ndarray, com: np.ndarray) -> float:
    """How long (s) a piece of the trace stays: TRACE_CONES turns of the tip around the momentum
    (its mean inertial coning rate over the run), and at least 4 trace pieces long; the whole run
    when the tip does not turn that often."""
    t0, t1 = float(hist.t[0]), float(hist.t[-1])
    e1 = np.cross(h, [1.0, 0.0, 0.0]) if abs(h[0]) < 0.9 else np.cross(h, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(h, e1)
    rel = tips - com
    phase = np.unwrap(np.arctan2(rel @ e2, rel @ e1))
    turns = abs(phase[-1] - phase[0]) / (2.0 * math.pi)
    if turns <= TRACE_CONES:
        return t1 - t0 + 1.0
    piece = (t1 - t0) / min(TRACE_CHUNKS, max(1, len(tips) - 1))
    return max(TRACE_CONES * (t1 - t0) / turns, 4.0 * piece)


def _visual():
    return pin.GeometryType.VISUAL


def readout(hist: History, speed: float, max_points: int = 2000) -> dict:
    """Data for the page's live readout: t0 (s), speed, and (decimated) time (s) and true nutation
    (deg) of the run."""
    k = max(1, int(math.ceil(len(hist.t) / max_points)))
    idx = np.arange(0, len(hist.t), k)
    if idx[-1] != len(hist.t) - 1:
        idx = np.append(idx, len(hist.t) - 1)
    return {"t0": float(hist.t[0]), "speed": float(speed),
            "t": [round(float(x), 6) for x in hist.t[idx]],
            "nutation_deg": [round(float(x), 6) for x in np.degrees(hist.nutation[idx])]}
