"""The public API cannot go stale: every name of `sosh.__all__` has a docstring, the stubs
(`sosh/__init__.pyi`) declare it with the same parameters, and docs/python.md carries the
reference generated from the docstrings (`python python/tests/apidoc.py` regenerates it)."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import apidoc
import sosh

STUB = Path(sosh.__file__).with_name("__init__.pyi")


def stub_nodes():
    tree = ast.parse(STUB.read_text())
    out = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            out.setdefault(node.name, node)
        elif isinstance(node, ast.ImportFrom):
            for a in node.names:
                out[a.asname or a.name] = node
    return out


def stub_bases(node: ast.ClassDef, stubs):
    """`node` and the stub classes it derives from, nearest first."""
    out = [node]
    for b in node.bases:
        if isinstance(b, ast.Name) and isinstance(stubs.get(b.id), ast.ClassDef):
            out += stub_bases(stubs[b.id], stubs)
    return out


def params(fn_node: ast.FunctionDef):
    a = fn_node.args
    names = [x.arg for x in a.posonlyargs + a.args]
    if a.vararg:
        names.append("*" + a.vararg.arg)
    names += [x.arg for x in a.kwonlyargs]
    if a.kwarg:
        names.append("**" + a.kwarg.arg)
    return names


def runtime_params(fn):
    out = []
    for p in inspect.signature(fn).parameters.values():
        prefix = {p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "")
        out.append(prefix + p.name)
    return out


def test_every_public_name_has_a_docstring():
    for name in sosh.__all__:
        obj = getattr(sosh, name)
        assert inspect.getdoc(obj), f"sosh.{name} has no docstring"
        if inspect.isclass(obj):
            for m in apidoc.members(obj):
                attr = inspect.getattr_static(obj, m)
                if isinstance(attr, property) or callable(attr) or isinstance(
                        attr, (classmethod, staticmethod)):
                    assert inspect.getdoc(getattr(obj, m)), f"sosh.{name}.{m} has no docstring"
        if inspect.ismodule(obj):
            for f in obj.__all__:
                assert inspect.getdoc(getattr(obj, f)), f"sosh.{name}.{f} has no docstring"


def test_the_stubs_declare_every_name_with_its_parameters():
    stubs = stub_nodes()
    for name in sosh.__all__:
        assert name in stubs, f"sosh.{name} is missing from {STUB.name}"
        obj, node = getattr(sosh, name), stubs[name]
        if inspect.isfunction(obj) and isinstance(node, ast.FunctionDef):
            assert params(node) == runtime_params(obj), name
        if inspect.isclass(obj):
            assert isinstance(node, ast.ClassDef), name
            defs = {}
            for klass in stub_bases(node, stubs):
                for n in klass.body:
                    if isinstance(n, ast.FunctionDef):
                        defs.setdefault(n.name, n)
            for m in apidoc.members(obj):
                attr = inspect.getattr_static(obj, m)
                if not (callable(attr) or isinstance(attr, (property, classmethod, staticmethod))):
                    continue
                assert m in defs, f"{name}.{m} is missing from the stub of {name}"
                if isinstance(attr, property):
                    continue
                want = runtime_params(getattr(obj, m))
                got = params(defs[m])
                if got and got[0] in ("self", "cls") and (not want or want[0] != got[0]):
                    got = got[1:]
                assert got == want, f"{name}.{m}: stub {got}, runtime {want}"


def test_every_name_is_in_the_reference_sections():
    listed = [n for _, names in apidoc.SECTIONS for n in names]
    assert sorted(listed) == sorted(sosh.__all__)


def test_docs_python_md_carries_the_current_reference():
    assert apidoc.current() == apidoc.render(), (
        "docs/python.md's API reference is stale: run `python python/tests/apidoc.py`")
    text = apidoc.DOC.read_text()
    for name in sosh.__all__:
        assert f"sosh.{name}" in text, name
