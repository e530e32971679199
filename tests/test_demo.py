"""`ident demo` end to end: every stage writes its file and the report holds them all."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

from ident.cli import main


def test_demo_runs_the_whole_pipeline(tmp_path: Path, capsys) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--plot", str(tmp_path / "circle.png")]) == 0
    assert (tmp_path / "circle.png").read_bytes() == (out / "validation/circle/overview.png").read_bytes()
    for name in ("data/constant_velocity.csv", "data/presliding.truth.json", "fitting/static.json",
                 "fitting/plant.json", "fitting/gms.json", "validation/circle/metrics.json",
                 "validation/circle-mismatch/metrics.json"):
        assert (out / name).exists(), name
    page = (out / "report.html").read_text()
    # Self-contained: the six figures (records, static, plant, GMS, two circle tests) embedded.
    assert len(re.findall(r"<img [^>]*src='data:image/png;base64,", page)) == 6
    assert "src='http" not in page and 'src="http' not in page
    assert "was not produced" not in page
    metrics = json.loads((out / "validation/circle/metrics.json").read_text())
    assert list(metrics) == ["pid", "smc", "smc-pseudo", "smc-pseudo+ff"]
    # The friction compensation question the workbench answers: SMC and feedforward reduce the glitch.
    assert metrics["smc"]["glitch_reduction_pct"] > 50
    assert metrics["smc-pseudo+ff"]["glitch_mean"] < metrics["smc-pseudo"]["glitch_mean"]
    # Fitted static parameters sit close to the truth the report compares them with.
    static = json.loads((out / "fitting/static.json").read_text())["parameters"]
    assert abs(static["F_c"]["value"] - 20.0) < 0.1
    # Each fit names the record file it was fitted on, as the equivalent command's would.
    for name, record in (("static", "constant_velocity.csv"), ("plant", "frf.csv"), ("gms", "presliding.csv")):
        assert json.loads((out / f"fitting/{name}.json").read_text())["fit"]["source"] == str(out / "data" / record)


def test_shipped_fitted_models_are_what_the_fits_give(tmp_path: Path) -> None:
    # fitting/*.json ship so that `ident validate --controller smc` works out of the box;
    # they must be what the commands in fitting/README.md give on the shipped records.
    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "fitting"
    assert main(["fit-static", str(root / "data/constant_velocity.csv"), "--out", str(out / "static.json")]) == 0
    assert main(["fit-plant", str(root / "data/frf.csv"), "--static", str(out / "static.json"),
                 "--out", str(out / "plant.json")]) == 0
    assert main(["fit-gms", str(root / "data/presliding.csv"), "--static", str(out / "static.json"),
                 "--out", str(out / "gms.json"), "--quiet"]) == 0
    for name in ("static.json", "plant.json", "gms.json"):
        shipped_doc, fresh_doc = (json.loads((folder / name).read_text()) for folder in (root / "fitting", out))
        # The fit's sections too: a key the fit now writes is in the shipped file (refitted with it).
        assert shipped_doc["fit"].keys() == fresh_doc["fit"].keys(), name
        shipped, fresh = shipped_doc["parameters"], fresh_doc["parameters"]
        assert shipped.keys() == fresh.keys(), name
        for key, entry in shipped.items():
            # The uncertainty travels too (a Monte Carlo on the shipped files draws from it).
            assert (entry.get("stderr") is None) == (fresh[key].get("stderr") is None), (name, key)
            a, b = entry["value"], fresh[key]["value"]
            if isinstance(a, list):
                assert len(a) == len(b) and all(abs(x - y) <= 1e-6 * max(abs(x), 1e-12) for x, y in zip(a, b)), key
            elif isinstance(a, (int, float)):
                assert abs(a - b) <= 1e-6 * max(abs(a), 1e-9), (name, key, a, b)


def test_errors_against_the_truth_are_relative_and_per_element() -> None:
    from ident.pipeline import compare_with_truth

    fitted = {"parameters": {"F_c": {"value": 20.2}, "k": {"value": [1.1, 1.8]}, "C": {"value": 1.0},
                             "mass": {"value": 20.0}}}
    truth = {"parameters": {"F_c": {"value": 20.0}, "k": {"value": [1.0, 2.0]}, "C": {"value": 0.0}}}
    c = compare_with_truth("gms", fitted, truth)
    assert abs(c.errors["F_c"] - 1.0) < 1e-9
    assert [round(e, 9) for e in c.errors["k"]] == [10.0, -10.0]
    assert "C" not in c.errors and "mass" not in c.errors  # no truth (or a zero one): no error
    assert c.summary == {"k": c.summary["k"]} and abs(c.summary["k"] - 10.0) < 1e-9


def test_interrupted_demo_exits_130_and_leaves_the_previous_files(tmp_path: Path, monkeypatch, capsys) -> None:
    import ident.data.generators

    out = tmp_path / "demo"
    out.mkdir()
    (out / "report.html").write_text("old report")
    (out / "notes.txt").write_text("mine")

    generate = ident.data.generators.generate

    def interrupted(name, seed=0):
        if name != "constant-velocity":
            raise KeyboardInterrupt
        return generate(name, seed)

    # Ctrl-C while the second record is generated: the first is made but not written.
    monkeypatch.setattr(ident.data.generators, "generate", interrupted)
    assert main(["demo", "--out", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "report.html"]
    assert (out / "report.html").read_text() == "old report"


def test_demo_bad_input_exits_2_before_any_work(tmp_path: Path, capsys) -> None:
    afile = tmp_path / "x.csv"
    afile.write_text("mine")
    for argv, message in ((["--seed", "-1", "--out", str(tmp_path / "d")], "--seed must be an int >= 0"),
                          (["--out", str(afile)], "exists and is not a folder"),
                          (["--out", str(tmp_path / "d"), "--plot", str(tmp_path / "c.txt")], "--plot"),
                          (["--out", str(tmp_path / "d"), "--plot", str(tmp_path / "d/validation/circle/overview.png")],
                           "is the same file as --out")):
        assert main(["demo", *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "d").exists() and afile.read_text() == "mine"


def test_demo_interrupted_while_figures_are_drawn_ends_the_children(tmp_path: Path) -> None:
    """Ctrl-C in the GMS fit, after the records, static and plant figures went to children:
    exit 130 with one line, every child ended, nothing written. In a fresh process, so that
    the children are really forked (the suite's own threads would make everything inline)."""
    import subprocess
    import sys

    out = tmp_path / "demo"
    out.mkdir()
    (out / "report.html").write_text("old report")
    script = (
        "import multiprocessing, sys\n"
        "import ident.fitting.gms, ident.report.figures as figures\n"
        "from ident.cli import main\n"
        "made = []\n"
        "init = figures.BackgroundFiles.__init__\n"
        "def record(self, *a, **k):\n"
        "    init(self, *a, **k)\n"
        "    made.append(self)\n"
        "figures.BackgroundFiles.__init__ = record\n"
        "def interrupted(*a, **k):\n"
        "    raise KeyboardInterrupt\n"
        "ident.fitting.gms.fit_gms = interrupted\n"
        "code = main(['demo', '--out', sys.argv[1]])\n"
        "print(code, made[0].forked, len(multiprocessing.active_children()))\n"
    )
    root = Path(__file__).resolve().parent.parent
    done = subprocess.run([sys.executable, "-c", script, str(out)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(root)})
    code, forked, alive = (int(w) for w in done.stdout.split()[-3:])
    assert (code, alive) == (130, 0), done.stdout + done.stderr
    assert forked >= 3, forked  # the records, the static and the plant figures
    assert done.stderr.strip().splitlines()[-1] == "ident demo: interrupted", done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["report.html"]
    assert (out / "report.html").read_text() == "old report"


def test_background_contents_are_the_callers_and_failures_raise_there() -> None:
    import pytest

    from ident.errors import InputError
    from ident.plotting import new_figure
    from ident.report.figures import BackgroundFiles, png_bytes

    def figure():
        fig, axes = new_figure(size=(3.0, 2.0))
        axes[0, 0].plot([0.0, 1.0, 0.5], label="line")
        axes[0, 0].legend()
        return fig

    def broken() -> bytes:
        raise InputError("made in the child, raised in the caller")

    with BackgroundFiles(dpi=60) as made:
        made.submit_figure("figure", figure)
        made.submit("broken", broken)
        assert made.get("figure") == png_bytes(figure(), dpi=60)  # the same bytes as drawn here
        for _ in range(2):  # kept: asked again, the same error
            with pytest.raises(InputError, match="raised in the caller"):
                made.get("broken")
        with pytest.raises(InputError, match="raised in the caller"):
            made.collect()
