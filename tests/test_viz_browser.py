"""The generated page in a real browser: headless Chromium with software WebGL (SwiftShader).

Skipped only when no chromium is installed AND $CI is unset; under CI a missing browser fails.
Screenshots are kept in a temp folder (printed; ``pytest -s`` shows it) for a developer to look at.
"""
import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin.cli import main
from slosh_pin.viz import animate
from browser import Chromium, find_chromium

pytestmark = pytest.mark.browser

CHROMIUM = find_chromium()
if CHROMIUM is None:
    if os.environ.get("CI"):
        pytest.fail("CI: chromium is required for the browser test (apt-get install chromium)",
                    pytrace=False)
    pytest.skip("no chromium installed (apt-get install chromium); CI runs this test", allow_module_level=True)

Image = pytest.importorskip("PIL.Image")


def _png(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)


def _tip_js(length: float) -> str:
    """JavaScript: world position of the displayed spin-axis tip and its pixel on the screen."""
    path = ["meshcat", *animate.SPIN_AXIS.split("/")]
    return f"""(() => {{
        const T = MeshCat.THREE;
        const o = viewer.scene_tree.find({path!r}).object;
        o.updateMatrixWorld(true);
        const w = new T.Vector3(0, 0, {length}).applyMatrix4(o.matrixWorld);
        viewer.camera.updateMatrixWorld(true);
        const p = w.clone().project(viewer.camera);
        const r = viewer.renderer.domElement.getBoundingClientRect();
        return [w.x, w.y, w.z, r.left + (p.x + 1) / 2 * r.width, r.top + (1 - p.y) / 2 * r.height];
    }})()"""


@pytest.fixture(scope="module")
def shots_dir():
    where = os.environ.get("SLOSH_PIN_SHOTS_DIR")  # to keep them somewhere known, e.g. in CI
    d = Path(where) if where else Path(tempfile.mkdtemp(prefix="slosh_pin_viz_shots_"))
    d.mkdir(parents=True, exist_ok=True)
    print(f"\nbrowser test screenshots: {d}")
    return d


def test_page_renders_offline_and_the_spin_axis_moves(tmp_path, shots_dir, capsys):
    html = shots_dir / "triana_pendulum.html"
    rc = main(["view", "triana_pendulum", "--duration", "16", "--nutation-deg", "2", "--exaggerate", "8",
               "--speed", "1", "--html", str(html)])
    assert rc == 0
    capsys.readouterr()
    # what the page should show: the same stage and frames, computed here
    from slosh_pin.viz import scene
    from slosh_pin.viz.command import simulate_for_view
    sm = sp.load("triana_pendulum")
    hist = simulate_for_view(sm, 60.0, 2.0, 16.0)
    stage = scene.Stage(sm, exaggerate=8)
    frames = stage.frames(hist, scene.frame_times(hist, 1.0, strobe=False))
    tips = np.array([fr.com + stage.length * fr.spin_axis for fr in frames])
    # two instants with the tip on opposite sides of the cone
    i, j = np.unravel_index(np.argmax(np.linalg.norm(tips[:, None] - tips[None], axis=2)), (len(tips),) * 2)
    i, j = sorted((int(i), int(j)))
    assert np.linalg.norm(tips[i] - tips[j]) > 0.3  # m: 16 deg displayed on a ~2 m arrow
    target, _ = animate.framing(stage, frames)

    with Chromium(CHROMIUM, width=1000, height=750) as b:
        b.open(html.resolve().as_uri(), ready="window.sloshReady === true", timeout=60)
        assert b.evaluate("document.title").endswith("nutation x8 (exaggerated)")
        assert "EXAGGERATED" in b.evaluate("document.getElementById('slosh-legend').textContent")
        b.evaluate("viewer.animator.pause(), 0")
        shots, px = [], []
        for k, fr in enumerate((frames[i], frames[j])):
            tp = fr.t - hist.t[0]  # speed 1
            b.evaluate(f"viewer.animator.seek({tp}); viewer.set_dirty(); "
                       "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(0))))")
            x, y, z, u, v = b.evaluate(_tip_js(stage.length))
            # the browser shows the state we computed for that time (three.js world is y-up; the scene
            # is shifted so that the camera's target is at the origin)
            assert np.allclose([x, -z, y], fr.com + stage.length * fr.spin_axis - target, atol=2e-3)
            assert b.evaluate("viewer.renderer.info.render.triangles") > 100
            png = b.screenshot()
            (shots_dir / f"shot_{k}_t{tp:.2f}s.png").write_bytes(png)
            shots.append(_png(png))
            px.append((u, v))
        requests = b.requests()
        errors = b.exceptions()
    assert errors == []
    assert all(u.startswith(("file:", "data:")) for u in requests), requests  # no network at all
    a, c = shots
    h, w, _ = a.shape
    assert (h, w) == (750, 1000)
    for img in shots:  # not blank: many colours, a stack in the middle that is not the background
        assert len(np.unique(img.reshape(-1, 3) // 8, axis=0)) > 200
        centre = img[h // 4: 3 * h // 4, w // 3: 2 * w // 3]
        assert centre.std() > 20
    diff = np.abs(a - c).sum(axis=2) > 60
    for u, v in px:  # the images differ where the tip was and where it went
        assert 0 <= u < w and 0 <= v < h, (u, v)
        win = diff[max(0, int(v) - 25): int(v) + 25, max(0, int(u) - 25): int(u) + 25]
        assert win.mean() > 0.05, (u, v, win.mean())
    assert diff[:120, :300].mean() == 0.0   # empty sky far from the stack: unchanged
    assert math.dist(*px) > 40              # the tip moved on screen
