"""The package's import graph: no cycles, no CLI below the CLI, light core."""

import ast
import pathlib
import subprocess
import sys

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "mjx_bite"


def module_name(path: pathlib.Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: pathlib.Path, modules: set[str]) -> set[str]:
    """The package modules a file imports anywhere (function-level included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        found |= {n for n in names if n in modules}
    return found


def graph() -> dict[str, set[str]]:
    """module -> the package modules it imports.

    `from pkg import sub` counts as importing pkg.sub; a module's own parent
    packages are left out (Python has run them before the module, so they
    never close a cycle).
    """
    files = sorted(PACKAGE.rglob("*.py"))
    modules = {module_name(f) for f in files}
    edges = {}
    for f in files:
        name = module_name(f)
        deps = imports(f, modules)
        deps = {d for d in deps if not any(s.startswith(d + ".") for s in deps)}
        edges[name] = {d for d in deps if d != name and not name.startswith(d + ".")}
    return edges


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One import cycle [a, b, ..., a] of the graph, or None (depth-first)."""
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        for dep in sorted(edges.get(node, ())):
            if state.get(dep) == 1:
                return stack[stack.index(dep) :] + [dep]
            if dep not in state:
                found = visit(dep, stack + [dep])
                if found:
                    return found
        state[node] = 2
        return None

    for module in sorted(edges):
        if module not in state:
            found = visit(module, [module])
            if found:
                return found
    return None


def test_no_import_cycle():
    cycle = find_cycle(graph())
    assert cycle is None, " -> ".join(cycle)


def test_the_walker_finds_a_hidden_cycle():
    edges = {"env": {"commands.protocol"}, "commands.protocol": {"protocol"}}
    assert find_cycle(edges) is None
    edges["protocol"] = {"env"}
    cycle = find_cycle(edges)  # starts at the first module in sorted order
    assert cycle == ["commands.protocol", "protocol", "env", "commands.protocol"]


def test_only_the_cli_imports_the_commands():
    edges = graph()
    importers = {
        m
        for m, deps in edges.items()
        if any(d.startswith("mjx_bite.commands") for d in deps)
        and not m.startswith("mjx_bite.commands")
    }
    assert importers <= {"mjx_bite.cli"}, importers


def test_the_core_and_the_tables_load_no_mujoco():
    code = (
        "import sys\n"
        "import mjx_bite.bandits, mjx_bite.outcome_table, mjx_bite.perception.table\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'mujoco'))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]", out.stdout
