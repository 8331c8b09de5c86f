"""rled from Python: simulate, bound, verify and tune robust voltage-level tracking
controllers for electrically-driven robot arms (Ishii, Shen and Qu's RB, RBL and RAL laws).

Every function runs the same library code as the ``rled`` command line and returns what
its JSON files hold, as Python objects; traces come as numpy arrays. Units are SI (rad,
rad/s, N·m, A, V, s). Bad input raises :class:`InputError` (a ``ValueError``) with the
command line's one-line message and its ``field``, ``value`` and ``reason``; a file that
cannot be read or written, or is not what it should be, raises :class:`FileError` (an
``OSError``) with its ``path``. Long runs show progress on ``sys.stderr``, release the
GIL, and stop at the next sample on Ctrl-C (``KeyboardInterrupt``).

>>> import rled
>>> sc = rled.Scenario.default().with_(controller="rbl", gamma=0.3)
>>> r = rled.simulate(sc)
>>> r.summary["l2"]["gamma_eff"]          # doctest: +SKIP
>>> r.trace.e.shape                        # (rows, joints), rad  # doctest: +SKIP

Sampled evidence is never called "verified": ``verify`` says "not falsified" or
"falsified", with the Clopper-Pearson bound on the violation rate.
"""

from __future__ import annotations

import html as _html
import json as _json
import os as _os
import re as _re
from typing import Any, Dict, Iterable, List, Optional, Union

import numpy as _np

from . import _rled
from ._rled import FileError, InputError

__version__ = _rled.version()

__all__ = [
    "Scenario",
    "SimResult",
    "Trace",
    "BoundsResult",
    "VerifyResult",
    "TuneResult",
    "ReproduceResult",
    "simulate",
    "bounds",
    "verify",
    "merge",
    "tune",
    "reproduce",
    "report",
    "InputError",
    "FileError",
]

#: Short names accepted by :meth:`Scenario.with_`, as ``rled simulate``'s flags name them.
ALIASES = {
    "controller": "controller.kind",
    "gamma": "gains.gamma",
    "ts": "simulation.ts",
    "substeps": "simulation.substeps",
    "horizon": "simulation.horizon",
    "payload": "arm.payload",
    "nominal_payload": "controller.nominal_payload",
    "samples": "verify.samples",
    "seed": "verify.seed",
}


def _plain(value: Any) -> Any:
    """numpy scalars and arrays as plain JSON values."""
    if isinstance(value, _np.ndarray):
        return value.tolist()
    if isinstance(value, _np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


class Scenario:
    """A validated scenario: the arm, motors, reference, controller and gains,
    disturbance, sampled-data simulation, and the bounds/verify/tune settings — the file
    ``rled init`` writes. Immutable; :meth:`with_` returns a changed copy."""

    __slots__ = ("_s",)

    def __init__(self, _inner: "_rled.Scenario"):
        if not isinstance(_inner, _rled.Scenario):
            raise TypeError(
                "use Scenario.default(), Scenario.from_toml(...) or Scenario.with_(...)"
            )
        self._s = _inner

    @classmethod
    def default(cls) -> "Scenario":
        """The built-in scenario: the paper's §5 (two-link arm, 250 g payload, RBL at γ = 0.15, ts = 1 ms)."""
        return cls(_rled.Scenario.default())

    @classmethod
    def from_toml(cls, path_or_text: Union[str, "_os.PathLike[str]"]) -> "Scenario":
        """A scenario file (a path), or TOML text (a string with a newline or ``=``)."""
        if isinstance(path_or_text, _os.PathLike):
            return cls(_rled.Scenario.from_file(_os.fspath(path_or_text)))
        text = str(path_or_text)
        if "\n" in text or "=" in text:
            return cls(_rled.Scenario.from_toml_text(text))
        return cls(_rled.Scenario.from_file(text))

    def to_toml(self) -> str:
        """The scenario as TOML; ``rled verify --config FILE`` reads it back."""
        return self._s.to_toml()

    def to_dict(self) -> Dict[str, Any]:
        """The scenario as a dict (the JSON a report embeds)."""
        return _json.loads(self._s.to_json())

    def with_(self, changes: Optional[Dict[str, Any]] = None, **fields: Any) -> "Scenario":
        """A copy with fields changed, validated exactly as a scenario file is.

        Keys are dotted TOML paths (``{"gains.alpha1": 20.0}``), keyword paths with ``__``
        for the dot (``gains__alpha1=20.0``), or the short names of :data:`ALIASES`
        (``controller="ral", gamma=0.3, ts=1e-4``). ``None`` removes an optional key.
        """
        merged: Dict[str, Any] = {}
        for key, value in list((changes or {}).items()) + list(fields.items()):
            path = ALIASES.get(key, key.replace("__", "."))
            merged[path] = _plain(value)
        return Scenario(self._s.with_changes(_json.dumps(merged)))

    def __getitem__(self, path: str) -> Any:
        """A field by dotted path: ``sc["gains.gamma"]``."""
        node: Any = self.to_dict()
        for key in ALIASES.get(path, path).split("."):
            if not isinstance(node, dict) or key not in node:
                raise KeyError(path)
            node = node[key]
        return node

    @property
    def controller(self) -> str:
        """``"rb"``, ``"rbl"`` or ``"ral"``."""
        return self["controller.kind"]

    @property
    def gamma(self) -> float:
        """The attenuation level γ of RBL and RAL."""
        return self["gains.gamma"]

    @property
    def ts(self) -> float:
        """The sampling period, s."""
        return self["simulation.ts"]

    def __repr__(self) -> str:
        return repr(self._s)

    def _repr_html_(self) -> str:
        d = self.to_dict()
        rows = [
            ("arm", d["arm"].get("model")),
            ("payload (plant), kg", d["arm"].get("payload")),
            ("controller", d["controller"]["kind"]),
            ("γ", d["gains"]["gamma"]),
            ("ts, s", d["simulation"]["ts"]),
            ("substeps", d["simulation"]["substeps"]),
            ("horizon, s", d["simulation"]["horizon"]),
            ("disturbance", d["disturbance"].get("kind")),
        ]
        return _table("Scenario", rows)


def _table(title: str, rows: Iterable[tuple], head: Optional[List[str]] = None) -> str:
    """A small HTML table (notebook display)."""
    out = [f"<table><caption style='text-align:left'><b>{_html.escape(title)}</b></caption>"]
    if head:
        out.append("<tr>" + "".join(f"<th>{_html.escape(h)}</th>" for h in head) + "</tr>")
    for r in rows:
        cells = "".join(
            f"<td style='text-align:left'>{_html.escape(_fmt(c))}</td>" for c in r
        )
        out.append(f"<tr>{cells}</tr>")
    out.append("</table>")
    return "".join(out)


def _fmt(x: Any) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.4g}"
    if isinstance(x, list):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return str(x)


class Trace:
    """A closed-loop trace as numpy arrays, one row per trace instant: t = 0, Δ, 2Δ, …
    before the horizon, Δ = ``simulation.ts`` × ``simulation.trace_every``.

    Attributes (n joints, p parameters): ``t`` (rows,) s; ``e``, ``de`` (rows, n) tracking
    error θ − θd, rad, and its rate, rad/s; ``I`` (rows, n) motor currents, A; ``eta``
    (rows, n) current error I − I_d, A; ``v`` (rows, n) applied voltages, V; ``w`` (rows, n)
    disturbance torque, N·m; ``a_hat`` (rows, p) RAL's parameter estimate (``None`` for
    RB/RBL). ``columns`` and ``array`` hold every column of ``trace.csv`` as one
    (rows, columns) array.
    """

    def __init__(self, columns: List[str], array: _np.ndarray):
        self.columns = list(columns)
        self.array = array
        groups: Dict[str, List[int]] = {}
        for i, c in enumerate(self.columns):
            m = _re.fullmatch(r"(.*?)(\d+)", c)
            groups.setdefault(m.group(1) if m else c, []).append(i)
        self._groups = groups

    def __getattr__(self, name: str) -> Optional[_np.ndarray]:
        groups = object.__getattribute__(self, "_groups")
        if name not in groups:
            if name == "a_hat":
                return None
            raise AttributeError(name)
        idx = groups[name]
        a = object.__getattribute__(self, "array")
        if name == "t":
            return a[:, idx[0]]
        return a[:, idx]

    def __len__(self) -> int:
        return self.array.shape[0]

    def __repr__(self) -> str:
        return f"Trace({len(self)} rows; {', '.join(self._groups)})"


class SimResult:
    """One closed-loop run: ``summary`` (the dict of ``summary.json``), ``summary_json``
    (its exact text) and ``trace`` (a :class:`Trace`, or ``None`` with ``trace=False``)."""

    def __init__(self, summary_json: str, trace: Optional[Trace]):
        self.summary_json = summary_json
        self.summary: Dict[str, Any] = _json.loads(summary_json)
        self.trace = trace

    @property
    def diverged(self) -> bool:
        return self.summary.get("diverged_at") is not None

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"SimResult({s['controller']}, γ = {s.get('gamma')}, γ_eff = {s['l2']['gamma_eff']:.4g}, "
            f"spec holds: {s.get('spec_holds')}, diverged: {self.diverged})"
        )

    def _repr_html_(self) -> str:
        s = self.summary
        ss = s.get("steady_state", {})
        rows = [
            ("controller", s["controller"]),
            ("γ", s.get("gamma")),
            ("ts, s", s["ts"]),
            ("outcome", f"diverged at t = {s['diverged_at']:.4g} s" if self.diverged else "completed"),
            ("‖z‖_T / ‖w‖_T", s["l2"].get("ratio")),
            ("γ_eff", s["l2"]["gamma_eff"]),
            ("ε0 required", s["l2"].get("eps0_required")),
            ("spec ‖z‖_T ≤ γ‖w‖_T + ε0", s.get("spec_holds")),
            ("steady-state max|e|, rad", ss.get("max_abs_e")),
            ("peak |v|, V", s.get("peak_voltage")),
        ]
        out = _table("rled.simulate", rows)
        if self.trace is not None and len(self.trace) > 1:
            out += _svg_lines(self.trace.t, self.trace.e, "tracking error e, rad", "t, s")
        return out


def _svg_lines(x: _np.ndarray, ys: _np.ndarray, ylabel: str, xlabel: str) -> str:
    """A small dependency-free SVG line plot (one line per column of ``ys``)."""
    w, h, pad = 420, 160, 34
    x0, x1 = float(_np.min(x)), float(_np.max(x))
    finite = ys[_np.isfinite(ys)]
    if finite.size == 0 or x1 <= x0:
        return ""
    y0, y1 = float(finite.min()), float(finite.max())
    if y1 <= y0:
        y0, y1 = y0 - 1.0, y1 + 1.0
    colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
    parts = [
        f"<svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{h}' font-size='10'>",
        f"<rect x='{pad}' y='8' width='{w - pad - 8}' height='{h - pad - 8}' fill='none' stroke='#999'/>",
    ]
    step = max(1, len(x) // 600)
    for j in range(ys.shape[1]):
        pts = " ".join(
            f"{pad + (w - pad - 8) * (xi - x0) / (x1 - x0):.1f},"
            f"{8 + (h - pad - 8) * (1 - (yi - y0) / (y1 - y0)):.1f}"
            for xi, yi in zip(x[::step], ys[::step, j])
            if _np.isfinite(yi)
        )
        parts.append(
            f"<polyline fill='none' stroke='{colors[j % len(colors)]}' stroke-width='1' points='{pts}'/>"
        )
        parts.append(
            f"<text x='{w - 60}' y='{20 + 12 * j}' fill='{colors[j % len(colors)]}'>joint {j + 1}</text>"
        )
    parts.append(f"<text x='{pad}' y='{h - 18}'>{x0:.3g}</text>")
    parts.append(f"<text x='{w - 30}' y='{h - 18}'>{x1:.3g}</text>")
    parts.append(f"<text x='{w // 2 - 10}' y='{h - 4}'>{_html.escape(xlabel)}</text>")
    parts.append(f"<text x='2' y='14'>{y1:.2g}</text><text x='2' y='{h - pad}'>{y0:.2g}</text>")
    parts.append(f"<text x='{pad + 4}' y='20'>{_html.escape(ylabel)}</text></svg>")
    return "".join(parts)


class BoundsResult:
    """``rled bounds``: ``data`` is the dict of ``bounds.json`` (ζ, ξ, λmin/λmax of M with
    the LP fits, validation and the SDP certificate)."""

    def __init__(self, text: str):
        self.json = text
        self.data: Dict[str, Any] = _json.loads(text)

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    def __repr__(self) -> str:
        return f"BoundsResult(keys={list(self.data)})"

    def _repr_html_(self) -> str:
        rows = [(k, v) for k, v in self.data.items() if not isinstance(v, (dict, list))]
        for k, v in self.data.items():
            if isinstance(v, dict):
                rows.extend(
                    (f"{k}.{kk}", vv) for kk, vv in v.items() if not isinstance(vv, (dict, list))
                )
        return _table("rled.bounds", rows)


class VerifyResult:
    """``rled verify``: ``report`` is the dict of the JSON report (``verify.json``),
    ``json`` its exact text. ``passed`` is what the command's exit code says: no design
    falsified. Sampled evidence: "not falsified" is never "verified"."""

    def __init__(self, text: str):
        self.json = text
        self.report: Dict[str, Any] = _json.loads(text)

    @property
    def designs(self) -> List[Dict[str, Any]]:
        return self.report["designs"]

    def verdicts(self) -> List[Dict[str, Any]]:
        """One row per design: controller, γ, status, samples, violations, the
        Clopper-Pearson upper bound on the violation rate, and the gain lower bound."""
        out = []
        for d in self.designs:
            v = d.get("verdict") or {}
            out.append(
                {
                    "controller": d["controller"],
                    "gamma": d.get("gamma"),
                    "ts": d["ts"],
                    "status": v.get("status"),
                    "samples": v.get("samples"),
                    "violations": v.get("violations"),
                    "violation_rate_upper": v.get("violation_rate_upper"),
                    "beta": v.get("beta"),
                    "gain_lower_bound": v.get("gain_lower_bound"),
                }
            )
        return out

    @property
    def passed(self) -> bool:
        return all(v["status"] != "falsified" for v in self.verdicts())

    def __repr__(self) -> str:
        parts = [f"{v['controller']} γ={v['gamma']}: {v['status']}" for v in self.verdicts()]
        return "VerifyResult(" + "; ".join(parts) + ")"

    def _repr_html_(self) -> str:
        head = ["controller", "γ", "ts, s", "status", "N", "k", "rate ≤", "1 − β", "gain ≥"]
        rows = [
            (
                v["controller"],
                v["gamma"],
                v["ts"],
                v["status"],
                v["samples"],
                v["violations"],
                v["violation_rate_upper"],
                None if v["beta"] is None else 1 - v["beta"],
                v["gain_lower_bound"],
            )
            for v in self.verdicts()
        ]
        return _table(
            f"rled.verify — N = {self.report['samples']}, seed {self.report['seed']} (sampled evidence)",
            rows,
            head,
        )


class TuneResult:
    """``rled tune``: ``data`` is the dict of ``tune.json`` (per design the free gains,
    the start and tuned values, both verdicts and the pool history)."""

    def __init__(self, text: str, files: Dict[str, bytes]):
        self.json = text
        self.data: Dict[str, Any] = _json.loads(text)
        #: Every file ``rled tune --out`` writes, by name.
        self.files = files

    @property
    def designs(self) -> List[Dict[str, Any]]:
        return self.data["designs"]

    @property
    def found(self) -> bool:
        """Every design tuned ended not falsified."""
        return all(d["ending"] == "not-falsified" for d in self.designs)

    def tuned_scenario(self, index: int = 0) -> Scenario:
        """Design ``index``'s tuned scenario (its ``tuned-<c>-<γ>.toml``, or ``tuned.toml``
        for a single design): the input scenario with the tuned gains, the spec unchanged."""
        name = self.designs[index]["tuned_file"]
        return Scenario.from_toml(self.files[name].decode("utf-8"))

    def __repr__(self) -> str:
        parts = [f"{d['controller']} γ={d['gamma']}: {d['ending']}" for d in self.designs]
        return "TuneResult(" + "; ".join(parts) + ")"

    def _repr_html_(self) -> str:
        head = ["controller", "γ", "ts, s", "ending", "free gains", "tuned values"]
        rows = [
            (
                d["controller"],
                d["gamma"],
                d["ts"],
                d["ending"],
                ", ".join(f["name"] for f in d["free"]),
                d["best"],
            )
            for d in self.designs
        ]
        return _table("rled.tune", rows, head)


def _trace(columns: List[str], data: bytes) -> Optional[Trace]:
    if not columns:
        return None
    a = _np.frombuffer(data, dtype="<f8").reshape(-1, len(columns)).copy()
    return Trace(columns, a)


def simulate(
    scenario: Optional[Scenario] = None,
    trace: bool = True,
    dissipation: bool = False,
    force_large: bool = False,
) -> SimResult:
    """One closed-loop run (``rled simulate``), with the trace as numpy arrays."""
    sc = scenario or Scenario.default()
    summary, columns, data = _rled.simulate(sc._s, trace, dissipation, force_large)
    return SimResult(summary, _trace(columns, data))


def bounds(
    scenario: Optional[Scenario] = None,
    threads: Optional[int] = None,
    progress: bool = True,
    force_large: bool = False,
) -> BoundsResult:
    """ζ, ξ and λmax from the model (``rled bounds``)."""
    sc = scenario or Scenario.default()
    return BoundsResult(_rled.bounds(sc._s, threads, progress, force_large))


def verify(
    scenario: Optional[Scenario] = None,
    samples: Optional[int] = None,
    seed: Optional[int] = None,
    controllers: Optional[List[str]] = None,
    gammas: Optional[List[float]] = None,
    shard: Optional[str] = None,
    lanes: Optional[int] = None,
    threads: Optional[int] = None,
    progress: bool = True,
    force_large: bool = False,
) -> VerifyResult:
    """Monte-Carlo and worst-case tests of ‖z‖_T ≤ γ‖w‖_T + ε0 (``rled verify``).

    ``samples``, ``seed``, ``controllers`` and ``gammas`` override the scenario's
    ``[verify]`` as the command's flags do. ``shard="K/N"`` runs only the K-th of N
    disjoint slices of the samples (no verdicts; combine the N results with :func:`merge`).
    The report does not depend on ``threads`` or ``lanes`` (most samples per SIMD pass:
    1, 2, 4, 8, 16 or 32; default the fastest for the CPU).
    """
    sc = scenario or Scenario.default()
    changes: Dict[str, Any] = {}
    if samples is not None:
        changes["verify.samples"] = samples
        changes["verify.violation_rate"] = None
    if seed is not None:
        changes["verify.seed"] = seed
    if controllers is not None:
        changes["verify.controllers"] = list(controllers)
    if gammas is not None:
        changes["verify.gammas"] = list(gammas)
    if changes:
        sc = sc.with_(changes)
    return VerifyResult(_rled.verify(sc._s, shard, lanes, threads, progress, force_large))


def _report_text(result: Any) -> str:
    if isinstance(result, (VerifyResult, TuneResult)):
        return result.json
    if isinstance(result, dict):
        return _json.dumps(result)
    with open(_os.fspath(result), encoding="utf-8") as f:
        return f.read()


def merge(
    shards: List[Union[VerifyResult, Dict[str, Any], str, "_os.PathLike[str]"]],
    threads: Optional[int] = None,
    progress: bool = True,
    force_large: bool = False,
) -> VerifyResult:
    """Combine the N shard results of ``verify(shard="K/N")`` (results, their dicts, or
    report files) into the report one whole run makes, byte for byte (``rled merge``)."""
    texts = [_report_text(s) for s in shards]
    return VerifyResult(_rled.merge(texts, threads, progress, force_large))


def tune(
    scenario: Optional[Scenario] = None,
    controllers: Optional[List[str]] = None,
    gammas: Optional[List[float]] = None,
    quick: bool = False,
    out_dir: Optional[Union[str, "_os.PathLike[str]"]] = None,
    threads: Optional[int] = None,
    progress: bool = True,
    force_large: bool = False,
) -> TuneResult:
    """Tune the free gains of each (controller, γ) until verify no longer falsifies the
    design (``rled tune``). The spec (γ, ε0, the disturbance class, the voltage limit) is
    fixed. With ``out_dir``, writes every file ``rled tune --out`` writes."""
    sc = scenario or Scenario.default()
    out = None if out_dir is None else _os.fspath(out_dir)
    text, files = _rled.tune(sc._s, controllers, gammas, quick, out, threads, progress, force_large)
    return TuneResult(text, {name: bytes(b) for name, b in files})


class ReproduceResult:
    """``rled reproduce``: ``text`` is what the command prints (the claims of §5 per
    sampling period, the verify verdicts); ``report`` the dict of ``report.json`` (every
    run's summary, the claims, the sweep); ``verify`` and ``bounds`` the verify pass and
    the bounds; ``files`` every file ``rled reproduce --out`` writes, by relative path."""

    def __init__(self, text: str, files: Dict[str, bytes]):
        self.text = text
        self.files = files
        self.report: Dict[str, Any] = _json.loads(files["report.json"])
        self.verify = VerifyResult(files["verify.json"].decode("utf-8"))
        self.bounds = BoundsResult(files["bounds.json"].decode("utf-8"))

    def claims(self) -> List[Dict[str, Any]]:
        """Every claim of §5, one dict per claim and sampling period (``ts`` added)."""
        return [dict(c, ts=p["ts"]) for p in self.report["periods"] for c in p["claims"]]

    def __repr__(self) -> str:
        return "ReproduceResult(\n" + self.text + ")"

    def _repr_html_(self) -> str:
        head = ["ts, s", "claim", "§5 says", "inequality", "numbers", "holds"]
        rows = [
            (c["ts"], c["id"], c["paper"], c["inequality"], c["numbers"], c["holds"])
            for c in self.claims()
        ]
        return _table(f"rled.reproduce ({self.report['budget']} budget)", rows, head)


def reproduce(
    scenario: Optional[Scenario] = None,
    quick: bool = False,
    out_dir: Optional[Union[str, "_os.PathLike[str]"]] = None,
    source: Optional[str] = None,
    threads: Optional[int] = None,
    progress: bool = True,
    force_large: bool = False,
) -> ReproduceResult:
    """The paper's §5 regenerated (``rled reproduce``): the bounds, the §5 runs at 1 ms and
    0.1 ms, a γ sweep, a verify pass, the claims, figures and page. Without a scenario, the
    built-in one (the paper's words on the page, also for a scenario equal to it);
    ``source`` names another scenario on the page (default ``<rled.Scenario from Python>``). ``quick`` is the reduced budget. With ``out_dir``, writes every file there."""
    sc = scenario or Scenario.default()
    out = None if out_dir is None else _os.fspath(out_dir)
    if source is None and sc.to_dict() != Scenario.default().to_dict():
        # The page names a scenario file; this one came from Python.
        source = "<rled.Scenario from Python>"
    text, files = _rled.reproduce(sc._s, quick, source, out, threads, progress, force_large)
    return ReproduceResult(text, {name: bytes(b) for name, b in files})


def report(
    result: Union[VerifyResult, TuneResult, Dict[str, Any], str, "_os.PathLike[str]"],
    out_dir: Union[str, "_os.PathLike[str]"],
    threads: Optional[int] = None,
) -> str:
    """The HTML report of a verify or tune result (``rled report``): ``index.html``, the
    report (``report.json`` or ``tune.json``), ``figures/`` and ``traces/`` in ``out_dir``.
    Returns the path of ``index.html``. ``result`` is a :class:`VerifyResult` or
    :class:`TuneResult`, its dict, or a report file's path."""
    return _rled.report(_report_text(result), _os.fspath(out_dir), threads)
