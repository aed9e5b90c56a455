"""``slosh-pin view MODEL``: animate the coning stack in meshcat, live or as one self-contained HTML file.

Registered by :mod:`slosh_pin.cli.view` (which adds MODEL, --rpm, --set, --nutation-deg, --duration
and passes its model loader in, so this package never imports the CLI).
Bad input raises :class:`slosh_pin.SloshModelError` (exit 2, one line).
"""
from __future__ import annotations

import math
import signal
import sys
import time
import webbrowser
from pathlib import Path

from .. import budget, files
from ..errors import SloshModelError, number
from ..history import History
from ..simulate import default_step, simulate_spin
from ..steady import SteadySpin
from . import animate
from .page import StaticWindow, is_ours
from .plan import DURATION_RANGE, DURATION_TAUS, Plan, fit_history, linear_tau, plan
from .scene import MAX_DISPLAY_NUTATION_DEG, Stage

#: Samples recorded per spin period when the viewer runs the simulation itself.
SAMPLES_PER_SPIN = 8
#: Most integrator steps a view simulates, and the measured time of one step (s: 0.43-0.59 ms for the
#: bundled models on the 2-core reference machine, rk8): 1e6 steps take about 8 minutes.
MAX_VIEW_STEPS = 1_000_000
STEP_SECONDS = 5e-4
#: What an omitted --duration means (for the help).
DURATION_HELP = (f"{DURATION_TAUS:g} linear time constants, clipped to {DURATION_RANGE[0]:g}-{DURATION_RANGE[1]:g} s, "
                 "shortened if --exaggerate would take the cone out of range")


def add_arguments(p) -> None:
    """The view subcommand's own options."""
    g = p.add_argument_group("output (default: live, in a meshcat server started here)")
    g.add_argument("--html", metavar="FILE",
                   help="write one self-contained HTML page (works offline, no server) instead of "
                        "showing it live; refuses to replace a file it did not write unless --force")
    g.add_argument("--force", action="store_true",
                   help="with --html: replace FILE even if this tool did not write it (a regular file "
                        "only: never a symlink, FIFO, device or directory)")
    g.add_argument("--mesh-dir", action="append", default=[], metavar="DIR",
                   help="also embed mesh files and textures from DIR (repeatable); by default only "
                        "those inside the URDF's own folder are embedded, anything else is refused")
    g.add_argument("--zmq-url", metavar="URL",
                   help="send to this running meshcat server (e.g. tcp://127.0.0.1:6000, as printed by "
                        "meshcat-server) instead of starting one")
    g.add_argument("--open", action="store_true", help="open the page in the default web browser")
    a = p.add_argument_group("animation")
    a.add_argument("--history", metavar="FILE",
                   help="replay a history saved by History.save (.npz) instead of simulating "
                        "(--rpm, --set, --nutation-deg are then not used; --duration trims)")
    a.add_argument("--speed", type=number, default=None,
                   help="simulated seconds per second of playback (default: the run plays in ~30 s)")
    a.add_argument("--strobe", action="store_true",
                   help="one frame per spin period: the spin looks frozen and the cone is readable")
    a.add_argument("--exaggerate", type=number, default=1.0, metavar="N",
                   help="magnify the nutation angle and pendulum swing N times on screen (labelled); "
                        f"checked before simulating: the displayed cone stays under {MAX_DISPLAY_NUTATION_DEG:g} deg")


def check_steps(duration: float, dt: float) -> None:
    """Refuse a simulation of more than MAX_VIEW_STEPS steps, giving the count and the time it takes."""
    steps = duration / dt
    if steps > MAX_VIEW_STEPS:
        t = steps * STEP_SECONDS
        took = f"{t / 3600:.3g} h" if t >= 3600 else f"{t / 60:.3g} min"
        raise SloshModelError(
            f"--duration {duration:g} s: {steps:.3g} integrator steps of {dt:.3g} s, more than the "
            f"{MAX_VIEW_STEPS:.0e} the viewer runs (they would take about {took}); give a shorter "
            "--duration, or simulate once, save the History and replay it with --history")


def plan_for_view(sm, rpm: float, nutation_deg: float, duration: float | None,
                  exaggerate: float = 1.0) -> tuple[SteadySpin, float, Plan]:
    """(steady spin, sample step s, :class:`~slosh_pin.viz.plan.Plan`): decided before simulating.
    The step is the default integrator step shortened to divide the spin period into a multiple of
    SAMPLES_PER_SPIN samples, so strobe frames are true states."""
    spin = SteadySpin.from_rpm(sm, rpm)
    period = 2.0 * math.pi / spin.w
    n = SAMPLES_PER_SPIN * int(math.ceil(period / (SAMPLES_PER_SPIN * default_step(spin))))
    chosen = plan(linear_tau(spin), period, nutation_deg, duration, exaggerate)
    check_steps(chosen.duration, period / n)
    return spin, period / n, chosen


def run_plan(spin: SteadySpin, dt: float, chosen: Plan, nutation_deg: float, progress: bool = False):
    return simulate_spin(spin, nutation_deg=nutation_deg, duration=chosen.duration, dt=dt,
                         samples_per_spin=SAMPLES_PER_SPIN, stop_growth=None, progress=progress)


def simulate_for_view(sm, rpm: float, nutation_deg: float, duration: float | None,
                      progress: bool = False):
    """The history the viewer shows (no exaggeration planned): SAMPLES_PER_SPIN samples per period."""
    spin, dt, chosen = plan_for_view(sm, rpm, nutation_deg, duration)
    return run_plan(spin, dt, chosen, nutation_deg, progress)


def load_history(path: str, duration: float | None):
    p = Path(path)
    if not p.is_file():
        raise SloshModelError(f"--history {path}: no such file")
    hist = History.load(p)
    if duration is not None:
        if not (math.isfinite(duration) and duration > 0):
            raise SloshModelError(f"--duration {duration!r}: must be finite and > 0 s")
        keep = hist.t <= hist.t[0] + duration + 1e-9
        for name in ("t", "nutation", "spin_rate", "energy", "momentum", "linear_momentum",
                     "joint_angles", "joint_rates", "q", "v"):
            setattr(hist, name, getattr(hist, name)[keep])
    return hist


def check_output(path: str, force: bool, inputs: list[str]) -> Path:
    """The --html target: a regular file or a new name in an existing folder (never a symlink,
    directory, FIFO or device, see :func:`slosh_pin.files.check_target`), not one of our inputs, and
    (without --force) absent or a page this tool wrote. Nothing is opened but a regular file."""
    p = files.check_target(path, "--html")
    for src in inputs:
        if src and p.exists() and Path(src).exists() and p.resolve() == Path(src).resolve():
            raise SloshModelError(f"--html {path}: is an input of this command, refusing to overwrite it")
    if p.exists() and not force and not is_ours(p):
        raise SloshModelError(f"--html {path}: exists and was not written by slosh-pin view; "
                              "refusing to overwrite it (use --force, or another name)")
    return p


def probe_server(url: str, timeout: float = 3.0) -> str:
    """Ask the meshcat server at ``url`` for its web URL; SloshModelError when nobody answers."""
    import zmq  # (meshcat's messaging, imported only when a server is probed)
    if not (url.startswith("tcp://") or url.startswith("ipc://")):
        raise SloshModelError(f"--zmq-url {url!r}: expected tcp://HOST:PORT or ipc://PATH")
    ctx = zmq.Context.instance()
    sock = ctx.socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
    sock.setsockopt(zmq.SNDTIMEO, int(timeout * 1000))
    try:
        sock.connect(url)
        sock.send(b"url")
        return sock.recv().decode("utf-8")
    except zmq.ZMQError as e:
        raise SloshModelError(f"--zmq-url {url}: no meshcat server answered within {timeout:g} s ({e}); "
                              "start one with meshcat-server") from None
    finally:
        sock.close()


def _check_number(name: str, value, low: float, strict: bool = True) -> None:
    if value is None:
        return
    ok = math.isfinite(value) and (value > low if strict else value >= low)
    if not ok:
        raise SloshModelError(f"{name} {value!r}: must be finite and {'>' if strict else '>='} {low:g}")


def planned_history(sm, rpm: float, nutation_deg: float, duration: float | None, exaggerate: float,
                    progress: bool = False):
    """(history, factor, notes): the run the viewer shows, with the factor decided before it."""
    spin, dt, chosen = plan_for_view(sm, rpm, nutation_deg, duration, exaggerate)
    return run_plan(spin, dt, chosen, nutation_deg, progress), chosen.exaggerate, [chosen.note]


def show_history(vis, sm, hist, exaggerate: float = 1.0, notes=(), strobe: bool = False,
                 speed: float | None = None, mesh_dirs=()):
    """Show ``hist`` of ``sm`` in ``vis`` (the factor capped on the angles reached); returns (stage,
    shown) with the notes (what was changed and why) in ``shown.info["notes"]`` and the legend."""
    factor, note = fit_history(hist.nutation, exaggerate)  # large-angle growth beyond the prediction
    notes = [n for n in [*notes, note] if n]
    stage = Stage(sm, exaggerate=factor, mesh_dirs=mesh_dirs)
    shown = animate.show(vis, stage, hist, speed=speed, strobe=strobe)
    shown.legend.extend(f"note: {n}" for n in notes)
    shown.info["notes"] = notes
    return stage, shown


def static_page(sm, hist, exaggerate: float = 1.0, notes=(), strobe: bool = False,
                speed: float | None = None, mesh_dirs=()):
    """(HTML text of one self-contained page, shown): :func:`show_history` into a server-less window."""
    import meshcat  # heavy (zmq, tornado): only a view pays for it
    from .page import StaticWindow
    window = StaticWindow()
    vis = meshcat.Visualizer(window=window)
    _, shown = show_history(vis, sm, hist, exaggerate, notes, strobe, speed, mesh_dirs)
    window.title, window.legend = shown.title, shown.legend
    window.readout = animate.readout(hist, shown.speed)
    return vis.static_html(), shown


def history_from_args(args, sm, progress: bool = False):
    """(history, factor, notes) from the command's arguments: replayed or simulated."""
    _check_number("--speed", args.speed, 0.0)
    _check_number("--exaggerate", args.exaggerate, 1.0, strict=False)
    budget.check_model(len(sm.slosh), sm.source, copies=budget.VIEW_DATA_COPIES)  # stage + visualiser
    if args.history:
        hist = load_history(args.history, args.duration)
        used = [f for f, d in (("--rpm", 60.0), ("--nutation-deg", 1.0)) if getattr(args, f[2:].replace("-", "_")) != d]
        if used or args.set:
            print(f"slosh-pin view: replaying {args.history}: {', '.join(used + (['--set'] if args.set else []))} "
                  "not used", file=sys.stderr)
        return hist, args.exaggerate, []
    if args.duration is not None:
        _check_number("--duration", args.duration, 0.0)
    return planned_history(sm, args.rpm, args.nutation_deg, args.duration, args.exaggerate, progress)


def print_notes(shown) -> None:
    for n in shown.info["notes"]:
        print(f"slosh-pin view: note: {n}", file=sys.stderr)


def summary(shown) -> str:
    ex = f", nutation shown x{shown.exaggerate:g}" if shown.exaggerate != 1 else ""
    return (f"{len(shown.frames)} frames, {shown.playback_s:.3g} s of playback at speed x{shown.speed:.4g}"
            f"{', stroboscopic' if shown.strobe else ''}{ex}")


def run(args, load_model) -> int:
    """Entry point of ``slosh-pin view``; ``load_model(args)`` gives the SloshModel (MODEL with --set)."""
    import meshcat  # (meshcat, imported only when the view runs: start-up of the other commands)
    progress = sys.stderr.isatty()
    if args.html:
        out = check_output(args.html, args.force, [args.model, args.history])
        sm = load_model(args)
        hist, factor, notes = history_from_args(args, sm, progress)
        text, shown = static_page(sm, hist, factor, notes, args.strobe, args.speed, args.mesh_dir)
        print_notes(shown)
        files.write_text(out, text, label="--html")
        print(f"wrote {out} ({len(text) / 1e6:.2f} MB): {shown.title}; {summary(shown)}")
        if args.open:
            webbrowser.open(out.resolve().as_uri())
        return 0

    if args.zmq_url:
        web = probe_server(args.zmq_url)
        vis = meshcat.Visualizer(zmq_url=args.zmq_url)
        owner = False
    else:
        vis = meshcat.Visualizer()
        web = vis.url()
        owner = True
    vis[animate.ROOT].delete()
    vis[animate.HUD].delete()
    sm = load_model(args)
    hist, factor, notes = history_from_args(args, sm, progress)
    _, shown = show_history(vis, sm, hist, factor, notes, args.strobe, args.speed, args.mesh_dir)
    print_notes(shown)
    animate.hud(vis, [shown.title] + [ln for ln in shown.legend if ln.startswith("EXAGGERATED")]
                + [shown.legend[1], shown.legend[2]])
    print(f"{shown.title}; {summary(shown)}")
    for line in shown.legend:
        print(f"  {line}")
    print(f"open {web}")
    if args.open:
        vis.open()
    if owner:  # the server is our child process: keep it (and the scene) alive until interrupted
        print("serving; press Ctrl+C to stop", flush=True)

        def stop(signum, frame):  # TERM/HUP too: exit normally so meshcat's atexit ends its server
            raise KeyboardInterrupt
        for sig in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, stop)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            return 0
    return 0
