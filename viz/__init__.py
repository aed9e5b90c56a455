"""meshcat front end (issue 4): ``slosh-pin view``, live or as one self-contained HTML page.

Modules (none imports meshcat at import time; the core library never imports this package):

* :mod:`.scene`: History states -> display frames (Pinocchio forward kinematics and geometry
  placements), the overlays (angular momentum, spin axis, trace of its tip), exaggeration, strobe times;
* :mod:`.animate`: frames -> meshcat objects and one ``meshcat.animation.Animation``;
* :mod:`.page`: a server-less meshcat window whose ``static_html`` is a self-contained page;
* :mod:`.command`: the ``view`` subcommand.
"""
