"""The layers import only downward, and no module imports itself round a cycle.

    cvtbench                       the public Python API (on top)
    tools                          commands, runners, logs, analysis, reports
    ecu | plant_emulator           the TCU and the vehicle: never each other
    dbc                            the contract: DBC, codec, E2E, receive checks
    cvtbase                        errors, strict YAML/CSV, the jit helper

Inside tools, the subcommands (``tools.commands.X``: parse, call the
library, print) never import each other: what two commands share is library
code, below them.

Every import counts, at module level or inside a function, so a lazy import
can't hide an upward one.  ``check_tree`` is also run on a made-up tree with
an upward import, a cycle and one command importing another, to show that
the check can fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: package -> the project packages it may import (itself included)
ALLOWED: dict[str, set[str]] = {
    "cvtbase": {"cvtbase"},
    "dbc": {"cvtbase", "dbc"},
    "ecu": {"cvtbase", "dbc", "ecu"},
    "plant_emulator": {"cvtbase", "dbc", "plant_emulator"},
    "tools": {"cvtbase", "dbc", "ecu", "plant_emulator", "tools"},
    "cvtbench": {"cvtbase", "dbc", "ecu", "plant_emulator", "tools", "cvtbench"},
}
#: the subcommands' package: its modules may not import one another
COMMANDS = "tools.commands"


def module_name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(root: Path, path: Path) -> set[str]:
    """Project modules that ``path`` imports (absolute names)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    me = module_name(root, path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            found.add(mod)
            found.update(f"{mod}.{alias.name}" for alias in node.names)
    return {m for m in found if m.split(".")[0] in ALLOWED}


def check_tree(root: Path) -> list[str]:
    """Every upward import, every command importing another and every import cycle
    under ``root``, one line each."""
    modules = {module_name(root, p): p for pkg in ALLOWED if (root / pkg).is_dir()
               for p in sorted((root / pkg).rglob("*.py"))}
    problems: list[str] = []
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        layer = name.split(".")[0]
        deps = imports_of(root, path)
        for dep in sorted(deps):
            if dep.split(".")[0] not in ALLOWED[layer]:
                problems.append(f"{path.relative_to(root)}: {layer} imports {dep} (upward)")
            if name.startswith(COMMANDS + ".") and dep.startswith(COMMANDS + ".") \
                    and dep != name and not dep.startswith(name + "."):
                problems.append(f"{path.relative_to(root)}: command {name} imports {dep} "
                                "(commands do not import each other)")
        graph[name] = {d for d in deps if d in modules and d != name}
    # cycles between modules (a package's __init__ importing its own modules is fine)
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph[node]):
            if node.startswith(dep + "."):
                continue  # a module imports its own package's __init__
            if state.get(dep) == 1:
                cycle = stack[stack.index(dep):] + [dep]
                problems.append("import cycle: " + " -> ".join(cycle))
            elif dep not in state:
                visit(dep)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return problems


#: known problems being removed (must end empty)
KNOWN: set[str] = set()


def test_layers_import_only_downward_and_without_cycles() -> None:
    problems = [p for p in check_tree(ROOT) if p not in KNOWN]
    assert not problems, "\n".join(problems)


def test_the_check_fails_on_an_upward_import_and_a_cycle(tmp_path: Path) -> None:
    for pkg in ("cvtbase", "dbc", "ecu", "plant_emulator", "tools", "tools/commands",
                "tools/analysis", "cvtbench"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("")
    (tmp_path / "cvtbase" / "errors.py").write_text("from tools.cli import main\n")
    (tmp_path / "ecu" / "node.py").write_text("def f():\n    import plant_emulator.plant\n")
    (tmp_path / "plant_emulator" / "a.py").write_text("from plant_emulator import b\n")
    (tmp_path / "plant_emulator" / "b.py").write_text("from . import a\n")
    (tmp_path / "dbc" / "codec.py").write_text("from cvtbase import errors\n")
    (tmp_path / "tools" / "commands" / "hil.py").write_text(
        "def run():\n    from tools.commands.analyze import analyze_log\n")
    (tmp_path / "tools" / "commands" / "replay.py").write_text("from . import analyze\n")
    (tmp_path / "tools" / "commands" / "analyze.py").write_text(
        "from tools.analysis.analyze import analyze\n")
    (tmp_path / "tools" / "analysis" / "analyze.py").write_text("def analyze():\n    pass\n")
    (tmp_path / "tools" / "analysis" / "api.py").write_text("import cvtbench\n")
    (tmp_path / "cvtbench" / "__init__.py").write_text(
        "from tools.analysis.analyze import analyze\n")
    problems = check_tree(tmp_path)
    assert any("cvtbase imports tools.cli" in p for p in problems), problems
    assert any("ecu imports plant_emulator.plant" in p for p in problems), problems
    assert any(p.startswith("import cycle: plant_emulator.a -> plant_emulator.b") for p in problems)
    assert not any("dbc/codec.py" in p for p in problems)
    assert any("command tools.commands.hil imports tools.commands.analyze" in p
               for p in problems), problems
    assert any("command tools.commands.replay imports tools.commands.analyze" in p
               for p in problems), problems
    assert not any("tools/commands/analyze.py" in p for p in problems), problems
    assert any("tools imports cvtbench" in p for p in problems), problems
    assert not any(p.startswith("cvtbench/") for p in problems), problems


def test_the_api_package_exists_and_the_commands_do_not_import_it() -> None:
    """``cvtbench`` (the Python API) is on top; the commands reach the same
    functions in ``tools`` (checked above: nothing in tools imports cvtbench)."""
    assert (ROOT / "cvtbench" / "__init__.py").is_file()
    deps = imports_of(ROOT, ROOT / "cvtbench" / "__init__.py")
    assert "tools.sim.simulate.simulate" in deps
