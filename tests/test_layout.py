"""The layout docs/architecture.md draws, checked on the source: imports point down the floors
(the core, tasks, experiment, analysis and motion, commands, sweeps), no module imports another
package's private names, sweeps/ holds launchers only, and no test imports sweeps/."""
import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
# floor of each part (a module may import its own floor and those below); the core is everything
# under mjx_mips/ that is not named here
FLOORS = {"mjx_mips": 0, "mjx_mips.methods": 0, "mjx_mips.tasks": 1, "mjx_mips.experiment": 2,
          "mjx_mips.analysis": 3, "mjx_mips.motion": 3, "mjx_mips.commands": 4, "mjx_mips.sweeps": 5}
NOT_ACROSS = {("mjx_mips.analysis", "mjx_mips.motion")}  # one floor, one way: motion's replay reads analysis' bound
FACADE = "mjx_mips"  # the package's __init__: `mjx_mips.train` is imported from the floor above, lazily (__getattr__)


def _modules() -> dict[str, pathlib.Path]:
    """{dotted name: file} of the installed package (tasks/ and sweeps/ as mjx_mips.tasks, mjx_mips.sweeps)."""
    out = {}
    for top, name in ((ROOT / "mjx_mips", "mjx_mips"), (ROOT / "tasks", "mjx_mips.tasks"), (ROOT / "sweeps", "mjx_mips.sweeps")):
        for f in top.rglob("*.py"):
            parts = f.relative_to(top).with_suffix("").parts
            out[".".join((name, *parts)).removesuffix(".__init__")] = f
    return out


def _part(module: str) -> str:
    """The FLOORS key a module belongs to (its longest prefix there)."""
    return max((k for k in FLOORS if module == k or module.startswith(k + ".")), key=len)


def _imports(f: pathlib.Path):
    """(module imported, names taken from it) of every import in a file, the lazy ones in functions included."""
    for node in ast.walk(ast.parse(f.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, []
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module, [a.name for a in node.names]


def test_imports_point_down_and_private_names_stay_in_their_package():
    bad = []
    for name, f in _modules().items():
        mine = _part(name)
        for module, names in _imports(f):
            if not module.startswith("mjx_mips"):
                continue
            theirs = _part(module)
            if name != FACADE and (FLOORS[theirs] > FLOORS[mine] or (mine, theirs) in NOT_ACROSS):
                bad.append(f"{name} imports {module} (floor {FLOORS[theirs]} from {FLOORS[mine]})")
            package = module.rsplit(".", 1)[0] if any(p.startswith("_") for p in module.split(".")) else None
            if package is not None and not name.startswith(package):
                bad.append(f"{name} imports the private module {module}")
            bad += [f"{name} imports the private name {module}.{n}" for n in names if n.startswith("_") and n != "__version__"]
    assert not bad, "\n".join(bad)


def test_the_core_never_imports_the_tasks():
    """The core sees a task only as a TaskSpec (docs/architecture.md)."""
    bad = [f"{name} imports {module}" for name, f in _modules().items() if FLOORS[_part(name)] == 0
           for module, _ in _imports(f) if module == "mjx_mips.tasks" or module.startswith("mjx_mips.tasks.")]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("launcher", sorted(p.name for p in (ROOT / "sweeps").glob("*.py") if p.stem not in ("__init__", "run")))
def test_each_sweeps_script_only_launches_its_command(launcher):
    """sweeps/<name>.py: a docstring and one `if __name__ == "__main__":` that installs the
    interrupt handler, imports mjx_mips.commands.<name> and runs its main; nothing defined there."""
    stem = launcher.removesuffix(".py")
    tree = ast.parse((ROOT / "sweeps" / launcher).read_text())
    docstring, guard = tree.body
    assert isinstance(docstring, ast.Expr) and isinstance(docstring.value, ast.Constant)
    assert isinstance(guard, ast.If) and ast.unparse(guard.test) == "__name__ == '__main__'"
    code = ast.unparse(guard)
    assert f"from mjx_mips.commands import {stem}" in code and f"interrupts.run_main({stem}.main" in code, code
    assert code.index("interrupts.install()") < code.index("from mjx_mips.commands import"), code
    assert not any(isinstance(n, (ast.FunctionDef, ast.ClassDef)) for n in ast.walk(tree))


def test_no_test_imports_sweeps():
    """Tests import the package (mjx_mips.commands, .analysis, .motion); sweeps/ is run as a user runs it."""
    bad = [f"{f.name} imports {module}" for f in sorted(ROOT.joinpath("tests").glob("*.py"))
           for module, _ in _imports(f) if module.split(".")[0] == "sweeps" or module.startswith("mjx_mips.sweeps")]
    assert not bad, "\n".join(bad)


def test_no_test_imports_another_test():
    """What several tests share lives in tests/_builders.py, the fixtures in conftest.py, the
    float64 references in mjx_mips/oracles.py: a test file is never another's library."""
    bad = [f"{f.name} imports {module}" for f in sorted(ROOT.joinpath("tests").glob("*.py"))
           for module, _ in _imports(f) if module.split(".")[0].startswith("test_")]
    assert not bad, "\n".join(bad)


def _imported_modules(f: pathlib.Path, modules: dict[str, pathlib.Path]) -> set[str]:
    """The package's modules a file imports (`from pkg import mod` names mod; `from mod import name`, mod)."""
    out = set()
    for module, names in _imports(f):
        for full in [f"{module}.{n}" for n in names if f"{module}.{n}" in modules] or [module]:
            while full and full not in modules:
                full = full.rpartition(".")[0]
            if full:
                out.add(full)
    return out


def test_no_modules_import_each_other_in_a_circle():
    """Imports form no cycle, lazy ones included (config, sinks and store did: config checked the
    log sink, the sink wrote through the store, the store read the configuration)."""
    modules = _modules()
    graph = {name: _imported_modules(f, modules) - {name} for name, f in modules.items()}
    done, path, cycles = set(), [], []

    def visit(name: str) -> None:
        if name in path:
            cycles.append(" -> ".join(path[path.index(name):] + [name]))
            return
        if name in done:
            return
        path.append(name)
        for dep in sorted(graph[name]):
            visit(dep)
        path.pop()
        done.add(name)

    for name in sorted(graph):
        visit(name)
    assert not cycles, "\n".join(cycles)
