"""The package's layers: every import points down a layer, and no module-level import cycle.

Layers, bottom to top (a module may import its own layer and any layer below):
base (the top-level shared modules) < plant, learn < sensing < control < sim, render < integrations
< experiments < cli. Imports inside functions count too: a lazy import is still a dependency.
"""
import ast
from pathlib import Path

import simcar

PACKAGE = Path(simcar.__file__).resolve().parent
RANK = {"base": 0, "plant": 1, "learn": 1, "sensing": 2, "control": 3, "sim": 4, "render": 4, "integrations": 5,
        "experiments": 6, "cli": 7}


def layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1 or parts[1] in ("__init__", "__main__"):
        return "cli" if parts[-1] == "__main__" else "base"
    head = parts[1]
    if head in RANK:
        return head
    return "base"


def modules() -> dict[str, Path]:
    out = {}
    for f in PACKAGE.rglob("*.py"):
        rel = f.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts)
        out[name.removesuffix(".__init__")] = f
    return out


def imports(path: Path, top_level_only: bool = False) -> set[str]:
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    found = set()
    for node in nodes:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("simcar"):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("simcar"))
    return found


def test_the_layers_are_known():
    for name in modules():
        assert layer(name) in RANK, name


def test_every_import_points_down_a_layer():
    wrong = []
    for name, path in modules().items():
        own = layer(name)
        for target in imports(path):
            other = layer(target)
            if other != own and RANK[other] >= RANK[own]:   # up, or sideways to another layer
                wrong.append(f"{name} ({own}) imports {target} ({other})")
    assert not wrong, "\n".join(wrong)


def test_no_import_cycle_at_module_level():
    mods = modules()
    graph = {name: {t for t in imports(path, top_level_only=True) if t in mods and t != name}
             for name, path in mods.items()}
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack + [node, nxt]))
            if nxt not in state:
                visit(nxt, stack + [node])
        state[node] = 2

    for node in graph:
        if node not in state:
            visit(node, [])


def test_the_architecture_page_lists_every_subpackage():
    page = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    section = page.split("## The layers", 1)[1].split("\n## ", 1)[0]
    for sub in sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()):
        assert f"`{sub}/`" in section, f"docs/architecture.md's layers do not list simcar/{sub}/"
