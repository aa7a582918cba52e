"""The worked examples of docs/controllers.md run, in order, in one namespace (each block's own
assertions are the check: the Numba law equals the Python class to 1e-12, the runs finite)."""

import pathlib
import re

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "controllers.md"


def test_controllers_doc_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 3
    from flexslew.controllers import REGISTRY
    ns = {"__name__": "controllers_doc"}
    try:
        for b in blocks:
            exec(compile(b, str(DOC), "exec"), ns)
    finally:
        REGISTRY.pop("doc_pd", None)      # the example's class: leave the registry as found
    assert ns["r_nb"].theta.shape == ns["r_py"].theta.shape == (2001,)
