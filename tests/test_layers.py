"""The package's import contract: the layers below (one folder each), no circle, configuration at the ground.

Every `import` of a vsr_mj module is read from the source (module-level and inside functions
alike: a function-local import is a dependency too). A module may import its own layer and the
layers below it, never one above; the imports form no circle; `config` imports nothing of vsr_mj.
A new module must be given a layer here. `from vsr_mj import x` counts as an import of `vsr_mj.x`
(the package's `__init__` only sets up rendering and names `Problem` lazily).
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "vsr_mj"

# Bottom to top: the folders (and the ground and top modules) of the package.
LAYERS = {
    "ground: the schemas, vocabularies and checks": ["config"],
    "system: files and records, cores and memory, the GL set-up": ["system"],
    "physics: bond constants, compiled kernels, the world, the simulation": ["physics"],
    "body: morphologies, genomes, the MJCF robot": ["body"],
    "control: the controllers": ["controllers"],
    "evaluation: the compiled rollout, batches of robots, a built problem": ["evaluation"],
    "search: the optimisers and co-design": ["search"],
    "runs: command-line plumbing, checkpoints, sweeps, the launcher": ["runs", "hydra_plugin"],
    "views: replays and plots": ["views"],
    "top: the commands, the library API, the Gymnasium environments, the package": [
        "main",
        "api",
        "gym",
        "render",
        "export",
        "voxelyze",
        "study",
        "report",
        "",
    ],
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path  # "" is the package itself
    return out


MODULES = _modules()


def _layer(module: str) -> int:
    """The index of the layer that holds `module` (the longest prefix that names it)."""
    best, depth = None, -1
    for i, members in enumerate(LAYERS.values()):
        for m in members:
            if (module == m or module.startswith(m + ".") or m == "" and module == "") and len(m) > depth:
                best, depth = i, len(m)
    assert best is not None, f"vsr_mj.{module} has no layer in tests/test_layers.py: give it one"
    return best


def _resolve(name: str) -> str | None:
    """The vsr_mj module a dotted name lands in ("vsr_mj.config.ConfigError" -> "config")."""
    if name != "vsr_mj" and not name.startswith("vsr_mj."):
        return None
    rel = name[len("vsr_mj.") :] if name != "vsr_mj" else ""
    while rel not in MODULES:
        rel = rel.rpartition(".")[0]
    return rel


def _imports(module: str, path: Path) -> list[tuple[str, int]]:
    """(imported vsr_mj module, line) of every import in `path`."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(["vsr_mj", *base] + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # `from vsr_mj import config` imports the module vsr_mj.config, not the package's names
            names = [f"{mod}.{a.name}" if _resolve(f"{mod}.{a.name}") == f"{mod}.{a.name}"[7:] else mod for a in node.names]
        else:
            continue
        for n in names:
            target = _resolve(n)
            if target is not None and target != module:
                found.append((target, node.lineno))
    return found


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def _where(module: str) -> str:
    return str(MODULES[module].relative_to(PACKAGE.parent))


def test_configuration_imports_nothing_of_the_package():
    ground = [m for m in MODULES if m == "config" or m.startswith("config.")]
    assert len(ground) > 1  # the package and its modules
    outside = [f"{_where(m)}:{line} imports vsr_mj.{t}" for m in ground for t, line in GRAPH[m] if t not in ground]
    assert outside == []


def test_every_module_has_a_layer_and_imports_none_above_it():
    upward = [
        f"{_where(m)}:{line}: vsr_mj.{m or '__init__'} ({list(LAYERS)[_layer(m)].split(':')[0]}) imports vsr_mj.{t} "
        f"({list(LAYERS)[_layer(t)].split(':')[0]})"
        for m, edges in GRAPH.items()
        for t, line in edges
        if _layer(t) > _layer(m)
    ]
    assert upward == []


def test_the_imports_form_no_circle():
    state: dict[str, int] = {}  # 1 on the path, 2 done
    circles = []

    def visit(m, path):
        state[m] = 1
        for t, _ in GRAPH[m]:
            if state.get(t) == 1:
                circles.append(" -> ".join(f"vsr_mj.{x}" for x in [*path[path.index(t) :], t]))
            elif t not in state:
                visit(t, [*path, t])
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m, [m])
    assert circles == []


@pytest.mark.parametrize(
    "source, circle",
    [
        ({"a": "from vsr_mj import b", "b": "def f():\n    from vsr_mj.a import x"}, True),
        ({"a": "from vsr_mj import b", "b": "import numpy"}, False),
    ],
)
def test_the_contract_sees_a_function_local_circle(tmp_path, monkeypatch, source, circle):
    """The reader itself: a circle closed by an import inside a function is found."""
    pkg = tmp_path / "vsr_mj"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for name, text in source.items():
        (pkg / f"{name}.py").write_text(text + "\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", pkg)
    modules = _modules()
    monkeypatch.setattr(sys.modules[__name__], "MODULES", modules)
    graph = {m: [t for t, _ in _imports(m, p)] for m, p in modules.items()}
    assert ("a" in graph["b"]) is circle and graph["a"] == ["b"]


def test_the_design_notes_name_every_module():
    """docs/design.md's code layout names each module where it is (a package of modules may be named once, by its folder)."""
    text = (PACKAGE.parent / "docs" / "design.md").read_text(encoding="utf-8")
    missing = []
    for module, path in MODULES.items():
        if not module:
            continue
        rel = path.relative_to(PACKAGE.parent).as_posix()
        parts = path.relative_to(PACKAGE).parts
        folders = [f"`vsr_mj/{'/'.join(parts[:k])}/`" for k in range(1, len(parts))]  # a package named once
        if any(f in text for f in folders) or f"`{rel}`" in text:
            named = True
        else:
            named = path.name == "__init__.py" and f" {parts[0]}/ " in text  # a layer's folder, in the diagram
        if not named:
            missing.append(rel)
    assert missing == []


def test_no_dead_code():
    """vulture finds nothing unused at high confidence (what an interface requires: tests/vulture_allow.py)."""
    res = subprocess.run(
        [sys.executable, "-m", "vulture", "vsr_mj", "tests/vulture_allow.py", "--min-confidence", "80"],
        cwd=PACKAGE.parent,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_types_check():
    """mypy finds no type error in the package (its settings: pyproject.toml's [tool.mypy])."""
    res = subprocess.run([sys.executable, "-m", "mypy", "vsr_mj"], cwd=PACKAGE.parent, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_the_wheel_ships_every_package():
    """pyproject.toml lists the packages by name: each folder of vsr_mj with an __init__.py is among them."""
    import tomllib

    listed = set(tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]["packages"])
    folders = {
        ".".join(("vsr_mj", *p.parent.relative_to(PACKAGE).parts)).rstrip(".")
        for p in PACKAGE.rglob("__init__.py")
        if "hydra_plugin" not in p.parts
    }
    assert sorted(folders - listed) == []
