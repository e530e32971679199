"""Code-quality gates run by the test suite: import layers, ruff and mypy.

The layer contract lives in pyproject.toml ([tool.importlinter]); these tests run the same
tools CI would, so the README's single test command covers them.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(args: list[str], cwd: Path = ROOT, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, env=env, check=False)


def _lint_imports(cwd: Path, config: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    code = ("import sys; from importlinter.cli import lint_imports; "
            f"sys.exit(lint_imports(config_filename={str(config)!r}, no_cache=True, no_logo=True))")
    return _run([sys.executable, "-c", code], cwd=cwd, env=env)


def test_import_layers_point_down() -> None:
    pytest.importorskip("importlinter")
    result = _lint_imports(ROOT, ROOT / "pyproject.toml")
    assert result.returncode == 0, result.stdout + result.stderr
    print(result.stdout.strip().splitlines()[-1])


def test_import_contract_catches_a_back_edge(tmp_path: Path) -> None:
    """The contract is not vacuous: one upward import inside models breaks it."""
    pytest.importorskip("importlinter")
    import os

    shutil.copytree(ROOT / "ident", tmp_path / "ident", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / "ident" / "models" / "static.py"
    target.write_text(target.read_text() + textwrap.dedent("""

        def _back_edge() -> None:
            import ident.report  # noqa: F401
        """))
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    result = _lint_imports(tmp_path, tmp_path / "pyproject.toml", env=env)
    assert result.returncode != 0, result.stdout
    assert "ident.models.static -> ident.report" in result.stdout


def test_ruff_clean() -> None:
    ruff = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    if ruff is None:
        pytest.skip("ruff is not installed (pip install -e '.[test]')")
    result = _run([ruff, "check", "ident", "tests", "benchmarks"])
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_clean() -> None:
    pytest.importorskip("mypy")
    result = _run([sys.executable, "-m", "mypy", "ident"])
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr


def test_fitting_package_names_load_on_demand() -> None:
    # The static fit must not pay for the GMS, LuGre/Dahl and plant fits' imports; every
    # public name still resolves to the object its module defines.
    code = textwrap.dedent("""
        import importlib, sys
        import ident.fitting.static
        assert "ident.fitting.gms" not in sys.modules, "the static fit imported the GMS fits"
        assert "ident.fitting.dynamic" not in sys.modules
        import ident.fitting as f
        assert sorted(f.__all__) == sorted(f._MODULES)
        for name in f.__all__:
            assert getattr(f, name) is getattr(importlib.import_module(f._MODULES[name]), name), name
        assert "fit_gms" in dir(f)
        try:
            f.no_such_fit
        except AttributeError:
            pass
        else:
            raise AssertionError("an unknown name resolved")
        """)
    proc = _run([sys.executable, "-c", code])
    assert proc.returncode == 0, proc.stderr
