"""The package's import graph (every import statement, function-local and TYPE_CHECKING ones included): a bus
service's folder imports no other service's or tool's folder, and no modules import one another in a loop.

The edges and the loop that exist today are listed as debt to remove (issue 22): a new one fails with the file
that adds it; one that is gone must leave the list, so the list stays true and only shrinks."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("protocols", "lab_config", "services")

#: (service, folder it imports) -> the module doing it, as of issue 21's last commit
KNOWN_SERVICE_EDGES = {
    ("camera", "bench"): "services/camera/commands.py",
    ("camera", "sim"): "services/camera/localize_bench.py",
    ("explorer", "camera"): "services/explorer/node.py",
    ("explorer", "launcher"): "services/explorer/exploration_run.py",
    ("explorer", "sim"): "services/explorer/in_process_floor.py",
    ("launcher", "monitor"): "services/launcher/lab_graph.py",
    ("learner", "camera"): "services/learner/noise_floor.py",
    ("learner", "explorer"): "services/learner/noise_floor.py",
    ("learner", "robot"): "services/learner/noise_floor.py",
    ("learner", "sim"): "services/learner/noise_floor.py",
    ("planner", "learner"): "services/planner/node.py",
    ("planner", "robot"): "services/planner/planning_cell.py",
    ("sim", "bench"): "services/sim/fidelity_bench.py",
    ("sim", "camera"): "services/sim/rendered_cell.py",
}
KNOWN_LOOPS: list[list[str]] = []  # lab_config.cell <-> services.service_config: gone (lab_config/blocks.py)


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


def _folders() -> tuple[set[str], set[str]]:
    """Bus services (a folder of services/ with a node.py) and tools (the other folders)."""
    folders = {p.parent.name for p in (REPO / "services").glob("*/__init__.py")}
    services = {f for f in folders if (REPO / "services" / f / "node.py").exists()}
    return services, folders - services


def _service_edges(graph: dict[str, set[str]]) -> dict[tuple[str, str], str]:
    services, tools = _folders()
    edges: dict[tuple[str, str], str] = {}
    for module, targets in sorted(graph.items()):
        parts = module.split(".")
        if len(parts) < 3 or parts[0] != "services" or parts[1] not in services:
            continue
        for target in sorted(targets):
            tparts = target.split(".")
            if len(tparts) > 1 and tparts[0] == "services" and tparts[1] != parts[1] and tparts[1] in services | tools:
                edges.setdefault((parts[1], tparts[1]), str(Path(*parts)) + ".py")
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


def test_no_new_service_to_service_import() -> None:
    edges = _service_edges(_graph())
    new = {k: v for k, v in edges.items() if k not in KNOWN_SERVICE_EDGES}
    assert not new, "a bus service imports another service or tool: " + "; ".join(
        f"{path} ({a} -> {b})" for (a, b), path in sorted(new.items())
    )
    gone = sorted(set(KNOWN_SERVICE_EDGES) - set(edges))
    assert not gone, f"these edges are gone: take them off KNOWN_SERVICE_EDGES: {gone}"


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
    edges = _service_edges(graph)
    assert edges == {("sim", "camera"): "services/sim/node.py"}
