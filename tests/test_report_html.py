"""The demo's HTML report gives the numbers as the printed reports and the model files do."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any


def page(reduction: float, gms_mass_stderr: Any) -> str:
    from ident.pipeline import demo_page

    def entry(value: Any, stderr: Any, unit: str) -> dict[str, Any]:
        return {"value": value, "stderr": stderr, "unit": unit, "description": "d"}

    documents = {
        "static": {"parameters": {"F_c": entry(20.00008773714819, 0.0007438250545536649, "N")}},
        "plant": {"parameters": {"mass": entry(20.003819367239554, 0.013246488714533964, "kg")}},
        "gms": {"parameters": {"k": entry([10016711.017818624, 2500221.409700925], [2017.3, 812.4], "N/m"),
                               "mass": entry(20.003819367239554, gms_mass_stderr, "kg")}},
    }
    comparisons = {kind: SimpleNamespace(summary={}, errors={}, document=doc, truth=None)
                   for kind, doc in documents.items()}
    runs = {"pid": (8.15e-6, None), "smc-pseudo+ff": (0.03e-6, reduction)}
    validation = SimpleNamespace(to_dict=lambda: {}, baseline="pid")
    result = SimpleNamespace(comparisons=comparisons, glitches=lambda: {"circle": runs, "circle-mismatch": runs},
                             validations={"circle": validation, "circle-mismatch": validation}, steps=())
    figures = dict.fromkeys(("records", "static", "plant", "gms", "circle", "circle-mismatch"), b"")
    return demo_page(result, figures)  # type: ignore[arg-type]


def test_summary_gives_the_reduction_of_the_tables() -> None:
    text = page(99.63, None)
    assert "smc-pseudo+ff 0.03 um (99.6 % less)" in text and "100 % less" not in text


def test_parameter_tables_have_the_printed_reports_digits() -> None:
    text = page(99.63, None)
    assert "<td class=n>20.00009</td><td class=n>0.00074</td>" in text
    assert "<td class=n>10016700, 2500220</td><td class=n>2e+03, 8.1e+02</td>" in text  # as k_1, k_2 print
    assert "0.000743825" not in text


def test_the_gms_mass_shows_the_plant_fits_standard_error() -> None:
    text = page(99.63, None)
    gms = text[text.index("<h2>GMS</h2>"):]
    assert "<td class=n>20.004</td><td class=n>0.013 (plant fit)</td>" in gms
    # a standard error of the file's own stays its own
    own = page(99.63, 0.5)
    assert "(plant fit)" not in own[own.index("<h2>GMS</h2>"):]
