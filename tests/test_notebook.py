"""``sp.view``: a page a notebook shows inline (an iframe whose srcdoc is the viewer's page)."""
import html
import io
import os
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import slosh_pin as sp
from browser import Chromium, find_chromium


@pytest.fixture(scope="module")
def page(triana_slug):
    return sp.view(triana_slug, duration=20.0, exaggerate=5.0, strobe=True)


def test_inline_html_is_the_page_in_an_iframe(page):
    cell = page._repr_html_()
    m = re.fullmatch(r'<iframe srcdoc="([^"]*)" title="[^"]*" style="[^"]*" sandbox="allow-scripts"></iframe>', cell)
    assert m and html.unescape(m.group(1)) == page.html
    assert page.title.endswith("nutation x5 (exaggerated)") and "<title>" in page.html
    assert page.notes == []


def test_save_is_the_command_s_page(page, tmp_path, capsys):
    from slosh_pin.cli import main
    out = page.save(tmp_path / "api.html")
    assert main(["view", "triana_slug", "--duration", "20", "--exaggerate", "5", "--strobe",
                 "--html", str(tmp_path / "cli.html")]) == 0
    capsys.readouterr()
    def seen(text):  # what the reader sees and the run shown (meshcat's object ids differ per run)
        return (re.search(r"<title>.*?</title>", text).group(0),
                re.findall(r'<div class="line">([^<]*)</div>', text),
                re.search(r'"nutation_deg": \[[^\]]*\]', text).group(0))
    assert seen(out.read_text()) == seen((tmp_path / "cli.html").read_text())
    page.save(out)  # its own page may be replaced; another file only with force
    (tmp_path / "mine.html").write_text("mine")
    with pytest.raises(sp.SloshModelError, match="not written by slosh-pin"):
        page.save(tmp_path / "mine.html")
    assert (tmp_path / "mine.html").read_text() == "mine"


def test_a_history_is_replayed_with_its_model(triana_slug):
    hist = sp.simulate(triana_slug, 60, duration=10.0, stop_growth=None)
    p = sp.view(hist, exaggerate=3.0)
    assert "triana_slug at 60 rpm" in p.title and "x3" in p.title
    t = np.array(re.search(r'"t": \[([^\]]*)\]', p.html).group(1).split(","), float)
    assert t[-1] == pytest.approx(hist.t[-1], abs=1e-6)  # the readout covers the whole run
    with pytest.raises(sp.SloshModelError, match="SloshModel or a History"):
        sp.view("triana_slug")


@pytest.mark.browser
def test_the_inline_cell_renders(page, tmp_path):
    """The cell as a notebook would embed it: the page inside draws the stack (not a blank frame)."""
    if find_chromium() is None:  # as tests/test_viz_browser.py: required under CI
        if os.environ.get("CI"):
            pytest.fail("CI: chromium is required for the browser tests (apt-get install chromium)")
        pytest.skip("no chromium (apt-get install chromium)")
    host = tmp_path / "notebook.html"
    host.write_text(f"<html><body style='margin:0'>{page._repr_html_()}</body></html>")
    with Chromium(width=900, height=600) as b:
        b.open(host.resolve().as_uri())
        b.evaluate("new Promise(r => setTimeout(() => r(0), 4000))", timeout=30)
        png = b.screenshot()
        errors = b.exceptions()
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)[:560]
    assert errors == []
    red = (img[..., 0] > 170) & (img[..., 1] < 90) & (img[..., 2] < 120)  # the spin-axis arrow, 0xE11D48
    green = (img[..., 1] > 140) & (img[..., 0] < 90) & (img[..., 2] < 130)  # the momentum arrow, 0x22C55E
    assert red.sum() > 50 and green.sum() > 50  # the scene is drawn inside the cell, not an empty box
