"""Self-contained HTML from a meshcat scene, without a server.

:class:`StaticWindow` stands in for meshcat's ``ViewerWindow``: a ``meshcat.Visualizer(window=...)``
sends it the same commands it would send a meshcat server, and it keeps them in the server's own scene
tree (``meshcat.servers.tree``) with the server's rules (a ``set_object`` clears the node's properties,
``delete`` prunes). ``Visualizer.static_html()`` then asks it for the page, as it would ask the server:
meshcat's viewer bundle (``main.min.js``) inlined, every command inlined as base64 msgpack and decoded
synchronously, in tree order, animations last, so the page needs no server and no network. Our page
adds a title, a legend (what is shown, what is exaggerated) and a live readout of simulated time and
true nutation angle; ``window.sloshReady`` becomes true once the scene is built and drawn.
"""
from __future__ import annotations

import base64
import html
import json
import os
from pathlib import Path

from .. import files
from ..version import __version__

GENERATOR = "slosh_pin.viz"


def viewer_js() -> str:
    """meshcat's viewer bundle, the same file its server inlines in ``static_html``."""
    from meshcat.servers.zmqserver import VIEWER_ROOT  # (meshcat, imported only when a page is made)
    return (Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")


class StaticWindow:
    """A meshcat ``ViewerWindow`` that records the scene instead of talking to a server."""

    def __init__(self):
        from meshcat.servers.tree import SceneTree  # (meshcat, as above)
        self.tree = SceneTree()
        self.zmq_url = None
        self.web_url = None
        self.title = "slosh_pin"
        self.legend: list[str] = []
        self.readout: dict = {}

    def send(self, command) -> None:
        import umsgpack  # (meshcat's message format, with meshcat)
        from meshcat.servers.tree import SceneTree, find_node
        data = command.lower()
        packed = umsgpack.packb(data)
        path = [p for p in data["path"].split("/") if p]
        kind = data["type"]
        node = find_node(self.tree, path)
        if kind == "set_transform":
            node.transform = packed
        elif kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        else:
            raise ValueError(f"StaticWindow: unsupported meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The recorded commands in replay order: per node object, properties, transform; animations
        after every node exists."""
        from meshcat.servers.tree import walk  # (meshcat, as above)
        out, anims = [], []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                anims.append(node.animation)
        return out + anims

    def get_scene(self) -> str:
        return page(self.commands(), self.title, self.legend, self.readout)

    def get_image(self):
        raise RuntimeError("StaticWindow has no browser to capture an image from")

    def open(self):
        return self

    def wait(self):
        return "ok"


_CSS = """
body { margin: 0; font-family: sans-serif; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#slosh-legend { position: absolute; left: 8px; bottom: 8px; max-width: 46em; padding: 5px 9px;
  background: rgba(255, 255, 255, 0.78); border-radius: 4px; font-size: 12px; line-height: 1.3;
  color: #111; pointer-events: none; }
#slosh-legend h1 { font-size: 14px; margin: 0 0 4px 0; }
#slosh-legend .warn { color: #b91c1c; font-weight: bold; }
#slosh-clock { font-family: monospace; margin-top: 4px; }
"""

_JS = r"""
(function () {
  var cmds = __COMMANDS__;
  for (var k = 0; k < cmds.length; k++) {
    var s = atob(cmds[k]);
    var b = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) b[i] = s.charCodeAt(i);
    viewer.handle_command_bytearray(b);
  }
  var R = window.SLOSH = __READOUT__;
  var clock = document.getElementById("slosh-clock");
  function interp(xs, ys, x) {
    if (!xs.length) return NaN;
    if (x <= xs[0]) return ys[0];
    var n = xs.length - 1;
    if (x >= xs[n]) return ys[n];
    var lo = 0, hi = n;
    while (hi - lo > 1) { var m = (lo + hi) >> 1; if (xs[m] <= x) lo = m; else hi = m; }
    return ys[lo] + (ys[hi] - ys[lo]) * (x - xs[lo]) / (xs[hi] - xs[lo]);
  }
  function tick() {
    var a = viewer.animator.actions;
    var tp = a.length ? a[0].time : 0;
    var ts = R.t0 + tp * R.speed;
    clock.textContent = "t = " + ts.toFixed(1) + " s simulated   true nutation " +
      interp(R.t, R.nutation_deg, ts).toFixed(3) + " deg";
    requestAnimationFrame(tick);
  }
  if (clock) tick();
  requestAnimationFrame(function () { requestAnimationFrame(function () { window.sloshReady = true; }); });
})();
"""


def page(commands: list[bytes], title: str, legend: list[str], readout: dict) -> str:
    """The HTML text: meshcat's viewer, the scene's commands, the legend and the readout."""
    b64 = [base64.b64encode(c).decode("ascii") for c in commands]
    lines = "".join(
        f'<div class="{"warn" if ln.startswith("EXAGGERATED") else "line"}">{html.escape(ln)}</div>'
        for ln in legend)
    script = (_JS.replace("__COMMANDS__", json.dumps(b64))
              .replace("__READOUT__", json.dumps(readout or {"t0": 0, "speed": 1, "t": [], "nutation_deg": []})))
    js = viewer_js()
    if "</script" in js.lower():  # cannot happen with meshcat's bundle, but would break the page
        raise RuntimeError("meshcat's main.min.js contains '</script': cannot inline it")
    return (
        "<!DOCTYPE html>\n<html>\n<head>\n<meta charset=\"utf-8\">\n"
        f"<meta name=\"generator\" content=\"{GENERATOR} {__version__}\">\n"
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        "<div id=\"meshcat-pane\"></div>\n"
        f"<div id=\"slosh-legend\"><h1>{html.escape(title)}</h1>{lines}"
        "<div id=\"slosh-clock\"></div></div>\n"
        f"<script>\n{js}\n</script>\n"
        "<script>\nvar viewer = new MeshCat.Viewer(document.getElementById(\"meshcat-pane\"));\n"
        f"{script}\n</script>\n</body>\n</html>\n")


def is_ours(path: str | os.PathLike) -> bool:
    """True if ``path`` is a page this module wrote (safe to overwrite); never opens anything but a
    regular file (a FIFO would block)."""
    return files.is_ours(path, f'<meta name="generator" content="{GENERATOR}'.encode())
