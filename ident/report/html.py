"""The self-contained HTML report of a pipeline run (figures embedded as base64 PNG)."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass
from typing import Any

STYLE = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.6em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em} td,th{border:1px solid #ccc;padding:.25em .6em}
th{background:#f2f2f2} td.n{text-align:right;font-variant-numeric:tabular-nums}
pre{background:#f7f7f7;padding:.6em;overflow-x:auto;font-size:.82em} \
img{max-width:100%;max-height:820px;border:1px solid #eee}
.warn{color:#a33} .note{color:#555;font-size:.9em}
"""


@dataclass(frozen=True)
class Step:
    """One pipeline step as it ran.

    Attributes
    ----------
    title : str
        What the step is.
    command : str
        The equivalent command line.
    output : str
        What it printed.
    seconds : float
        Wall time [s].
    """

    title: str
    command: str
    output: str
    seconds: float


def _fmt_error(error: Any) -> str:
    """A relative error [%] as computed by the caller (a list for element vectors)."""
    if error is None:
        return "-"
    if isinstance(error, list):
        return ", ".join(f"{e:+.2f}" for e in error)
    return f"{error:+.3f}"


def _with_stderr(value: Any, stderr: Any) -> str:
    """A value (or element vector) with the decimals its standard error warrants, as the printed
    reports give it (:func:`~ident.fitting.results.format_value`); ``-`` for None."""
    from ident.fitting.results import format_value

    if value is None:
        return "-"
    if isinstance(value, list):
        errors = stderr if isinstance(stderr, list) and len(stderr) == len(value) else [None] * len(value)
        return ", ".join(_with_stderr(v, e) for v, e in zip(value, errors))
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return html.escape(str(value))
    if isinstance(value, int):
        return str(value)
    return format_value(float(value), stderr if isinstance(stderr, (int, float)) else None)


def _stderr_text(stderr: Any) -> str:
    """A standard error to two significant digits, as the printed reports give it."""
    if stderr is None:
        return "-"
    if isinstance(stderr, list):
        return ", ".join(_stderr_text(e) for e in stderr)
    return f"{stderr:.2g}"


def reduction_text(reduction: float) -> str:
    """A glitch reduction [%] as every table and summary gives it (one decimal).

    Examples
    --------
    >>> reduction_text(99.63)
    '99.6'
    """
    return f"{reduction:.1f}"


def parameter_table(document: dict[str, Any], truth: dict[str, Any] | None = None,
                    errors: dict[str, Any] | None = None,
                    borrowed: dict[str, tuple[Any, str]] | None = None) -> str:
    """HTML table of a model file's parameters (value, stderr, unit, meaning; truth and error % when given).

    Values have the decimals their standard error warrants and standard errors two
    significant digits, as in the printed reports.

    Parameters
    ----------
    document : dict
        Model-file document.
    truth : dict, optional
        Parameter name -> true value.
    errors : dict, optional
        Parameter name -> relative error [%] (a list for element vectors), as computed by the caller.
    borrowed : dict, optional
        Parameter name -> (standard error, where it comes from) for a value the document took
        from another fit without its standard error (e.g. the mass from the plant fit).

    Examples
    --------
    >>> doc = {"parameters": {"F_c": {"value": 20.000087737, "stderr": 0.00074, "unit": "N", "description": "Coulomb"},
    ...                       "mass": {"value": 20.0038, "stderr": None, "unit": "kg", "description": "mass"}}}
    >>> page = parameter_table(doc, {"F_c": 20.0}, {"F_c": 0.5}, borrowed={"mass": (0.0132, "plant fit")})
    >>> ">20.00009<" in page and ">0.00074<" in page and "+0.500" in page and ">0.013 (plant fit)<" in page
    True
    """
    with_truth = truth is not None
    head = "<tr><th>parameter</th><th>value</th><th>std. error</th><th>unit</th><th>meaning</th>"
    head += "<th>truth</th><th>error [%]</th></tr>" if with_truth else "</tr>"
    rows = [head]
    for name, entry in document.get("parameters", {}).items():
        stderr, origin = entry.get("stderr"), ""
        if stderr is None and name in (borrowed or {}):
            stderr, where = (borrowed or {})[name]
            origin = f" ({html.escape(where)})"
        cells = [f"<td>{html.escape(name)}</td>", f"<td class=n>{_with_stderr(entry.get('value'), stderr)}</td>",
                 f"<td class=n>{_stderr_text(stderr)}{origin}</td>",
                 f"<td>{html.escape(entry.get('unit', ''))}</td>",
                 f"<td>{html.escape(entry.get('description', ''))}</td>"]
        if with_truth:
            cells += [f"<td class=n>{_with_stderr((truth or {}).get(name), stderr)}</td>",
                      f"<td class=n>{_fmt_error((errors or {}).get(name))}</td>"]
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return "<table>" + "".join(rows) + "</table>"


def metrics_table(metrics: dict[str, Any], baseline: str | None = None) -> str:
    """HTML table of a ``metrics.json`` (errors in um)."""
    rows = [("<tr><th>run</th><th>RMS error [um]</th><th>max error [um]</th><th>contour RMS [um]</th>"
            "<th>glitch mean [um]</th><th>glitches [um]</th><th>reduction [%]</th><th>chattering [N]</th>"
            "<th>effort [N]</th></tr>")]
    for label, m in metrics.items():
        red = m.get("glitch_reduction_pct")
        rows.append(
            f"<tr><td>{html.escape(label)}</td><td class=n>{m['rms_error'] * 1e6:.3f}</td>"
            f"<td class=n>{m['max_error'] * 1e6:.3f}</td><td class=n>{m['contour_rms'] * 1e6:.3f}</td>"
            f"<td class=n>{m['glitch_mean'] * 1e6:.3f}</td>"
            f"<td class=n>{', '.join(f'{g * 1e6:.2f}' for g in m['glitches'])}</td>"
            f"<td class=n>{'base' if label == baseline else ('-' if red is None else reduction_text(red))}</td>"
            f"<td class=n>{m['chattering']:.3f}</td><td class=n>{m['control_effort']:.2f}</td></tr>")
    return "<table>" + "".join(rows) + "</table>"


def figure(png: bytes | None, caption: str) -> str:
    """An ``<img>`` with the PNG embedded (or a note when there is none).

    Examples
    --------
    >>> figure(None, "fit")
    '<p class=warn>figure fit was not produced</p>'
    """
    if not png:
        return f"<p class=warn>figure {html.escape(caption)} was not produced</p>"
    data = base64.b64encode(png).decode("ascii")
    return f"<figure><img alt='{html.escape(caption)}' src='data:image/png;base64,{data}'><figcaption class=note>" \
           f"{html.escape(caption)}</figcaption></figure>"


def bullet_list(items: list[str]) -> str:
    """An HTML list of text items (escaped).

    Examples
    --------
    >>> bullet_list(["a < b"])
    '<ul><li>a &lt; b</li></ul>'
    """
    return "<ul>" + "".join(f"<li>{html.escape(item)}</li>" for item in items) + "</ul>"


def warning(text: str) -> str:
    """A warning paragraph (escaped)."""
    return f"<p class=warn>warning: {html.escape(text)}</p>"


def render(title: str, intro: str, sections: list[tuple[str, str]], steps: list[Step]) -> str:
    """The whole page: intro, sections (heading, HTML body), then the log of the steps."""
    parts = [(f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             f"<style>{STYLE}</style></head><body><h1>{html.escape(title)}</h1>{intro}")]
    parts += [f"<h2>{html.escape(head)}</h2>{body}" for head, body in sections]
    parts.append("<h2>What each step did</h2>")
    total = sum(s.seconds for s in steps)
    for s in steps:
        parts.append(f"<h3>{html.escape(s.title)} <span class=note>({s.seconds:.1f} s)</span></h3>"
                     f"<pre>$ {html.escape(s.command)}\n{html.escape(s.output)}</pre>")
    parts.append(f"<p class=note>Total {total:.1f} s.</p></body></html>")
    return "".join(parts)
