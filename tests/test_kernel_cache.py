"""The compiled kernel's on-disk cache (Numba) cannot serve a stale law.

Numba keys a cached function on its own source file only; an ``inline="always"`` callee from
another file, edited, would be served stale. So every inlined formula lives in ``_kernels.py``
and that file imports no other flexslew module (checked statically here), and an edit of an
inlined function is seen on the next run (checked in fresh processes on a copy of the package).
"""

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import flexslew

SRC = Path(flexslew.__file__).resolve().parent
KERNELS = SRC / "_kernels.py"

RUN = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
import flexslew
from flexslew import _kernels as K
r = flexslew.simulate(flexslew.FlexibleSpacecraft.paper(), flexslew.VSOFC(), duration=1.0,
                      dt=1e-3, disturbance=flexslew.Disturbance.none())
print(json.dumps({"file": flexslew.__file__, "max_torque": float(abs(r.torque).max()),
                  "hits": sum(K._single.stats.cache_hits.values()),
                  "misses": sum(K._single.stats.cache_misses.values())}))
"""


#: what a file of cached compiled code may import: the standard and numerical libraries, and
#: of flexslew only the cache-index lock (``_numba_cache``: no compiled code, so no inlined
#: callee; it imports no flexslew module either, checked below)
ALLOWED = {"__future__", "math", "numpy", "numba", "flexslew._numba_cache"}


def _imports(path: Path) -> set:
    # top-level names, except flexslew's modules, named whole
    tree = ast.parse(path.read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"relative import in {path.name}: {ast.dump(node)}"
            top = node.module.split(".")[0]
            imported.add(node.module if top == "flexslew" else top)
        elif isinstance(node, ast.Import):
            imported.update(a.name if a.name.split(".")[0] == "flexslew"
                            else a.name.split(".")[0] for a in node.names)
    return imported


def test_the_lock_module_imports_no_flexslew_module_and_compiles_nothing():
    path = SRC / "_numba_cache.py"
    assert not any(m.startswith("flexslew") for m in _imports(path))
    assert "njit" not in path.read_text() and "@jit" not in path.read_text()


def test_draws_file_imports_no_other_flexslew_module():
    # The second file of cached compiled code (the Gaussian draws): the same rule.
    assert _imports(SRC / "_draws.py") <= ALLOWED


def test_kernel_file_imports_no_other_flexslew_module():
    # Truth: the source itself. Inlined callees can only come from imported modules.
    tree = ast.parse(KERNELS.read_text())
    imported = _imports(KERNELS)
    assert imported <= ALLOWED, imported
    inline = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)
              and any("inline" in ast.unparse(d) for d in n.decorator_list)]
    assert {"_control", "_update", "_actuate", "_block_next", "_advance_io",
            "_tanh"} <= set(inline)


def _run(pkg_parent: Path, cache: Path) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONPATH", None)
    out = subprocess.run([sys.executable, "-c", RUN, str(pkg_parent)], env=env, check=True,
                         capture_output=True, text=True, timeout=600)
    return json.loads(out.stdout.splitlines()[-1])


@pytest.mark.timeout(900)
def test_edited_inline_function_is_recompiled(tmp_path):
    # Truth: the edit itself. The saturation of _actuate is changed from +-limit to
    # +-limit/2 (same number of characters, "T = hi" -> "T=hi/2"); the VSOFC run saturates at
    # 0.5 N m, so the edited law must give 0.25 N m at most: an old cached law would give 0.5.
    pkg = tmp_path / "src"
    shutil.copytree(SRC, pkg / "flexslew", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "numba-cache"
    first = _run(pkg, cache)
    assert first["file"].startswith(str(pkg))            # the copy runs, not the checkout
    assert first["max_torque"] == 0.5 and first["misses"] >= 1
    again = _run(pkg, cache)
    assert again["hits"] >= 1 and again["misses"] == 0    # the cache is really used
    k = pkg / "flexslew" / "_kernels.py"
    text = k.read_text()
    old = "    if T > hi:\n        T = hi\n    elif T < lo:\n        T = lo\n"
    new = "    if T > hi:\n        T=hi/2\n    elif T < lo:\n        T=lo/2\n"
    assert text.count(old) == 1 and len(old) == len(new)
    k.write_text(text.replace(old, new))
    edited = _run(pkg, cache)
    assert edited["max_torque"] == 0.25
    assert edited["misses"] >= 1


def test_argument_key_falls_back_to_the_numba_type():
    # Truth: Numba's typeof. _entry keys its table of compiled copies on _arg_key: the type
    # fingerprint where Numba has one (equal for equal types, different otherwise), typeof
    # for a value it cannot fingerprint (a user's @njit function, a tuple of them).
    import numpy as np
    from numba import njit, typeof

    from flexslew import _kernels as K

    @njit
    def law(x):
        return x

    assert K._arg_key(np.zeros(3)) == K._arg_key(np.ones(7))
    assert K._arg_key(np.zeros(3)) != K._arg_key(np.zeros((3, 1)))
    assert K._arg_key(np.zeros(3)) != K._arg_key(np.zeros(3, dtype=np.int64))
    for v in (law, (law, law)):
        assert K._arg_key(v) == typeof(v)
