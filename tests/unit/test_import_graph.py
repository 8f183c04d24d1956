"""The package's layers, from its import graph (every import statement, function-local and TYPE_CHECKING ones
included): `protocols` imports only itself; `lab_config` protocols; `services.runtime` both; a bus service's
folder (`services/<name>/` with a node.py) those three and itself; the tools (`services/tools/`) anything. No
modules import one another in a loop.

Edges that break a layer today are listed as debt to remove (issue 22): a new one fails with the file that adds
it; one that is gone must leave the list, so the list stays true and only shrinks."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("protocols", "lab_config", "services")

#: (layer, the layer or folder it imports) -> the first module doing it
KNOWN_EDGES: dict[tuple[str, str], str] = {
    # the Foxglove view draws the cell from lab_config's CellConfig (a TYPE_CHECKING import only); the recorder
    # (a service) and the MCAP writer need the view, so it cannot move up
    ("protocols", "lab_config"): "protocols/foxglove_view.py",
}
KNOWN_LOOPS: list[list[str]] = []


def _modules() -> dict[str, Path]:
    mods = {}
    for package in PACKAGES:
        for path in (REPO / package).rglob("*.py"):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = path
    return mods


def _imports(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """The package's modules that `name` imports anywhere in its text."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in mods)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*parent, base] if base else parent)
            for alias in node.names:
                full = f"{base}.{alias.name}"
                if full in mods:
                    out.add(full)
                elif base in mods:
                    out.add(base)
    out.discard(name)
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: _imports(name, path, mods) for name, path in mods.items()}


def _bus_services() -> set[str]:
    return {p.parent.name for p in (REPO / "services").glob("*/node.py")}


def _layer(module: str, services: set[str]) -> str:
    """`protocols`, `lab_config`, `runtime`, `tools`, a bus service's name, or `services` (anything else there)."""
    parts = module.split(".")
    if parts[0] != "services":
        return parts[0]
    if len(parts) > 1 and (parts[1] in services or parts[1] in ("runtime", "tools")):
        return parts[1]
    return "services"


def _allowed(layer: str, services: set[str]) -> set[str]:
    below = {"protocols": {"protocols"}, "lab_config": {"protocols", "lab_config"}}
    if layer in below:
        return below[layer]
    if layer == "runtime":
        return {"protocols", "lab_config", "runtime"}
    if layer in services:
        return {"protocols", "lab_config", "runtime", layer}
    return {"protocols", "lab_config", "runtime", "tools", "services", *services}


def _layer_edges(graph: dict[str, set[str]], services: set[str] | None = None) -> dict[tuple[str, str], str]:
    services = _bus_services() if services is None else services
    edges: dict[tuple[str, str], str] = {}
    for module, targets in sorted(graph.items()):
        layer = _layer(module, services)
        for target in sorted(targets):
            to = _layer(target, services)
            if to not in _allowed(layer, services):
                edges.setdefault((layer, to), module.replace(".", "/") + ".py")
    return edges


def _loops(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    loops: list[list[str]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    loops.append(sorted(component))
    return sorted(loops)


def test_no_new_import_across_layers() -> None:
    edges = _layer_edges(_graph())
    new = {k: v for k, v in edges.items() if k not in KNOWN_EDGES}
    assert not new, "an import breaks the layers: " + "; ".join(
        f"{path} ({a} -> {b})" for (a, b), path in sorted(new.items())
    )
    gone = sorted(set(KNOWN_EDGES) - set(edges))
    assert not gone, f"these edges are gone: take them off KNOWN_EDGES: {gone}"


def test_no_new_import_loop() -> None:
    loops = _loops(_graph())
    new = [loop for loop in loops if loop not in KNOWN_LOOPS]
    assert not new, f"modules that import one another in a loop: {new}"
    gone = [loop for loop in KNOWN_LOOPS if loop not in loops]
    assert not gone, f"these loops are gone: take them off KNOWN_LOOPS: {gone}"


def test_the_checks_see_an_edge_and_a_loop() -> None:
    """The graph functions find what they look for (a check that finds nothing on any input is no check)."""
    graph = {
        "services.sim.node": {"services.camera.frames", "protocols.topics"},
        "services.camera.frames": {"services.camera.node"},
        "services.camera.node": {"services.camera.frames"},
        "protocols.topics": set(),
    }
    assert _loops(graph) == [["services.camera.frames", "services.camera.node"]]
    edges = _layer_edges(graph, {"sim", "camera"})
    assert edges == {("sim", "camera"): "services/sim/node.py"}
    assert _layer_edges({"lab_config.loader": {"services.runtime.goal_line"}}, set()) == {
        ("lab_config", "runtime"): "lab_config/loader.py"
    }
    assert _layer_edges({"services.runtime.plots": {"services.tools.bench"}}, set()) == {
        ("runtime", "tools"): "services/runtime/plots.py"
    }
    assert not _layer_edges({"services.tools.demo.run": {"services.sim.node", "services.runtime.plots"}}, {"sim"})
