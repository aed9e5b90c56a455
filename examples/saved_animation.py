"""A saved animation: the Triana pendulum's coning over 60 s at 60 rpm, the nutation shown 5 times
larger, one frame per spin period, as one self-contained HTML page (no server, works offline).

    python examples/saved_animation.py [OUT.html]      # default: triana_pendulum.html

In a notebook, ``sp.view(...)`` on its own displays the same page inline.
"""
import sys

import slosh_pin as sp

page = sp.view(sp.load("triana_pendulum"), rpm=60.0, duration=60.0, exaggerate=5.0, strobe=True)
out = page.save(sys.argv[1] if len(sys.argv) > 1 else "triana_pendulum.html")
print(f"wrote {out} ({len(page.html) / 1e6:.2f} MB): {page.title}")
for note in page.notes:
    print(f"note: {note}")
