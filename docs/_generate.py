"""Write the parameter tables of docs/models.md and docs/model-file.md from the code.

Every model, plant and controller of ``ident`` declares its parameters once, as a table
of :class:`ident.models.parameters.ParameterSpec` rows (name, unit, bounds, default,
meaning). This script finds those tables by importing every module of ``ident`` and
rewrites the block between the markers ``<!-- BEGIN generated parameter tables -->`` and
``<!-- END generated parameter tables -->`` of each documentation file:

* ``docs/models.md`` gets every table (friction models, plant, offset, controllers);
* ``docs/model-file.md`` gets the tables of what a model file stores (everything but
  the controllers).

Run from the repository root::

    python docs/_generate.py          # rewrite the tables
    python docs/_generate.py --check  # exit 1 when a table is out of date

``tests/test_docs.py`` runs the check.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import math
import pkgutil
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEGIN = "<!-- BEGIN generated parameter tables (python docs/_generate.py) -->"
END = "<!-- END generated parameter tables -->"
CONTROL_PACKAGE = "ident.control"


@dataclass(frozen=True)
class Table:
    """One parameter table as found in the code.

    Attributes
    ----------
    title : str
        Who owns the table: class names (and model-file names), or the constant's name.
    module : str
        Module where the table is defined.
    specs : tuple
        The ``ParameterSpec`` rows.
    """

    title: str
    module: str
    specs: tuple

    @property
    def is_controller(self) -> bool:
        """True for the controllers' tables (not stored in model files)."""
        return self.module == CONTROL_PACKAGE or self.module.startswith(CONTROL_PACKAGE + ".")


def _is_spec(value: object) -> bool:
    return type(value).__name__ == "ParameterSpec" and hasattr(value, "unit") and hasattr(value, "description")


def _is_table(value: object) -> bool:
    return isinstance(value, tuple) and len(value) > 0 and all(_is_spec(v) for v in value)


def import_all() -> list:
    """Import every module of ``ident`` (except ``__main__``) and return them by name."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    package = importlib.import_module("ident")
    modules = [package]
    for info in pkgutil.walk_packages(package.__path__, "ident."):
        if info.name.rsplit(".", 1)[-1] == "__main__":
            continue
        modules.append(importlib.import_module(info.name))
    return sorted(modules, key=lambda m: m.__name__)


def _assigned_here(module: object, name: str) -> bool:
    try:
        source = inspect.getsource(module)  # type: ignore[arg-type]
    except (OSError, TypeError):
        return False
    return re.search(rf"^{re.escape(name)}\s*(:[^=\n]*)?=", source, re.MULTILINE) is not None


def collect_tables() -> list[Table]:
    """Every parameter table of ``ident``, each once, in a stable order.

    First the tables that classes declare as ``PARAMETERS`` (classes sharing a table are
    named together), then module-level tuples of rows that share no row with an earlier
    table, then single rows (``NAME = ParameterSpec(...)``) and any row left over.
    """
    modules = import_all()
    by_table: dict[int, tuple[list[str], list[str], str, tuple]] = {}
    for module in modules:
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ != module.__name__:
                continue
            table = cls.__dict__.get("PARAMETERS")
            if not _is_table(table):
                continue
            specs: tuple = tuple(table)  # type: ignore[arg-type]  # a tuple: checked just above
            names, models, _, _ = by_table.setdefault(id(table), ([], [], module.__name__, specs))
            names.append(f"`{cls.__name__}`")
            model = cls.__dict__.get("MODEL")
            if isinstance(model, str) and f'"{model}"' not in models:
                models.append(f'"{model}"')
    tables = []
    for names, models, home, specs in by_table.values():
        title = ", ".join(names) + (f" (model file: `\"model\": {' / '.join(models)}`)" if models else "")
        tables.append(Table(title, home, specs))
    covered = {id(spec) for table in tables for spec in table.specs}

    constants: list[Table] = []
    for module in modules:
        for name, value in vars(module).items():
            if name.startswith("_") or not (_is_spec(value) or _is_table(value)):
                continue
            if not _assigned_here(module, name):
                continue
            specs = (value,) if _is_spec(value) else value
            constants.append(Table(f"`{name}`", module.__name__, specs))
    # Whole new tables first (shortest first), then single rows: a tuple that mixes rows of
    # other tables (a union such as every model-file row) is not a table of its own.
    for table in sorted(constants, key=lambda t: (len(t.specs) == 1, len(t.specs), t.title)):
        if all(id(spec) not in covered for spec in table.specs):
            tables.append(table)
            covered.update(id(spec) for spec in table.specs)
    for table in constants:
        for spec in table.specs:
            if id(spec) not in covered:
                tables.append(Table(table.title, table.module, (spec,)))
                covered.add(id(spec))
    return sorted(tables, key=lambda t: (t.is_controller, not t.module.startswith("ident.models"), t.module, t.title))


def _number(value: float) -> str:
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:g}"


def render(tables: list[Table]) -> str:
    """Markdown of the tables: one heading and one ``| name | unit | ... |`` table each."""
    parts = []
    for table in tables:
        rows = ["| name | unit | meaning | default | bounds |", "| --- | --- | --- | --- | --- |"]
        for spec in table.specs:
            bounds = f"[{_number(spec.lower)}, {_number(spec.upper)}]"
            description = spec.description.replace("|", "\\|")
            rows.append(f"| `{spec.name}` | {spec.unit} | {description} | {_number(spec.default)} | {bounds} |")
        parts.append(f"#### {table.title}\n\n*defined in `{table.module}`*\n\n" + "\n".join(rows))
    return "\n\n".join(parts)


def targets() -> dict[Path, str]:
    """The generated block of each documentation file."""
    tables = collect_tables()
    stored = [t for t in tables if not t.is_controller]
    return {ROOT / "docs" / "models.md": render(tables), ROOT / "docs" / "model-file.md": render(stored)}


def updated(text: str, block: str, where: str) -> str:
    """``text`` with the generated block replaced by ``block``."""
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise SystemExit(f"{where}: the markers of the generated tables are missing")
    return text[: start + len(BEGIN)] + "\n\n" + block + "\n\n" + text[end:]


def main(argv: list[str] | None = None) -> int:
    """Rewrite the tables, or with ``--check`` report the files that are out of date."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check; exit 1 when a file is out of date")
    args = parser.parse_args(argv)
    stale = []
    for path, block in targets().items():
        text = path.read_text(encoding="utf-8")
        new = updated(text, block, str(path))
        if new != text:
            stale.append(path)
            if not args.check:
                path.write_text(new, encoding="utf-8")
    for path in stale:
        print(f"{path.relative_to(ROOT)}: {'out of date' if args.check else 'tables rewritten'}")
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    raise SystemExit(main())
