"""Helpers shared by the command modules: JSON output and error reporting."""

from __future__ import annotations

import json
import math

import numpy as np


def to_jsonable(obj):
    """Convert NumPy scalars/arrays (and nested containers) to plain JSON types."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def dumps(obj) -> str:
    return json.dumps(to_jsonable(obj), indent=2)


#: Built-in plants of ``--plant`` (anything else is a file).
BUILTIN_PLANTS = ("paper", "appendages")


def load_plant(text: str, *, n_modes: int | None = None, n_functions: int = 12):
    """``--plant``: ``(plant, title, scenario or None)`` for ``paper``, ``appendages`` or a
    TOML file (a scenario, or a plant-only file with a ``[plant]`` table). Errors are
    ``FlexslewError`` (the CLI prints ``error: ...``)."""
    from flexslew.errors import ModelError, ScenarioError
    from flexslew.model import PAPER_DAMPING, FlexibleSpacecraft
    if text == "paper":
        n = 5 if n_modes is None else n_modes
        if n > 5:
            raise ModelError(f"--modes {n}: the paper's plant has 5 modes; choose 1..5 "
                             f"(or --plant appendages for more)")
        return FlexibleSpacecraft.paper(n), "Default model (paper Sec. 4)", None
    if text == "appendages":
        n = 5 if n_modes is None else n_modes
        if n > n_functions:
            raise ModelError(f"--modes {n}: at most --functions ({n_functions}) modes; "
                             f"raise --functions")
        from flexslew.appendage import from_appendages, paper_appendage
        p = from_appendages(*paper_appendage(), n_functions=n_functions, n_modes=n,
                            damping=PAPER_DAMPING)
        return p, f"Assumed-modes model ({n_functions} cantilever functions)", None
    from pathlib import Path

    from flexslew.scenario import Scenario, _decode, _read_toml, load_scenario
    import os
    p = Path(os.path.expanduser(text))      # os.path's never raises on "~nosuchuser"
    try:
        is_file = p.is_file()
    except OSError as exc:
        raise ScenarioError(f"--plant {text!r}: {exc.strerror or exc}") from None
    if not is_file:
        raise ScenarioError(f"--plant {text!r}: not 'paper', 'appendages' or an existing TOML "
                            f"file (a scenario or a file with a [plant] table)")
    try:
        data = _read_toml(_decode(p.read_bytes()[:1 << 20], str(p)), str(p))
    except OSError as exc:
        raise ScenarioError(f"--plant {p}: cannot read: {exc.strerror or exc}") from None
    if "controller" in data:
        sc = load_scenario(str(p))
    else:
        if "plant" not in data:
            raise ScenarioError(f"--plant {p}: has no [plant] table; give a scenario file or a "
                                f"TOML file with a [plant] table")
        extra = sorted(set(data) - {"plant", "description"})
        if extra:
            raise ScenarioError(f"--plant {p}: a plant-only file has only [plant] (and "
                                f"description); found {', '.join(extra)}: add a [controller] "
                                f"to make it a scenario, or remove them")
        sc = Scenario.from_dict({**data, "controller": {"type": "pid"}}, source=str(p))
    plant = sc.build().plant
    if n_modes is not None:
        if n_modes > plant.n_modes:
            raise ModelError(f"--modes {n_modes}: the plant of {p} has {plant.n_modes} modes")
        plant = plant.truncated(n_modes)
    return plant, f"Plant of {p}", sc
