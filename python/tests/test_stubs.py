"""The type stubs name what the compiled module has, no more, no less."""
import ast
import os

import quadcore
from quadcore import _quadcore

STUB = os.path.join(os.path.dirname(quadcore.__file__), "_quadcore.pyi")


def stub_names():
    tree = ast.parse(open(STUB).read())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and node.target.id.isupper():
            top.add(node.target.id)
    return top, members


def test_the_stubs_match_the_module():
    top, members = stub_names()
    assert top == set(_quadcore.__all__)
    for cls, names in members.items():
        have = {n for n in dir(getattr(_quadcore, cls)) if not n.startswith("_")}
        assert names - {"__init__"} == have, cls
    # The package re-exports the module and adds the single-machine search.
    assert set(quadcore.__all__) == top | {"search"}
    assert os.path.exists(os.path.join(os.path.dirname(STUB), "py.typed"))
