"""Compare a generated docs table with the one a page quotes, by the numbers it claims.

A page quotes the output of a script under ``docs/``. Text must match exactly; every number
must match to one unit in the last digit either side shows (so a value that rounds differently
on another machine or library version, 0.1235 vs 0.1234, still matches, while a stale figure
does not). Rounding-level values must not be printed at all: the scripts print a stated floor
("< 1e-12") instead.
"""

from __future__ import annotations

import re

NUMBER = re.compile(r"(?<![\w.])[-+−]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def blocks(text: str) -> list[str]:
    return [b.strip() for b in text.split("\n\n") if b.strip()]


def skeleton(block: str) -> str:
    """The block with every number replaced by '#'."""
    return NUMBER.sub("#", block)


def _unit(token: str) -> float:
    """One unit in the last digit of a printed number."""
    t = token.replace("−", "-").lstrip("+-")
    mant, _, exp = t.lower().partition("e")
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    return 10.0 ** (int(exp or 0) - decimals)


def _value(token: str) -> float:
    return float(token.replace("−", "-"))


def mismatches(generated: str, quoted: str) -> list[str]:
    """Differences between two blocks of the same skeleton: numbers off by more than one unit in
    the last digit shown."""
    out = []
    for a, b in zip(NUMBER.findall(generated), NUMBER.findall(quoted)):
        tol = max(_unit(a), _unit(b)) * (1 + 1e-9)
        if abs(_value(a) - _value(b)) > tol:
            out.append(f"{b} (page) vs {a} (script), tolerance {tol:.3g}")
    return out


def assert_quoted(script_output: str, page: str, where: str, regenerate: str) -> None:
    """Every block of ``script_output`` is on ``page``, text equal and numbers within one unit of
    their last digit; blocks of equal skeleton are matched in order."""
    page_blocks = blocks(page)
    used: set[int] = set()
    for gen in blocks(script_output):
        sk = skeleton(gen)
        cand = [i for i, b in enumerate(page_blocks) if i not in used and skeleton(b) == sk]
        assert cand, f"{where} is stale (no block of this shape); rerun {regenerate}:\n{gen}"
        i = cand[0]
        used.add(i)
        bad = mismatches(gen, page_blocks[i])
        assert not bad, f"{where} is stale; rerun {regenerate}:\n" + "\n".join(bad)
