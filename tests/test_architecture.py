"""The package's shape (docs/architecture.md): layers kept (import-linter), no import cycle,
a public API that imports lazily and touches no global state, package data found through
importlib.resources."""

import ast
import os
import subprocess
import sys
import tempfile

from conftest import ROOT

import testbed

PACKAGE = ROOT / "testbed"


def module_imports() -> dict[str, set[str]]:
    """Every testbed module → the testbed modules it imports (anywhere in the file)."""
    names = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join(parts)] = path
    graph: dict[str, set[str]] = {}
    for mod, path in names.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            deps |= {t for t in targets if t in names and t != mod}
        graph[mod] = deps
    return graph


def test_layers_contract_is_kept():
    lint = [sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command;"
            " sys.exit(lint_imports_command())"]  # fmt: skip
    run = subprocess.run(lint, cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "1 kept, 0 broken" in run.stdout


def test_no_import_cycles_between_modules():
    # package __init__ files re-export their modules, so an edge into a package is followed
    # only through its own imports; a cycle is a module reachable from itself
    graph = module_imports()
    graph["testbed"] = set()  # the root's lazy exports import nothing at import time
    cycles = []

    def visit(mod, stack, on_stack, done):
        on_stack.add(mod)
        stack.append(mod)
        for dep in graph.get(mod, ()):
            if dep in on_stack:
                cycles.append(stack[stack.index(dep) :] + [dep])
            elif dep not in done:
                visit(dep, stack, on_stack, done)
        stack.pop()
        on_stack.discard(mod)
        done.add(mod)

    done: set[str] = set()
    for mod in sorted(graph):
        if mod not in done:
            visit(mod, [], set(), done)
    assert not cycles, cycles


def test_importing_the_package_is_cheap_and_selects_no_backend():
    code = ("import sys, testbed; print(sorted(m for m in ('numpy', 'scipy', 'pandas', "
            "'matplotlib', 'jsbsim', 'numba') if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    # a run that draws its plots leaves the user's backend (here svg) as it was
    code = (
        "import sys, matplotlib, testbed as tb; "
        "r = tb.simulate('flyable-tip', duration=0.5, out_dir=sys.argv[1]); "
        "print(matplotlib.get_backend(), sorted(p.name for p in r.out_dir.glob('*.png')))"
    )
    env = {**os.environ, "MPLBACKEND": "svg"}
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", code, tmp], capture_output=True, text=True,
                             check=True, env=env)  # fmt: skip
    assert out.stdout.startswith("svg [") and "theta.png" in out.stdout


def test_public_api_names_resolve():
    for name in testbed.__all__:
        assert getattr(testbed, name) is not None
    assert set(testbed.__all__) <= set(dir(testbed))
