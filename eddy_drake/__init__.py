"""eddy_drake: contact-free manipulation of conductive objects with rotating magnetic fields.

Subpackages, grouped by concern (lower layers never import higher ones):

- ``common``: argument checks, port vector layouts, rotations, atomic file output;
- ``physics``: the wrench models (Eqs. 1-16, the exact sphere, FEM responses), objects and shapes,
  the simulated world, drag (Eq. 24), source layouts;
- ``rig``: the Omnimagnet drivers' numerics and the LCM messages;
- ``control``: PD feedback, the inverse policies (Eqs. 17-18, superposition), trajectories,
  authority and source placement;
- ``estimation``: identification of the object's parameters (Eqs. 20-25);
- ``sensing``: the fiducial camera and pose tracking;
- ``scenario``: the typed scenario, its loading and checks, the shipped scenarios;
- ``systems`` and ``diagrams``: the Drake LeafSystems and the diagrams built from them;
- ``runs``: what a run writes, metrics, sweeps;
- ``cli``: the ``eddy-drake`` command.

Imports point one way, down these layers (a module imports its own layer and those below)::

    common <- physics <- rig <- control, estimation, sensing <- scenario <- systems <- diagrams
           <- runs <- cli

control, estimation and sensing are siblings that do not import one another (each stands on
physics and rig alone); no module imports another in a cycle, not even lazily inside a function;
nothing in the package imports ``analysis/`` (the experiments and benchmarks, not installed).
``tests/test_layout.py`` checks all of it, and that no function is over 120 lines.
"""

import os as _os
import sys as _sys
from pathlib import Path as _Path

# numba writes its compiled-kernel cache beside the source by default, which for a non-editable
# install is site-packages: pip does not remove those files on uninstall, and the folders they
# leave behind shadow a later editable install as a namespace package (``cannot import name ...
# (unknown location)``). The cache goes to the user's cache folder instead; NUMBA_CACHE_DIR, when
# set, wins. Numba reads the variable when it is imported, so an already imported numba is told too.
_NUMBA_CACHE = _Path(_os.environ.get("XDG_CACHE_HOME") or _Path.home() / ".cache") / "eddy_drake"
_os.environ.setdefault("NUMBA_CACHE_DIR", str(_NUMBA_CACHE / "numba"))
if "numba" in _sys.modules:
    _numba_config = _sys.modules["numba"].config
    if not _numba_config.CACHE_DIR:
        _numba_config.CACHE_DIR = _os.environ["NUMBA_CACHE_DIR"]
