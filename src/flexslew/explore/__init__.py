"""``flexslew explore``: a live explorer in the browser (issue 16).

A Bokeh server application: every control re-simulates the slew and redraws it while the user
drags. The pieces, each usable without a browser:

- ``state``: the controls of a design and the scenario they make (validated by the scenario
  loader; saving writes that scenario's resolved TOML, so ``flexslew simulate`` repeats the page's
  run exactly), one run, the small campaign;
- ``coalesce``: only the newest control value is simulated, never a queue of stale runs;
- ``decimate``: min/max per pixel column, so the drawn series keep every peak;
- ``app``: the page (one Bokeh document per session);
- ``server``: the server, started programmatically on 127.0.0.1 and a free port by default.

See docs/explore.md.
"""

from .coalesce import Coalescer
from .decimate import minmax_decimate
from .server import ExplorerServer, is_loopback
from .state import ExplorerState, controller_kinds, sanitise_name

__all__ = ["ExplorerServer", "ExplorerState", "Coalescer", "minmax_decimate",
           "controller_kinds", "sanitise_name", "is_loopback"]
