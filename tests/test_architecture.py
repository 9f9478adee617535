"""The redesign's rules, checked on the source: no import cycle (imports inside functions count), no
private name imported across modules, and no ``isinstance`` over controller types outside the
problem-file factory."""

import ast
import functools

from conftest import ROOT

PKG = ROOT / "mpcgen"
CONTROLLER_CLASSES = {"OptimalGPC", "ConstrainedOGPC", "SaturatedOGPC", "ClarkeGPC", "ConstrainedClarkeGPC",
                      "StronglyStableGPC", "SelfTuningGPC", "MPC", "StaticFeedback"}


@functools.lru_cache(maxsize=None)
def _tree(path):
    """The parsed source of a module (parsed once for all the rules)."""
    return ast.parse(path.read_text())


def _modules():
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _imports(mods):
    """module -> {(imported module, name or None)}, module level and inside functions."""
    out = {}
    for m, p in mods.items():
        tree = _tree(p)
        base = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    b = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                    target = ".".join(b + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target.startswith("mpcgen"):
                    for a in node.names:
                        full = f"{target}.{a.name}"
                        found.add((full, None) if full in mods else (target, a.name))
            elif isinstance(node, ast.Import):
                found |= {(a.name, None) for a in node.names if a.name.startswith("mpcgen")}
        out[m] = found
    return out


def test_no_import_cycle():
    mods = _modules()
    graph = {m: {t for t, _ in deps if t in mods and t != m} for m, deps in _imports(mods).items()}
    state, stack = {}, []

    def visit(v):
        state[v] = 1
        stack.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(w):] + [w]))
            if w not in state:
                visit(w)
        stack.pop()
        state[v] = 2

    for v in sorted(graph):
        if v not in state:
            visit(v)


def test_no_private_name_imported_across_modules():
    bad = [(m, t, n) for m, deps in _imports(_modules()).items() for t, n in deps
           if n is not None and n.startswith("_") and not n.startswith("__")]
    assert bad == []


def test_qp_package_imports_neither_control_nor_codegen():
    mods = _modules()
    for m, deps in _imports(mods).items():
        if m == "mpcgen.qp" or m.startswith("mpcgen.qp."):
            assert not [t for t, _ in deps if t.startswith(("mpcgen.control", "mpcgen.codegen"))], m


def test_no_isinstance_over_controller_types_outside_the_factory():
    """The simulator, the CLI, code generation and the studies ask the controller (its contract)."""
    for p in PKG.rglob("*.py"):
        rel = p.relative_to(PKG).as_posix()
        if rel.startswith("control/"):
            continue          # a controller may check what it is given
        for node in ast.walk(_tree(p)):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance":
                names = {n.id for n in ast.walk(node.args[1]) if isinstance(n, ast.Name)} | \
                        {n.attr for n in ast.walk(node.args[1]) if isinstance(n, ast.Attribute)}
                assert not names & CONTROLLER_CLASSES, f"{rel}:{node.lineno} asks isinstance of {names}"


def test_every_controller_type_is_in_the_registry():
    from mpcgen.app.problem import CONTROLLER_BUILDERS, CONTROLLER_SCHEMAS

    assert set(CONTROLLER_BUILDERS) == set(CONTROLLER_SCHEMAS)
