"""The documentation in docs/ matches the code and its links resolve.

* The parameter tables of docs/models.md and docs/model-file.md are those that
  ``docs/_generate.py`` writes from the code's ``ParameterSpec`` tables: every parameter
  (name and unit) of every model, plant and controller is documented.
* Every relative link of the documentation points to a file (and heading) that exists.
* The documents, the package, the tests and the benchmarks speak only of the repository itself.
"""

from __future__ import annotations

import gc
import importlib
import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _generator():
    spec = importlib.util.spec_from_file_location("docs_generate", DOCS / "_generate.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


GEN = _generator()
ROW = re.compile(r"^\| `(?P<name>[^`]+)` \| (?P<unit>[^|]+?) \|", re.MULTILINE)


def _rows(path: Path) -> set[tuple[str, str]]:
    return {(m["name"], m["unit"]) for m in ROW.finditer(path.read_text(encoding="utf-8"))}


def test_generated_tables_are_up_to_date() -> None:
    stale = []
    for path, block in GEN.targets().items():
        text = path.read_text(encoding="utf-8")
        if GEN.updated(text, block, str(path)) != text:
            stale.append(path.name)
    assert not stale, f"parameter tables out of date in {stale}: run `python docs/_generate.py`"


def test_every_parameter_spec_is_documented() -> None:
    models_rows, file_rows = _rows(DOCS / "models.md"), _rows(DOCS / "model-file.md")
    tables = GEN.collect_tables()
    assert {"F_c", "sigma_0", "k", "C", "mass", "offset", "kp", "lam"} <= {s.name for t in tables for s in t.specs}
    missing = []
    for table in tables:
        for spec in table.specs:
            if (spec.name, spec.unit) not in models_rows:
                missing.append(f"docs/models.md: {spec.name} [{spec.unit}] ({table.module})")
            if not table.is_controller and (spec.name, spec.unit) not in file_rows:
                missing.append(f"docs/model-file.md: {spec.name} [{spec.unit}] ({table.module})")
    # Any other row alive after importing every module (a table the walk did not see).
    for obj in gc.get_objects():
        if GEN._is_spec(obj) and (obj.name, obj.unit) not in models_rows:
            missing.append(f"docs/models.md: {obj.name} [{obj.unit}] (found in memory)")
    assert not missing, "undocumented parameters:\n" + "\n".join(sorted(set(missing)))


def _slug(heading: str) -> str:
    text = heading.strip().lower().replace("`", "")
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _headings(path: Path) -> set[str]:
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"```.*?```", "", text, flags=re.DOTALL)
    return {_slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", text, re.MULTILINE)}


LINKED_DOCUMENTS = sorted(DOCS.glob("*.md")) + [ROOT / "README.md", ROOT / "data" / "README.md",
                                                ROOT / "fitting" / "README.md", ROOT / "validation" / "README.md"]


@pytest.mark.parametrize("document", LINKED_DOCUMENTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(document: Path) -> None:
    text = re.sub(r"```.*?```", "", document.read_text(encoding="utf-8"), flags=re.DOTALL)
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        path_part, _, fragment = target.partition("#")
        linked = (document.parent / path_part).resolve() if path_part else document
        if not linked.exists():
            broken.append(f"{target}: no such file")
        elif fragment and linked.suffix == ".md" and fragment not in _headings(linked):
            broken.append(f"{target}: no heading #{fragment} in {linked.name}")
    assert not broken, f"{document.relative_to(ROOT)}: " + "; ".join(broken)


def test_docs_cover_every_topic() -> None:
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    for page in ("install", "layout", "models", "model-file", "cli", "library", "metrics", "data"):
        assert (DOCS / f"{page}.md").exists()
        assert f"]({page}.md)" in index, f"docs/README.md does not link {page}.md"
    cli = (DOCS / "cli.md").read_text(encoding="utf-8")
    for code in ("0", "1", "2", "130", "143"):
        assert re.search(rf"^\| {code} \|", cli, re.MULTILINE), f"exit code {code} missing from docs/cli.md"


def test_every_command_and_option_is_documented() -> None:
    import argparse

    from ident.cli import build_parser

    cli = (DOCS / "cli.md").read_text(encoding="utf-8")
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, sub in commands.choices.items():
        if f"## `ident {name}`" not in cli:
            missing.append(f"ident {name}")
        for action in sub._actions:
            for flag in action.option_strings:
                if flag.startswith("--") and flag != "--help" and f"`{flag}" not in cli:
                    missing.append(f"ident {name} {flag}")
    assert not missing, "commands or options missing from docs/cli.md: " + ", ".join(missing)


# Bracketed spaces and letters keep this file itself clear of the phrases it looks for.
OUTSIDE = re.compile(r"seed[ ]thesis|the[ ]seed'?s|design[ ]card|the[ ]card'?s|\bissue[ ][0-9]|anc[h]or|"
                     r"/[a-z]+/shared[/]data|shared[ ]folder|\.\./shared|DESIGN\.md", re.IGNORECASE)
SOURCE_SUFFIXES = {".py", ".md", ".txt", ".toml", ".c", ".cfg", ".ini"}
SELF_CONTAINED = [*LINKED_DOCUMENTS, DOCS / "_generate.py", ROOT / "LICENSE", ROOT / "pyproject.toml",
                  *sorted(p for folder in ("ident", "tests", "benchmarks") for p in (ROOT / folder).rglob("*")
                          if p.suffix in SOURCE_SUFFIXES and p.is_file() and "__pycache__" not in p.parts)]


@pytest.mark.parametrize("document", SELF_CONTAINED, ids=lambda p: str(p.relative_to(ROOT)))
def test_documents_speak_only_of_the_repository(document: Path) -> None:
    hits = [f"{i}: {line.strip()}" for i, line in enumerate(document.read_text(encoding="utf-8").splitlines(), 1)
            if OUTSIDE.search(line)]
    assert not hits, f"{document.relative_to(ROOT)} refers to things outside the repository:\n" + "\n".join(hits)


def test_license_ships_in_the_wheel_metadata() -> None:
    assert (ROOT / "LICENSE").read_text(encoding="utf-8").startswith("MIT License")
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert re.search(r'^license = "MIT"$', pyproject, re.MULTILINE)
    assert re.search(r'^license-files = \["LICENSE"\]$', pyproject, re.MULTILINE)


def test_the_library_page_names_what_exists_and_its_example_runs(tmp_path: Path, monkeypatch) -> None:
    """Every dotted name of docs/library.md resolves, and its Python example runs on the shipped records."""
    text = (DOCS / "library.md").read_text(encoding="utf-8")
    missing = []
    for name in sorted(set(re.findall(r"`(ident(?:\.\w+)+)", text))):
        parts = name.split(".")
        obj: object = importlib.import_module(parts[0])
        for i, part in enumerate(parts[1:], 2):
            obj = getattr(obj, part, None)
            if obj is None:  # a module not imported yet by its package
                try:
                    obj = importlib.import_module(".".join(parts[:i]))
                except ImportError:
                    break
        missing += [name] if obj is None else []
    assert not missing, f"docs/library.md names what does not exist: {missing}"
    (tmp_path / "data").symlink_to(ROOT / "data")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in re.findall(r"```python\n(.*?)```", text, flags=re.S):
        exec(compile(block, "docs/library.md", "exec"), namespace)  # noqa: S102 - our own documentation
    assert type(namespace["fig"]).__name__ == "Figure" and (tmp_path / "my_gms.json").exists()
