"""Every module, function and file the project's text names exists.

The docs, the README, docstrings and comments, the notebooks, the configs and the Makefile name
code as dotted paths (``vqe.adapt.runner.AdaptiveRun``, ``vqe.nn.bench:run_trial``) and files as
paths (``vqe/kernels/cache.py``, ``docs/model.md``). A module that is moved or renamed leaves
such names behind; this test finds them. It reads the sources only (nothing is imported):

- a dotted name starting ``vqe.``, ``pipelines.``, ``benchmarks.`` or ``hydra_plugins.``
  resolves when its longest prefix that is a module or package of the repository is followed
  by a name defined at the top of that module (a def, class, assignment or import, ``__all__``,
  a name its module ``__getattr__`` answers, or a dunder), and, where that name is a class, by
  an attribute or method defined in its body; deeper parts (an attribute of a value) are not
  checked. A name the code itself writes as a string (``b"vqe.run_key"``: a Parquet metadata
  key, an MLflow tag) is a key, not a reference, and is not looked for;
- a path with a slash and a file suffix (``.py``, ``.md``, ``.yaml``, ``.json``, ``.ipynb``,
  ``.toml``, ``.lock``), or a folder of the repository (``vqe/adapt/``), resolves when it
  exists from the repository's root, from the ``vqe`` package (``kernels/turns.py`` in the
  package's own text), from ``docs/`` (a relative link) or from the folder of the file naming
  it. Patterns (``<id>``, ``*``, ``{...}``) and the files the project writes
  (:data:`GENERATED`) are not looked for.

This file names missing things on purpose (its cases) and is not read.
"""

from __future__ import annotations

import ast
import functools
import importlib.util
import json
import re
import site
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("vqe", "pipelines", "benchmarks", "hydra_plugins")
# the text that names code: every tracked source and document but the shipped records
TEXT_GLOBS = ("README.md", "Makefile", "pyproject.toml", ".ci/run", "docs/*.md",
              "results/thesis/README.md", "conf/**/*.yaml", "notebooks/*.ipynb",
              "vqe/**/*.py", "pipelines/**/*.py", "benchmarks/**/*.py",
              "hydra_plugins/**/*.py", "tests/**/*.py")
SUFFIXES = ("py", "md", "yaml", "json", "ipynb", "toml", "lock")
# what ``make demo`` writes into results/ (git-ignored): files, and folders with all below
GENERATED = ("results/report.md", "results/report.html", "results/figures/", "results/runs/",
             "results/snapshots/", "results/peers.json", "results/timings.json")

# what Hydra writes into each job's folder (``<job>/.hydra/config.yaml``)
HYDRA_JOB_FILES = (".hydra/",)
# files named because they must not exist (the wheel carries no hydra_plugins/__init__.py:
# a namespace package shared with other plugins)
ABSENT_ON_PURPOSE = ("hydra_plugins/__init__.py",)

_PACKAGE = "(?:" + "|".join(PACKAGES) + ")"
_FOLDER = "(?:" + "|".join((*PACKAGES, "conf", "docs", "tests", "notebooks", "results")) + ")"
DOTTED = re.compile(r"(?<![\w./-])(" + _PACKAGE + r"(?:\.[A-Za-z_]\w*)+)(?::([A-Za-z_]\w*))?")
PATH = re.compile(r"(?<![\w./<>{}*$-])((?:\.{0,2}/)?(?:[\w.=-]+/)+[\w.=-]+\.(?:"
                  + "|".join(SUFFIXES) + r"))(?![\w/])")
# a folder of the repository named as one: ``vqe/adapt/``, ``conf/experiment/``
FOLDER = re.compile(r"(?<![\w./<>{}*$-])(" + _FOLDER + r"/(?:[\w=-]+/)*)(?![\w<>{}*$-])")


def text_files() -> list[Path]:
    files: set[Path] = set()
    for pattern in TEXT_GLOBS:
        files.update(p for p in ROOT.glob(pattern) if p.is_file())
    return sorted(p for p in files if "__pycache__" not in p.parts and ".venv" not in p.parts
                  and p != Path(__file__).resolve())


def text_of(path: Path) -> str:
    """A notebook's cell sources, any other file's text."""
    if path.suffix == ".ipynb":
        cells = json.loads(path.read_text())["cells"]
        return "\n".join("".join(c["source"]) for c in cells)
    return path.read_text()


@functools.cache
def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text())


def _module_file(parts: tuple[str, ...]) -> Path | None:
    base = ROOT.joinpath(*parts)
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _bound_names(body: list[ast.stmt]) -> set[str]:
    """Names a module or class body binds: defs, classes, assignments, imports, ``__all__``."""
    names: set[str] = set()
    for node in body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.Assign | ast.AnnAssign | ast.AugAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                for sub in ast.walk(target):
                    if isinstance(sub, ast.Name):
                        names.add(sub.id)
            if (isinstance(node, ast.Assign) and any(
                    isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets)
                    and isinstance(node.value, ast.List | ast.Tuple)):
                names.update(e.value for e in node.value.elts if isinstance(e, ast.Constant))
        elif isinstance(node, ast.Import | ast.ImportFrom):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, ast.If | ast.Try | ast.With):  # guarded definitions
            for field in ("body", "orelse", "finalbody", "handlers"):
                for sub in getattr(node, field, []):
                    names |= _bound_names(sub.body if isinstance(sub, ast.ExceptHandler)
                                          else [sub])
    return names


def _class_body(tree: ast.Module, name: str) -> list[ast.stmt] | None:
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name == name:
            return node.body
    return None


def _strings(tree: ast.AST) -> set[str]:
    """Every str constant in ``tree``."""
    return {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
            and isinstance(n.value, str)}


# a quoted dotted string in code: "vqe.run_key", b"vqe.key", f"vqe.trials_{status}", an
# MLflow filter's `vqe.role`
QUOTED = re.compile(r"""["'`](""" + _PACKAGE + r"(?:\.\w+)+)")


@functools.cache
def code_keys() -> frozenset[str]:
    """Dotted strings the code writes (metadata keys, tags) in a package's namespace but not
    below one of its modules: ``vqe.run_key``, ``vqe.trials_`` (the literal head of
    ``f"vqe.trials_{status}"``). A quoted ``"vqe.adapt.bench"`` names code, and is checked."""
    keys: set[str] = set()
    for package in PACKAGES:
        for path in ROOT.glob(f"{package}/**/*.py"):
            keys.update(k for k in QUOTED.findall(path.read_text())
                        if _module_file(tuple(k.split(".")[:2])) is None)
    return frozenset(keys)


def _answered_by_getattr(tree: ast.Module) -> set[str]:
    """Names a module-level ``__getattr__`` answers (the strings it compares ``name`` to)."""
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == "__getattr__":
            return _strings(node)
    return set()


def _installed(dotted_or_path: str) -> bool:
    """True when the name lies in an installed distribution: a plugin in the ``hydra_plugins``
    namespace package (``hydra_plugins.hydra_optuna_sweeper...``), or another package's source
    file (``gymnasium/envs/classic_control/acrobot.py``)."""
    first = dotted_or_path.replace("/", ".").split(".")
    if first[0] == "hydra_plugins" and len(first) > 1:
        return importlib.util.find_spec(f"hydra_plugins.{first[1]}") is not None
    if first[0] in PACKAGES:
        return False
    return any((Path(base) / dotted_or_path).exists() for base in site.getsitepackages())


def resolve_dotted(name: str) -> str | None:
    """None when ``name`` (``a.b.c`` or ``a.b:c``) names something that exists, else why not."""
    parts = tuple(name.replace(":", ".").split("."))
    if ROOT.joinpath(*parts).is_dir() or _installed(name):  # a data folder (vqe.conf), a plugin
        return None
    for cut in range(len(parts), 0, -1):
        module = _module_file(parts[:cut])
        if module is not None:
            break
    else:
        return f"no module {parts[0]}"
    rest = parts[cut:]
    if not rest or rest[0].startswith("__"):
        return None
    tree = _tree(module)
    if rest[0] not in _bound_names(tree.body) | _answered_by_getattr(tree):
        return f"{'.'.join(parts[:cut])} defines no {rest[0]}"
    body = _class_body(tree, rest[0])
    if len(rest) > 1 and body is not None and rest[1] not in _bound_names(body) | {
            n.attr for n in ast.walk(ast.Module(body=body, type_ignores=[]))
            if isinstance(n, ast.Attribute)}:
        return f"{'.'.join(parts[:cut + 1])} has no {rest[1]}"
    return None


def resolve_path(mention: str, where: Path) -> str | None:
    """None when the file ``mention`` exists (see the module docstring), else why not."""
    if mention in GENERATED or mention.startswith(tuple(g for g in GENERATED if g[-1] == "/")):
        return None
    if mention.lstrip("/").startswith(HYDRA_JOB_FILES) or mention in ABSENT_ON_PURPOSE:
        return None
    if _installed(mention):
        return None
    for base in (ROOT, ROOT / "vqe", ROOT / "docs", where.parent):
        if (base / mention).exists():
            return None
    return f"no file {mention}"


def _dotted_mentions(text: str) -> list[str]:
    out = []
    for m in DOTTED.finditer(text):
        name = m.group(1) + (":" + m.group(2) if m.group(2) else "")
        if name.split(".")[-1] in SUFFIXES:  # a file name, not code
            continue
        if text[m.end():m.end() + 1] in ("*", "{", "<"):  # a pattern: ORIGIN_*
            continue
        out.append(name)
    return out


def broken_references() -> list[str]:
    """``file: name: why`` for every name or path that does not resolve."""
    problems = []
    for path in text_files():
        text = text_of(path)
        rel = path.relative_to(ROOT).as_posix()
        for name in sorted(set(_dotted_mentions(text)) - code_keys()):
            why = resolve_dotted(name)
            if why:
                problems.append(f"{rel}: {name}: {why}")
        mentions = {m.group(1) for pattern in (PATH, FOLDER) for m in pattern.finditer(text)}
        for mention in sorted(mentions):
            why = resolve_path(mention, path)
            if why:
                problems.append(f"{rel}: {mention}: {why}")
    return problems


def test_every_named_module_function_and_file_exists():
    problems = broken_references()
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("name, ok", [
    ("vqe.adapt.runner", True),                  # a module
    ("vqe.adapt.runner.AdaptiveRun", True),      # a class in it
    ("vqe.nn.bench:run_trial", True),            # a trial_fn as the configs name it
    ("vqe.kernels.loops", False),                # no such module
    ("vqe.adapt.drive", False),                  # no such name in the package
    ("vqe.adapt.runner.AdaptiveRun.no_such_method", False),
])
def test_dotted_names_resolve_only_when_they_exist(name, ok):
    assert (resolve_dotted(name) is None) is ok


@pytest.mark.parametrize("mention, ok", [
    ("vqe/kernels/cache.py", True), ("kernels/turns.py", True), ("docs/model.md", True),
    ("vqe/kernels/loops.py", False), ("docs/no_such.md", False),
])
def test_paths_resolve_only_when_they_exist(mention, ok):
    assert (resolve_path(mention, ROOT / "README.md") is None) is ok


def test_the_patterns_find_the_mentions_in_prose():
    text = ("the loop (`vqe.kernels.turns.kernel`, see vqe/kernels/turns.py) and "
            "trial_fn: vqe.nn.bench:run_trial; results/runs/experiment=<id>/<key>.parquet")
    assert _dotted_mentions(text) == ["vqe.kernels.turns.kernel", "vqe.nn.bench:run_trial"]
    assert [m.group(1) for m in PATH.finditer(text)] == ["vqe/kernels/turns.py"]


def test_metadata_keys_are_keys_and_quoted_modules_are_code():
    keys = code_keys()
    assert {"vqe.run_key", "vqe.role", "vqe.trials_"} <= keys  # written by vqe.records
    assert not [k for k in keys if _module_file(tuple(k.split(".")[:2]))]  # no "vqe.trial..."
