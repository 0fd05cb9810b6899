"""The package reads in layers, and the layers are its folders: a module imports only from its
own folder or a folder below it, and no imports go round in a circle.

Bottom to top: cosil_jax/core (types), nets, storage, envs with the domain packages
(envs_mjx, envs_jax, envs_py), algorithms, training, tools, the public API
(cosil_jax/__init__.py), and cli. Read from the source with ast (nothing is imported),
imports inside functions included. `from pkg import name` counts as an import of the
submodule pkg.name when there is one, else of pkg; the implicit import of a parent
package's __init__ does not count.
"""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cosil_jax", "envs_mjx", "envs_jax", "envs_py")
# bottom to top; the domain packages sit beside cosil_jax/envs, whose adapters they use
LAYERS = (("core",), ("nets",), ("storage",), ("envs", "domains"), ("algorithms",), ("training",),
          ("tools",), ("api",), ("cli",))
DOMAIN_PACKAGES = PACKAGES[1:]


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


def layer_of(module: str) -> str:
    """The folder a module lives in: cosil_jax.nets.gru -> nets; cosil_jax itself -> api."""
    parts = module.split(".")
    if parts[0] in DOMAIN_PACKAGES:
        return "domains"
    return parts[1] if len(parts) > 1 else "api"


def rank(layer: str) -> int:
    return next((i for i, names in enumerate(LAYERS) if layer in names), -1)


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


def test_every_module_lives_in_a_layer_folder_and_imports_only_downward():
    graph = import_graph()
    unplaced = sorted(name for name in graph if rank(layer_of(name)) < 0)
    assert not unplaced, f"modules outside the layer folders {[n for names in LAYERS for n in names]}: {unplaced}"
    upward = sorted(f"{name} ({layer_of(name)}) imports {dep} ({layer_of(dep)})"
                    for name, deps in graph.items() for dep in deps
                    if rank(layer_of(dep)) > rank(layer_of(name)))
    assert not upward, "imports that go up a layer: " + "; ".join(upward)


def test_layer_rule_catches_an_upward_import(tmp_path):
    modules = {"cosil_jax": None, "cosil_jax.nets": None, "cosil_jax.nets.gru": None,
               "cosil_jax.training": None, "cosil_jax.training.train": None}
    source = tmp_path / "gru.py"
    source.write_text("from cosil_jax.training.train import make_train\n")
    (dep,) = _imports("cosil_jax.nets.gru", source, modules)
    assert rank(layer_of(dep)) > rank(layer_of("cosil_jax.nets.gru"))
    assert layer_of("envs_mjx.car_flag") == "domains" and rank("domains") == rank("envs")
    assert layer_of("cosil_jax") == "api" and rank("cli") > rank("api") > rank("tools")
