"""The package reads in layers: every module names its layer in its docstring, imports
only from its own layer or below, and no imports go round in a circle.

Read from the source with ast (nothing is imported), imports inside functions included.
`from pkg import name` counts as an import of the submodule pkg.name when there is one,
else of pkg; the implicit import of a parent package's __init__ does not count.
"""
import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cosil_jax", "envs_mjx", "envs_jax", "envs_py")
LAYERS = ("types", "pieces", "losses", "assembly", "tools")  # bottom to top
LAYER_LINE = re.compile(r"^Layer: (\w+)\.", re.MULTILINE)


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _imports(name: str, path: Path, modules) -> set[str]:
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                targets.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base)
    resolved = set()
    for target in targets:
        while target and target not in modules:
            target = target.rpartition(".")[0]
        if target and target != name:
            resolved.add(target)
    return resolved


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def find_cycle(graph: dict[str, set[str]]):
    """One import cycle as a list of modules (first == last), or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def layer_of(path: Path) -> str:
    docstring = ast.get_docstring(ast.parse(path.read_text())) or ""
    match = LAYER_LINE.search(docstring)
    return match.group(1) if match else ""


def test_no_import_cycles():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_cycle_finder_names_the_modules_of_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set()}
    assert find_cycle(graph) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_relative_and_submodule_imports_resolve(tmp_path):
    modules = {"pkg": None, "pkg.a": None, "pkg.b": None}
    source = tmp_path / "a.py"
    source.write_text("from . import b\nfrom pkg import thing\ndef f():\n    import pkg.b\n")
    assert _imports("pkg.a", source, modules) == {"pkg.b", "pkg"}


def test_every_module_names_its_layer_and_imports_only_downward():
    modules, graph = _modules(), import_graph()
    layers = {name: layer_of(path) for name, path in modules.items()}
    unnamed = sorted(name for name, layer in layers.items() if layer not in LAYERS)
    assert not unnamed, f"modules without a 'Layer: <{'|'.join(LAYERS)}>.' line in their docstring: {unnamed}"
    upward = sorted(f"{name} ({layers[name]}) imports {dep} ({layers[dep]})"
                    for name, deps in graph.items() for dep in deps
                    if LAYERS.index(layers[dep]) > LAYERS.index(layers[name]))
    assert not upward, "imports that go up a layer: " + "; ".join(upward)
