"""Print the metric table of docs/metrics.md (``python docs/make_metrics_table.py``).

The table is generated from the registry ``flexslew.metrics.METRICS``: one row per registered
metric (key, definition, window, unit, parameters with their defaults).
tests/test_metrics_registry.py checks that docs/metrics.md quotes the current output
(tests/doctables.py: text equal, numbers to one unit in the last digit).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))   # this checkout's registry

from flexslew.metrics import METRICS  # noqa: E402


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table() -> str:
    lines = ["| key | definition | window | unit | parameters (default) |",
             "|---|---|---|---|---|"]
    for m in METRICS.values():
        params = "; ".join(p.describe() for p in m.params) or "—"
        lines.append("| " + " | ".join(_cell(c) for c in (
            f"`{m.key}`", m.formula, m.window, m.unit, params)) + " |")
    return "\n".join(lines)


def main():
    print(table())


if __name__ == "__main__":
    main()
