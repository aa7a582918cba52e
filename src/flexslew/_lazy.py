"""Public names of a package imported on first use (PEP 562), for ``flexslew`` and
``flexslew.three_axis``: ``import flexslew`` and the command line's start do not pay for SciPy,
Numba and the engines until a name is used. Imports nothing but :mod:`importlib`."""

import importlib


def lazy_names(package: str, namespace: dict, names: dict, public: list):
    """``(__getattr__, __dir__)`` for the module ``package`` whose globals are ``namespace``:
    a name of ``names`` (name -> the submodule that defines it) is imported on first access and
    kept as a plain attribute; any other name is tried as a submodule (``flexslew.engine``), as
    when the package imported them eagerly; ``public`` is the package's ``__all__``."""

    def __getattr__(name):
        mod = names.get(name)
        if mod is not None:
            value = getattr(importlib.import_module(f"{package}.{mod}"), name)
            namespace[name] = value          # the next access is a plain attribute
            return value
        if not name.startswith("__"):
            try:
                return importlib.import_module(f"{package}.{name}")
            except ModuleNotFoundError as exc:
                if exc.name != f"{package}.{name}":
                    raise
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(namespace) | set(public))

    return __getattr__, __dir__
