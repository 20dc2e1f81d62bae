"""The house rules for imports (CONTRIBUTING.md): rooms import downwards only, no
circles anywhere (module level or inside functions), the exact solver without MuJoCo,
and a cheap start: ``import vcrw_mj`` and the reference engine's commands load none
of the heavy libraries until they are used."""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from waiting import HANG_S

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("vcrw_mj", "reference_solver")

#: Rooms from the bottom up; a module may import its own room and the rooms below.
ROOMS = [("reference_solver",), ("vcrw_mj.version",), ("vcrw_mj.engine",),
         ("vcrw_mj.registry",), ("vcrw_mj.outputs",), ("vcrw_mj.gym",), ("vcrw_mj.studies",),
         ("vcrw_mj.api", "vcrw_mj"), ("vcrw_mj.cli", "vcrw_mj.__main__")]
HEAVY = ("mujoco", "matplotlib", "dask", "distributed", "foxglove", "mcap", "pyarrow",
         "imageio_ffmpeg", "tqdm")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Every project module that ``name`` imports anywhere in its file."""
    is_pkg = path.name == "__init__.py"
    base = name if is_pkg else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                up = base.split(".")[:len(base.split(".")) - (node.level - 1)]
                mod = ".".join(up + ([mod] if mod else []))
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod
                       for a in node.names]
        else:
            continue
        out |= {t for t in targets if t in known and t != name}
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {n: _imports(n, p, known) for n, p in mods.items()}


def _room(name: str) -> int:
    best = None
    for i, prefixes in enumerate(ROOMS):
        for pre in prefixes:
            if name == pre or name.startswith(pre + "."):
                if best is None or len(pre) > best[1]:
                    best = (i, len(pre))
    assert best is not None, f"{name} is in no room of CONTRIBUTING.md"
    return best[0]


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def test_no_import_cycles():
    cycle = _find_cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_rooms_import_downwards_only():
    bad = [f"{a} -> {b}" for a, targets in _graph().items() for b in targets
           if _room(b) > _room(a)]
    assert not bad, "upward imports: " + ", ".join(sorted(bad))


def test_the_checker_sees_function_level_imports_and_cycles(tmp_path):
    """The checker itself: an import inside a function is an edge, and a circle
    through it is found."""
    pkg = tmp_path / "vcrw_mj"
    pkg.mkdir()
    (pkg / "a.py").write_text("def f():\n    from vcrw_mj.b import g\n")
    (pkg / "b.py").write_text("from . import a\n")
    known = {"vcrw_mj.a", "vcrw_mj.b"}
    graph = {"vcrw_mj.a": _imports("vcrw_mj.a", pkg / "a.py", known),
             "vcrw_mj.b": _imports("vcrw_mj.b", pkg / "b.py", known)}
    assert graph == {"vcrw_mj.a": {"vcrw_mj.b"}, "vcrw_mj.b": {"vcrw_mj.a"}}
    assert _find_cycle(graph) == ["vcrw_mj.a", "vcrw_mj.b", "vcrw_mj.a"]


def test_reference_solver_never_imports_mujoco_or_vcrw_mj():
    for name, path in _modules().items():
        if not name.startswith("reference_solver"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                mods = ([a.name for a in node.names] if isinstance(node, ast.Import)
                        else [node.module or ""])
                for m in mods:
                    assert m.split(".")[0] not in ("mujoco", "vcrw_mj"), (name, m)


def _loaded_after(code: str) -> list[str]:
    probe = (code + "\nimport json, sys\n"
             "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True,
                         text=True, check=True, timeout=HANG_S)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_vcrw_mj_is_cheap():
    loaded = _loaded_after("import vcrw_mj")
    assert not set(loaded) & set(HEAVY + ("numba", "scipy", "numpy")), loaded


@pytest.mark.parametrize("argv", [["gait", "vcrw2"], ["gait", "vcrw1", "--json"],
                                  ["simulate", "vcrw2", "--duration", "1", "--json"],
                                  ["--version"]])
def test_reference_commands_load_no_heavy_library(argv):
    code = ("import contextlib, io\nfrom vcrw_mj.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n"
            f"        main({argv!r})\n"
            "    except SystemExit:\n"
            "        pass\n")
    loaded = set(_loaded_after(code))
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))
    if argv[0] != "--version":
        assert "numba" in loaded     # the probe did run the reference engine


def test_mujoco_command_does_load_mujoco():
    """The probe can see a heavy import when one happens."""
    code = ("import contextlib, io\nfrom vcrw_mj.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    main(['simulate', 'vcrw2', '--engine', 'mujoco', '--duration', '0.1'])\n")
    assert "mujoco" in _loaded_after(code)
