"""Write docs/scenarios.md from the scenario schema (python docs/make_scenarios_doc.py).

Every key, its type, default and meaning come from the pydantic models in flexslew.scenario, so
the page cannot drift from the loader; tests/test_scenarios_doc.py checks the page is current.
"""

from __future__ import annotations

import sys
from pathlib import Path


def _type(f) -> str:
    t = str(f.annotation).replace("typing.", "").replace("NoneType", "None")
    return t.replace("<class '", "").replace("'>", "")


def _default(f) -> str:
    if f.is_required():
        return "required"
    d = f.get_default(call_default_factory=False)
    return "unset" if d is None else f"`{d!r}`" if not callable(d) else "(table)"


def render() -> str:
    from flexslew import scenario as S
    head = Path(__file__).with_name("scenarios_head.md").read_text(encoding="utf-8")
    out = [head.rstrip(), "", "## Keys (generated from the schema)", ""]
    tables = [("(top level)", S.Scenario, {"plant", "nominal", "reference", "shaper",
                                          "controller", "actuator", "disturbance",
                                          "uncertainty", "sensors"})]
    tables += [(f"[{k}]", v, set()) for k, v in S._SECTIONS.items() if v is not None]
    tables += [(f'[controller] type = "{k}"', v, {"type"})
               for k, v in S._BUILTIN_CONTROLLERS.items()]
    for title, model, skip in tables:
        out += [f"### {title}", "", (model.__doc__ or "").strip().splitlines()[0], "",
                "| key | type | default | meaning (unit) |", "|---|---|---|---|"]
        for k, f in model.model_fields.items():
            if k in skip:
                continue
            desc = (f.description or "").replace("|", "\\|")
            out.append(f"| `{k}` | {_type(f).replace('|', 'or')} | {_default(f)} | {desc} |")
        out.append("")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    text = render()
    target = Path(__file__).with_name("scenarios.md")
    if "--check" in sys.argv:
        sys.exit(0 if target.read_text(encoding="utf-8") == text else 1)
    target.write_text(text, encoding="utf-8")
