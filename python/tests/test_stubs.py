"""The type stubs describe the compiled module as it is: every public class, method, property and function the
module has is in `_wholearm.pyi` and nothing more, and every one has a docstring."""

import ast
import pathlib

import wholearm
from wholearm import _wholearm

STUBS = pathlib.Path(wholearm.__file__).with_name("_wholearm.pyi")


def stub_names():
    tree = ast.parse(STUBS.read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            members[node.name] = {
                n.name if isinstance(n, ast.FunctionDef) else n.target.id
                for n in node.body
                if isinstance(n, ast.FunctionDef) or (isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name))
            }
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
    return top, members


def public(names):
    return {n for n in names if not n.startswith("_") or n in ("__len__", "__init__")}


def test_the_stubs_list_exactly_the_module():
    top, members = stub_names()
    runtime = public(dir(_wholearm))
    aliases = {"ArrayLike", "Array", "PathLike"}
    assert public(top) - aliases == runtime and "__version__" in top
    for name, stubbed in members.items():
        cls = getattr(_wholearm, name)
        if issubclass(cls, BaseException):
            continue
        have = public(n for n in dir(cls) if n not in dir(object)) | ({"__init__"} & stubbed)
        assert public(stubbed) == have, name


def test_every_public_callable_has_a_docstring():
    for name in public(dir(_wholearm)):
        obj = getattr(_wholearm, name)
        if callable(obj):
            assert obj.__doc__, name
        if isinstance(obj, type) and not issubclass(obj, BaseException):
            for member in public(n for n in dir(obj) if n not in dir(object)):
                assert getattr(obj, member).__doc__ or member == "CONFIG_KEYS", f"{name}.{member}"
