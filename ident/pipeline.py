"""The demo flow as library calls: generate, fit static map, plant and GMS, validate, report.

:func:`run_demo` runs every step in memory, compares the fits with the truth of the
generated records, and writes every file of the run (records, model files, metrics,
figures, ``report.html``) together at the end: an interrupted run leaves the previous
run's files as they were, never a new record beside an old report. Each figure is drawn
in a child process while the next step computes (:class:`~ident.report.figures.BackgroundFiles`);
the children write nothing and end with the run.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from ident.data.generators import Experiment
    from ident.report.figures import BackgroundFiles
    from ident.report.html import Step
    from ident.validation.scenario import ValidationResult

CONTROLLERS = ("pid", "smc", "smc-pseudo", "smc-pseudo+ff")
"""Runs of both circle tests: the first one is the baseline."""

RECORDS = {"constant-velocity": "constant_velocity.csv", "presliding": "presliding.csv",
           "presliding-heldout": "presliding_heldout.csv", "frf": "frf.csv"}
"""Generated records and their file names in ``data/``."""

SUMMARY_PARAMETERS = {"static": ("F_c", "F_s", "v_s", "delta", "sigma_2"), "plant": ("mass",), "gms": ("k", "W", "C")}
"""Parameters of each fit compared with the truth in the summary."""

TESTS = {"circle": "on the fitted model", "circle-mismatch": "against the true plant"}
"""The two circle tests: folder name -> what the plant is."""


def relative_error_pct(value: Any, truth: Any) -> float | list[float] | None:
    """``100 (value - truth) / truth`` (element-wise for lists); None where it is undefined.

    Examples
    --------
    >>> relative_error_pct(20.1, 20.0)
    0.5000000000000071
    >>> relative_error_pct([1.0, 3.0], [1.0, 2.0])
    [0.0, 50.0]
    >>> relative_error_pct(1.0, 0.0) is None
    True
    """
    if isinstance(value, list) and isinstance(truth, list):
        if len(value) != len(truth):
            return None
        errors = [relative_error_pct(v, t) for v, t in zip(value, truth)]
        return None if any(e is None for e in errors) else errors  # type: ignore[return-value]
    if isinstance(value, (int, float)) and isinstance(truth, (int, float)) and truth and math.isfinite(truth):
        return 100.0 * (value - truth) / truth
    return None


@dataclass(frozen=True)
class FitComparison:
    """A fitted model file beside the truth.

    Attributes
    ----------
    document : dict
        The model file written.
    truth : dict
        Parameter name -> true value (for the parameters the truth has).
    errors : dict
        Parameter name -> relative error [%] (a list for element vectors), where defined.
    summary : dict
        The summary's parameters: name -> error [%] or, for element vectors, the largest
        absolute element error [%].
    """

    document: dict[str, Any]
    truth: dict[str, Any]
    errors: dict[str, Any]
    summary: dict[str, float]


def compare_with_truth(kind: str, document: dict[str, Any], truth_document: dict[str, Any]) -> FitComparison:
    """Errors of a model file's parameters against a truth file's (``kind``: static, plant or gms)."""
    truth = {k: v.get("value") for k, v in truth_document.get("parameters", {}).items()}
    errors: dict[str, Any] = {}
    summary: dict[str, float] = {}
    for name, entry in document.get("parameters", {}).items():
        err = relative_error_pct(entry.get("value"), truth.get(name))
        if err is None:
            continue
        errors[name] = err
        if name in SUMMARY_PARAMETERS[kind]:
            summary[name] = max(abs(e) for e in err) if isinstance(err, list) else err
    return FitComparison(document, {k: v for k, v in truth.items() if k in document.get("parameters", {})},
                         errors, summary)


def summary_error(name: str, value: float, errors: Any) -> str:
    """``F_c +0.12 %``, or for an element vector (summarised by its largest error) ``k within 0.50 %``:
    a bound, rounded up (0.064 % is "within 0.07 %", not 0.06).

    Examples
    --------
    >>> summary_error("k", 0.5, [0.1, -0.5]), summary_error("F_c", 0.12, 0.12), summary_error("k", 0.064, [0.064])
    ('k within 0.50 %', 'F_c +0.12 %', 'k within 0.07 %')
    """
    if isinstance(errors, list):
        return f"{name} within {math.ceil(round(value * 100, 9)) / 100:.2f} %"
    return f"{name} {value:+.2f} %"


@dataclass(frozen=True)
class DemoResult:
    """Every step's result of a demo run and the numbers of its summary.

    Attributes
    ----------
    out_dir : pathlib.Path
        Folder the files were written to.
    experiments : dict
        Record name -> :class:`~ident.data.generators.Experiment`.
    static, plant, gms : object
        The fit results (``StaticFit``, ``PlantFit``, ``GMSFit``).
    comparisons : dict
        ``static``, ``plant``, ``gms`` -> :class:`FitComparison` against the truth.
    validations : dict
        ``circle``, ``circle-mismatch`` -> :class:`~ident.validation.scenario.ValidationResult`.
    steps : tuple of ident.report.html.Step
        What each step did.
    files : tuple of pathlib.Path
        Every file written.
    seconds : float
        Wall time of the run [s].
    """

    out_dir: Path
    experiments: dict[str, Experiment]
    static: Any
    plant: Any
    gms: Any
    comparisons: dict[str, FitComparison]
    validations: dict[str, ValidationResult]
    steps: tuple[Step, ...] = ()
    files: tuple[Path, ...] = field(default_factory=tuple)
    seconds: float = 0.0

    def glitches(self) -> dict[str, dict[str, tuple[float, float | None]]]:
        """Test -> run label -> (glitch mean [m], reduction against the baseline [%] or None)."""
        return {test: {label: (run.metrics.glitch_mean, run.metrics.glitch_reduction_pct)
                       for label, run in result.runs.items()}
                for test, result in self.validations.items()}

    def report(self) -> str:
        """Errors against the truth and the glitch means, one line each."""
        lines = []
        for kind, comparison in self.comparisons.items():
            parts = [summary_error(k, v, comparison.errors[k]) for k, v in comparison.summary.items()]
            lines.append(f"{kind}: error against the truth {', '.join(parts)}")
        for test, runs in self.glitches().items():
            parts = [f"{label} {g * 1e6:.2f} um" for label, (g, _) in runs.items()]
            lines.append(f"circle test {TESTS[test]}, glitch mean: {'; '.join(parts)}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The summary numbers: errors [%], metrics of both circle tests, step times [s]."""
        return {"errors": {k: c.errors for k, c in self.comparisons.items()},
                "validation": {k: r.to_dict() for k, r in self.validations.items()},
                "steps": [{"title": s.title, "command": s.command, "seconds": s.seconds} for s in self.steps],
                "seconds": self.seconds}

    def plot(self, ax: Any = None) -> Any:
        """The circle test on the fitted model (see :meth:`ValidationResult.plot`)."""
        return self.validations["circle"].plot(ax)


DPI = 110
"""Resolution of the demo's figures [dots per inch]."""


def _made_writer(made: BackgroundFiles, key: str) -> Callable[[Path], None]:
    """A writer of :class:`~ident.fileio.OutputSet` for a content made in the background."""

    def write(tmp: Path) -> None:
        tmp.write_bytes(made.get(key))

    return write


def csv_bytes(dataset: Any, comments: list[str]) -> bytes:
    """The contract CSV of a record (:func:`~ident.data.loaders.write_csv`'s file) as bytes."""
    from ident.data.loaders import csv_text

    return csv_text(dataset, comments).encode("utf-8")


INTRO = ("<p>The whole pipeline of friction-ident on the default illustrative axis (20 kg linear-motor table, "
         "Stribeck friction F_c 20 N, F_s 25 N, v_s 2 mm/s, a 4-element GMS with a 1-20 um pre-sliding range; "
         "not from a paper). Every record is simulated in closed loop with encoder quantisation and force noise; "
         "the fits see only what a drive would measure, and their results are compared with the truth.</p>")


def demo_page(result: DemoResult, figures: dict[str, bytes]) -> str:
    """The demo's ``report.html``: summary, records, the three fits, both circle tests, the steps.

    Parameters
    ----------
    result : DemoResult
        The run (its ``files`` and ``seconds`` are not used).
    figures : dict
        ``records``, ``static``, ``plant``, ``gms``, ``circle``, ``circle-mismatch`` -> PNG bytes.
    """
    from ident.report import html

    summary = [f"{label}: error against the truth "
               + ", ".join(summary_error(k, v, result.comparisons[kind].errors[k])
                           for k, v in result.comparisons[kind].summary.items())
               for kind, label in (("static", "static map"), ("plant", "plant"), ("gms", "GMS"))
               if result.comparisons[kind].summary]
    for test, runs in result.glitches().items():
        parts = [f"{label} {g * 1e6:.2f} um" + ("" if not red else f" ({html.reduction_text(red)} % less)")
                 for label, (g, red) in runs.items()]
        summary.append(f"circle test {TESTS[test]}, glitch mean: {'; '.join(parts)}")
    sections = [("Summary", html.bullet_list(summary)),
                ("Records", html.figure(figures["records"], "generated records: position and force"))]
    for kind, title in (("static", "Static friction map"), ("plant", "Plant"), ("gms", "GMS")):
        comparison = result.comparisons[kind]
        # Values the GMS file takes from the plant fit keep the plant fit's standard errors.
        borrowed = {name: (entry["stderr"], "plant fit")
                    for name, entry in result.comparisons["plant"].document.get("parameters", {}).items()
                    if entry.get("stderr") is not None} if kind == "gms" else None
        body = html.parameter_table(comparison.document, comparison.truth, comparison.errors, borrowed)
        warnings = comparison.document.get("fit", {}).get("warnings") or []
        body += "".join(html.warning(w) for w in warnings)
        sections.append((title, body + html.figure(figures[kind], title)))
    for test, title in (("circle", "Circle test on the fitted model"),
                        ("circle-mismatch", "Circle test against the true plant (designed on the fitted model)")):
        validation = result.validations[test]
        sections.append((title, html.metrics_table(validation.to_dict(), validation.baseline)
                         + html.figure(figures[test], title + ": contour with magnified radial error")))
    return html.render("friction-ident demo", INTRO, sections, list(result.steps))


def run_demo(out_dir: str | os.PathLike, seed: int = 0, progress: Callable[[str], None] | None = None,
             background: bool = False, plot: str | os.PathLike | None = None) -> DemoResult:
    """Run the whole pipeline on the default axis and write its files and ``report.html``.

    Parameters
    ----------
    out_dir : path-like
        Output folder; only the run's own files are written (``data/``, ``fitting/``,
        ``validation/``, ``figures/``, ``report.html``), all together at the end.
    seed : int
        Seed of the generated records (>= 0).
    progress : callable, optional
        Called with one line of text as each step starts.
    background : bool
        Draw the figures in child processes while the next steps compute (where the
        platform can fork; ``ident demo`` does), or each in turn in this process (default:
        a library caller's threads, BLAS's included, are then never forked). The files are
        the same.
    plot : path-like, optional
        Also write the circle test on the fitted model (``validation/circle/overview.png``: the
        runs' contours and radial errors) here, as png, svg or pdf by the file's ending.

    Returns
    -------
    DemoResult
        Every step's result and the summary numbers.
    """
    from ident.errors import InputError
    from ident.fileio import check_output_path
    from ident.report.figures import BackgroundFiles

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"The 'seed' parameter must be an int >= 0. Got {seed!r} instead.")
    out = check_output_path(out_dir, folder=True, flag="out_dir")
    if plot is not None:
        from ident.fileio import check_distinct
        from ident.report.figures import FORMATS

        check_output_path(plot, flag="plot", suffixes=FORMATS)
        check_distinct({"'out_dir' circle figure": out / "validation" / "circle" / "overview.png", "'plot'": plot})
    with BackgroundFiles(dpi=DPI, background=background) as made:
        return _run_demo(out, seed, progress or (lambda text: None), made, plot)


def _run_demo(out: Path, seed: int, say: Callable[[str], None], made: BackgroundFiles,
              plot: str | os.PathLike | None = None) -> DemoResult:
    """The steps of :func:`run_demo` (checked arguments), figures and CSV files made by ``made``."""
    from ident.errors import FitError, InputError
    from ident.fileio import OutputSet
    from ident.report.html import Step

    t_start = time.perf_counter()
    steps: list[Step] = []
    files = OutputSet()
    data, fit_dir, val, fig = out / "data", out / "fitting", out / "validation", out / "figures"

    def step(title: str, command: str) -> float:
        say(f"== {title}: ident {command}")
        return time.perf_counter()

    def done(title: str, command: str, t0: float, output: str) -> None:
        steps.append(Step(title, "ident " + command, output, time.perf_counter() - t0))

    # 1. Records.
    from ident.data.generators import generate, record_header
    from ident.report.figures import plot_experiments

    title, command = "Generate the identification records", f"generate all --out {data} --seed {seed}"
    t0 = step(title, command)
    experiments = {name: generate(name, seed=seed) for name in RECORDS}
    lines = []
    csvs: dict[str, tuple[Any, list[str]]] = {}
    for name, exp in experiments.items():
        csv = data / RECORDS[name]
        truth = csv.with_name(csv.stem + ".truth.json")
        comments = [*record_header(name, seed), f"truth: {truth.name}"]
        csvs[str(csv)] = (exp.dataset, comments)
        files.add_writer(csv, _made_writer(made, str(csv)))
        files.add_text(truth, json.dumps(exp.truth, indent=2, allow_nan=False) + "\n")
        d = exp.dataset
        lines.append(f"{name}: {d.n_samples} samples, {d.duration:.1f} s at {1 / d.sample_time:.0f} Hz -> {csv}")
    made.submit_group(list(csvs), lambda: [csv_bytes(dataset, comments) for dataset, comments in csvs.values()])
    records = list(experiments.values())
    made.submit_figure("records", lambda: plot_experiments(records))
    done(title, command, t0, "\n".join(lines))

    # 2. Static map.
    from ident.fitting.static import fit_static
    from ident.modelfile import model_from_dict

    title = "Static friction map (constant-velocity plateaus)"
    command = f"fit-static {data / RECORDS['constant-velocity']} --model stribeck --out {fit_dir / 'static.json'}"
    t0 = step(title, command)
    static = fit_static(experiments["constant-velocity"].dataset, model="stribeck")
    static_doc = static.to_dict()
    static_doc["fit"]["source"] = str(data / RECORDS["constant-velocity"])  # the record's file, as the others'
    from ident.models.static import AsymmetricStribeck, CoulombViscous, Stribeck

    static_model = model_from_dict(static_doc, "static fit").model
    if not isinstance(static_model, (Stribeck, AsymmetricStribeck, CoulombViscous)):  # pragma: no cover
        raise FitError("the static fit gave no static friction map")
    made.submit_figure("static", static.plot)
    done(title, command, t0, static.report())

    # 3. Plant.
    from ident.fitting.plant import fit_plant

    title = "Plant mass and damping (FRF)"
    command = f"fit-plant {data / RECORDS['frf']} --static {fit_dir / 'static.json'} --out {fit_dir / 'plant.json'}"
    t0 = step(title, command)
    plant = fit_plant(experiments["frf"].dataset, static=static_model, static_source=str(fit_dir / "static.json"))
    plant_doc = plant.to_dict()
    plant_doc["fit"]["source"] = str(data / RECORDS["frf"])
    plant_file = model_from_dict(plant_doc, "plant fit")
    made.submit_figure("plant", plant.plot)
    done(title, command, t0, plant.report())

    # 4. GMS.
    from ident.fitting.gms import fit_gms, measured_friction
    from ident.fitting.gms.result import static_covariance

    title = "GMS from pre-sliding (virgin curve, knots, C)"
    command = (f"fit-gms {data / RECORDS['presliding']} --static {fit_dir / 'static.json'} --out "
               f"{fit_dir / 'gms.json'} --validate-on {data / RECORDS['presliding-heldout']}")
    t0 = step(title, command)
    mass = plant_file.plant_value("mass")
    if mass is None:  # pragma: no cover - a plant fit always has a mass
        raise InputError("the plant fit has no mass")
    offset = float(model_from_dict(static_doc).plant_value("offset") or 0.0)
    record = measured_friction(experiments["presliding"].dataset, mass, offset)
    held_out = [(RECORDS["presliding-heldout"], measured_friction(experiments["presliding-heldout"].dataset, mass,
                                                                   offset))]
    # as `ident fit-gms` does: the elements' standard errors carry the static map's
    gms = fit_gms(record, static_model, held_out=held_out, static_covariance=static_covariance(static_doc))
    gms_doc = gms.model_document(plant={"mass": mass, "offset": offset}, static=static_doc)
    gms_doc["fit"]["source"] = str(data / RECORDS["presliding"])
    gms_doc["fit"]["static_file"] = str(fit_dir / "static.json")
    made.submit_figure("gms", gms.plot)
    done(title, command, t0, f"mass {mass:g} kg (plant fit), offset {offset:g} N\n" + gms.report())
    for name, doc in (("static.json", static_doc), ("plant.json", plant_doc), ("gms.json", gms_doc)):
        files.add_text(fit_dir / name, json.dumps(doc, indent=2, allow_nan=False) + "\n")

    # 5. Circle tests: on the fitted model, then against the true plant.
    from ident.validation.build import ScenarioOptions, make_scenario
    from ident.validation.run import ValidationRun, run_specs
    from ident.validation.scenario import DesignModel, run_validation
    from ident.validation.setup import plant_from_design, plant_from_model_file

    truth_doc = experiments["presliding"].truth
    gms_model = model_from_dict(gms_doc, "GMS fit").model
    if gms_model is None:  # pragma: no cover - a GMS fit always has a model
        raise FitError("the GMS fit gave no friction model")
    design = DesignModel(mass=mass, damping=plant_file.plant_value("damping") or 0.0, friction=gms_model,
                         sources={"friction": str(fit_dir / "gms.json"),
                                  "mass and damping": str(fit_dir / "plant.json")})
    truth_path = data / (Path(RECORDS["presliding"]).stem + ".truth.json")
    true_plant, true_note = plant_from_model_file(model_from_dict(truth_doc, str(truth_path)), str(truth_path))
    specs = run_specs(CONTROLLERS[0], CONTROLLERS[1:], dynamic=True)
    options = ScenarioOptions()
    validations = {}
    for test, (plant_, note) in {"circle": (plant_from_design(design), "the design model (no mismatch)"),
                                 "circle-mismatch": (true_plant, true_note)}.items():
        title = f"Circle test {TESTS[test]}" + (" (model mismatch)" if test == "circle-mismatch" else "")
        command = (f"validate --model {fit_dir / 'gms.json'} --plant-params {fit_dir / 'plant.json'} --controller "
                   f"{CONTROLLERS[0]} --compare {' '.join(CONTROLLERS[1:])}"
                   + (f" --plant-model {truth_path}" if test == "circle-mismatch" else "") + f" --out {val / test}")
        t0 = step(title, command)
        setup = make_scenario(design, plant_, options, runs=len(specs), plant_note=note)
        result = run_validation(setup.scenario, specs,
                                progress=lambda d, n, label: say(f"   {d}/{n} {label}"))
        validations[test] = result
        for name, content in ValidationRun(setup, result).files().items():
            if isinstance(content, str):
                files.add_text(val / test / name, content)
            else:
                key = f"{test}/{name}"
                made.submit_figure(key, content)
                files.add_writer(val / test / name, _made_writer(made, key))
        done(title, command, t0, "\n".join(setup.notes) + "\n" + result.report())

    comparisons = {kind: compare_with_truth(kind, doc, truth_doc)
                   for kind, doc in (("static", static_doc), ("plant", plant_doc), ("gms", gms_doc))}
    seconds = time.perf_counter() - t_start
    result_ = DemoResult(out, experiments, static, plant, gms, comparisons, validations, tuple(steps), (), seconds)

    # 6. The page, then every file at once. The report's circle figures are the folders'
    # overview.png, drawn once.
    pngs = made.collect()  # every figure and record, before anything is written
    figures = {name: pngs[name] for name in ("records", "static", "plant", "gms")}
    figures.update({test: pngs[f"{test}/overview.png"] for test in TESTS})
    for name, png in figures.items():
        files.add_bytes(fig / f"{name}.png", png)
    files.add_text(out / "report.html", demo_page(result_, figures))
    if plot is not None:  # the circle test on the fitted model: the one drawn, or drawn again in another format
        if Path(plot).suffix.lower() == ".png":
            files.add_bytes(Path(plot), figures["circle"])
        else:
            from ident.report.figures import add_figure

            add_figure(files, validations["circle"].plot(), plot)
    written = files.commit()
    from dataclasses import replace

    return replace(result_, files=tuple(written), seconds=time.perf_counter() - t_start)
