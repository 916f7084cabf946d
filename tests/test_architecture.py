"""The code's shape, checked: every object's private state is touched only by its owner, no module
reaches into another's ``__dict__``, and the world stays a façade.

"Owner" is the file that defines the private name: ``x._name`` outside ``self``/``cls`` is allowed
only in a file that itself defines ``_name`` (a class of that file reading another instance of
itself, as ``Body.__eq__`` does). Anything else reads through a public attribute or method.
"""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
CHECKED = ("warpbody", "kernels", "tests", "bench", "examples")
WORLD_LINES = 465  # the façade's budget (issue 14: 450; issue 20 added the many-worlds forwards)
# Private names of the standard library that a test may read: argparse has no public way to list a
# parser's options (tests/test_examples.py checks every example option has a help text).
STDLIB_PRIVATE = {"_actions", "_option_string_actions", "_HelpAction"}


def _python_files():
    for top in CHECKED:
        yield from sorted((ROOT / top).rglob("*.py"))


def _defined_names(tree):
    """Private names a file defines: functions, classes, module or class assignments, attributes
    assigned on any object, and ``__slots__`` entries."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) and \
                isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
            names.add(node.attr)
        elif isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__slots__"
                                                  for t in node.targets):
            names.update(e.value for e in ast.walk(node.value) if isinstance(e, ast.Constant)
                         and isinstance(e.value, str))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "setattr" \
                and len(node.args) > 1 and isinstance(node.args[1], ast.Constant):
            names.add(node.args[1].value)
        elif isinstance(node, ast.alias):
            names.add(node.asname or node.name.split(".")[0])
    return {n for n in names if isinstance(n, str) and n.startswith("_")}


def _foreign_private_reads(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    own = _defined_names(tree)
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        name = node.attr
        if name == "__dict__":
            found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
            continue
        if not name.startswith("_") or name.startswith("__"):
            continue
        if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
            continue
        if name in own or name in STDLIB_PRIVATE:
            continue
        found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    for node in ast.walk(tree):  # vars(obj) is __dict__ by another name
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "vars" and \
                node.args and not (isinstance(node.args[0], ast.Name) and node.args[0].id in ("self", "cls")):
            found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    return found


def test_no_module_touches_another_objects_private_state():
    found = [hit for path in _python_files() for hit in _foreign_private_reads(path)]
    assert not found, "private attributes read outside their owner:\n" + "\n".join(found)


@pytest.mark.parametrize("snippet", ["x._world", "obj.__dict__", "vars(obj)"])
def test_the_check_sees_a_foreign_read(tmp_path, snippet):
    probe = tmp_path / "probe.py"
    probe.write_text(f"def f(x, obj):\n    return {snippet}\n")
    global ROOT
    old, ROOT = ROOT, tmp_path
    try:
        assert _foreign_private_reads(probe)
    finally:
        ROOT = old


def test_an_owner_may_read_its_own_private_state(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("class A:\n    def __init__(self):\n        self._w = 1\n\n"
                     "    def __eq__(self, other):\n        return other._w == self._w\n")
    global ROOT
    old, ROOT = ROOT, tmp_path
    try:
        assert _foreign_private_reads(probe) == []
    finally:
        ROOT = old


def test_world_is_a_facade():
    lines = (ROOT / "warpbody" / "world.py").read_text().splitlines()
    assert len(lines) < WORLD_LINES, f"warpbody/world.py has {len(lines)} lines"
    tree = ast.parse("\n".join(lines))
    world = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "World")
    # no kernel launches in the façade: the stages and the body API launch them
    launches = [n.lineno for n in ast.walk(world) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
                and n.func.attr in ("launch", "capture_launch", "capture_while", "capture_if")]
    assert not launches, f"World launches kernels itself at lines {launches}"


def test_every_name_the_readme_uses_exists():
    """The README's ``wb.X`` names and ``world.x`` calls (code blocks and inline code alike) are
    the public API: each must resolve."""
    import re

    import warpbody as wb

    readme = (ROOT / "README.md").read_text()
    names = sorted(set(re.findall(r"\bwb\.([A-Za-z_][A-Za-z0-9_]*)", readme)))
    missing = [n for n in names if not hasattr(wb, n)]
    assert len(names) > 30 and not missing, f"README names missing from warpbody: {missing}"
    calls = sorted(set(re.findall(r"(?<![/\w.])world\.([a-z][a-z0-9_]*)(?!\.py)", readme)) - {"py"})
    world = wb.World()
    missing = [n for n in calls if not hasattr(world, n)]
    assert len(calls) > 20 and not missing, f"README world attributes missing: {missing}"


def test_every_mutation_entry_still_plants_its_bug():
    """tests/mutations.py plants each bug by replacing one snippet; a snippet the code no longer
    contains (exactly once) makes its entry a "bad entry" that guards nothing. Six had gone stale
    before this check (2026-12-17): it fails the fast suite at the change that stales one."""
    import sys

    sys.path.insert(0, str(ROOT / "tests"))
    import mutations

    stale = [(m.name, (ROOT / m.path).read_text().count(m.old)) for m in mutations.MUTATIONS
             if (ROOT / m.path).read_text().count(m.old) != 1]
    assert not stale, f"mutation snippets found other than once (name, count): {stale}"
