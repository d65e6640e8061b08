"""The API reference of docs/python.md, generated from the package's docstrings and
signatures: `python python/tests/apidoc.py` rewrites the block between
`<!-- begin generated: api -->` and `<!-- end generated: api -->`; tests/test_api.py fails
when it is stale."""

from __future__ import annotations

import inspect
import re
import sys
from pathlib import Path
from typing import List

import sosh

DOC = Path(__file__).resolve().parents[2] / "docs" / "python.md"
BEGIN, END = "<!-- begin generated: api -->", "<!-- end generated: api -->"

# Sections of the reference, in order; every name of sosh.__all__ is in one.
SECTIONS = [
    ("Experiments", ["Experiment", "load", "ConfigError", "UsageError"]),
    ("Runs", ["run", "reproduce", "RunResult"]),
    ("Methods written in Python", ["Rule", "OracleRule", "rule", "Step", "RuleContext", "Truth"]),
    ("Graphs", ["graph"]),
    ("The command line's commands", ["sweep", "merge", "stability", "calibrate", "Output"]),
]


def _doc(obj) -> str:
    """The docstring in Markdown: Sphinx roles and double backticks as code spans."""
    text = inspect.cleandoc(obj.__doc__ or "").strip()
    text = re.sub(r":(?:class|func|meth|attr|mod):`~?([^`]+)`", r"`\1`", text)
    return text.replace("``", "`")


def _sig(obj) -> str:
    try:
        return str(inspect.signature(obj))
    except (TypeError, ValueError):
        return "(...)"


def _quote(text: str) -> List[str]:
    return [text, ""] if text else []


def members(cls) -> List[str]:
    """Public members defined by `cls` itself or a sosh base class, in definition order."""
    names = []
    for klass in reversed(cls.__mro__):
        if klass.__module__.startswith("sosh"):
            for n in vars(klass):
                if not n.startswith("_") and n not in names:
                    names.append(n)
    return names


def render() -> str:
    lines: List[str] = []
    for title, names in SECTIONS:
        lines += [f"### {title}", ""]
        for name in names:
            obj = getattr(sosh, name)
            if inspect.ismodule(obj):
                lines += [f"#### `sosh.{name}`", ""] + _quote(_doc(obj))
                for f in obj.__all__:
                    fn = getattr(obj, f)
                    lines += [f"- `sosh.{name}.{f}{_sig(fn)}`: " + _doc(fn).replace("\n", " "),
                              ""]
            elif inspect.isclass(obj):
                lines += [f"#### class `sosh.{name}`", ""] + _quote(_doc(obj))
                if not members(obj):
                    continue
                for m in members(obj):
                    attr = inspect.getattr_static(obj, m)
                    if isinstance(attr, property):
                        head = f"`{name}.{m}` (property)"
                        text = _doc(attr)
                    elif isinstance(attr, (classmethod, staticmethod)) or callable(attr):
                        head = f"`{name}.{m}{_sig(getattr(obj, m))}`"
                        text = _doc(getattr(obj, m))
                    else:
                        head = f"`{name}.{m}` = `{attr!r}`"
                        text = ""
                    lines.append(f"- {head}" + (": " + text.replace("\n", " ") if text else ""))
                lines.append("")
            else:
                lines += [f"#### `sosh.{name}{_sig(obj)}`", ""] + _quote(_doc(obj))
    return "\n".join(lines).rstrip() + "\n"


def current() -> str:
    text = DOC.read_text()
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    return text[start:end].strip("\n") + "\n"


def write() -> bool:
    text = DOC.read_text()
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    new = text[:start] + "\n" + render() + text[end:]
    if new != text:
        DOC.write_text(new)
        return True
    return False


if __name__ == "__main__":
    print("docs/python.md: API reference " + ("rewritten" if write() else "up to date"))
    sys.exit(0)
