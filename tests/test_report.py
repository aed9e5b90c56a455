"""The paper report's pieces that need no study run: provenance and the self-contained HTML page.
(The whole report, with its figures and their legends, is checked end to end in tests/test_cli.py.)"""
import base64
import platform
import re
import subprocess
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from slosh_pin.paper import report
from slosh_pin.paper.html import to_html

ROOT = Path(__file__).resolve().parent.parent


def test_provenance_names_versions_commit_and_command():
    prov = report.provenance(["/home/someone/.venv/bin/slosh-pin", "paper", "--out", "my out"])
    assert prov["slosh_pin"] == metadata.version("slosh_pin")
    assert prov["pin (Pinocchio)"] == pin.__version__ and prov["numpy"] == np.__version__
    assert prov["Python"] == platform.python_version()
    assert prov["command"] == "slosh-pin paper --out 'my out'"  # no local folder, quoted as a shell would
    main = Path(report.__file__).resolve().parent.parent / "__main__.py"
    assert report.provenance([str(main), "paper"])["command"] == "python -m slosh_pin paper"
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:
        assert prov["git commit"].split()[0] == head.stdout.strip()
    else:
        assert prov["git commit"].startswith("not available")


def test_html_inlines_figures_and_renders_tables():
    png = b"\x89PNG\r\n\x1a\n fake bytes"
    md = "\n".join([report.MARKER, "", "# Title <&>", "", "- a: `1.0`", "- b: `2`", "",
                    "| x | y |", "|---|---|", "| 1 | 2.5 |", "| 3 | 4 |", "", "Some `code` text",
                    "continued.", "", "![Fig. 1: a caption](fig1.png)", ""])
    page = to_html(md, {"fig1.png": png}, "t")
    assert report.MARKER in page[:4096]  # the paper job recognises its own page
    assert "<h1>Title &lt;&amp;&gt;</h1>" in page
    assert "<ul><li>a: <code>1.0</code></li><li>b: <code>2</code></li></ul>" in page
    assert "<tr><th>x</th><th>y</th></tr>" in page and page.count("<tr>") == 3
    assert "<p>Some <code>code</code> text continued.</p>" in page
    (src,) = re.findall(r'<img src="([^"]+)"', page)
    assert base64.b64decode(src.split(",", 1)[1]) == png and src.startswith("data:image/png;base64,")
    assert "<figcaption>Fig. 1: a caption</figcaption>" in page
