"""The Python front end against the command line: the same scenario and seed must give
the same bytes through both, since both run the same library code. The `rled` binary is
the workspace's release build (`cargo build --release`), or $RLED_BIN."""

import json
import os
import signal
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import rled

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("RLED_BIN", str(ROOT / "target" / "release" / "rled"))

# The small scenario the Rust tests share (tests/data/small.toml): seconds, not minutes.
SMALL = (ROOT / "tests" / "data" / "small.toml").read_text()


def cli(*args, check=True):
    r = subprocess.run([BIN, *args], capture_output=True, text=True)
    if check and r.returncode not in (0, 1):
        raise AssertionError(f"rled {' '.join(args)}: exit {r.returncode}: {r.stderr}")
    return r


@pytest.fixture(scope="module")
def binary():
    if not Path(BIN).exists():
        pytest.fail(f"{BIN} is missing: run `cargo build --release` first (or set RLED_BIN)")
    return BIN


def test_simulate_summary_is_the_cli_summary_byte_for_byte(binary, tmp_path):
    sc = rled.Scenario.default().with_(controller="ral", gamma=0.3, horizon=3.0)
    cfg = tmp_path / "s.toml"
    cfg.write_text(sc.to_toml())
    cli("simulate", "--config", str(cfg), "--out", str(tmp_path / "out"))
    expected = (tmp_path / "out" / "summary.json").read_text()
    r = rled.simulate(sc)
    assert r.summary_json == expected
    assert r.summary == json.loads(expected)
    # The trace: the CLI's trace.csv, column for column (CSV holds the shortest
    # round-trip decimal of each f64, so parsing it gives the same numbers).
    csv = (tmp_path / "out" / "trace.csv").read_text().splitlines()
    assert r.trace.columns == csv[0].split(",")
    rows = np.array([[float(x) for x in line.split(",")] for line in csv[1:]])
    assert rows.shape == r.trace.array.shape
    assert np.array_equal(rows, r.trace.array)


def test_trace_has_the_documented_shape_and_units():
    ts, every, horizon = 1e-3, 10, 3.0
    sc = rled.Scenario.default().with_(controller="ral", horizon=horizon, ts=ts)
    assert sc["simulation.trace_every"] == every
    tr = rled.simulate(sc).trace
    rows = round(horizon / (ts * every))  # t = 0, Δ, 2Δ, … before the horizon (Δ = ts·trace_every)
    n, p = 2, 5  # the paper's arm: two joints, five parameters a = [j1, j2, j3, d1, d2]
    assert tr.t.shape == (rows,)
    assert np.allclose(np.diff(tr.t), ts * every, rtol=0, atol=1e-12)  # s
    for name in ("e", "de", "I", "eta", "v", "w"):
        assert getattr(tr, name).shape == (rows, n), name
    assert tr.a_hat.shape == (rows, p)
    # Units, by physics rather than by number: w is the scenario's disturbance in N·m,
    # [1.0, 0.1] sin(1.5πt), so its trace is that function of t.
    w_expected = np.outer(np.sin(1.5 * np.pi * tr.t), [1.0, 0.1])
    assert np.allclose(tr.w, w_expected, rtol=0, atol=1e-9)
    # The reference starts at θd(0) = 0 from θ(0) = 0: e(0) = 0 rad.
    assert np.allclose(tr.e[0], 0.0)
    # RBL has no estimate.
    assert rled.simulate(sc.with_(controller="rbl")).trace.a_hat is None


def test_verify_equals_the_cli_for_the_same_seed(binary, tmp_path):
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL)
    out = tmp_path / "v.json"
    r = cli("verify", "--config", str(cfg), "--seed", "7", "--samples", "6", "--out", str(out))
    py = rled.verify(rled.Scenario.from_toml(cfg), samples=6, seed=7, threads=1, progress=False)
    assert py.json == out.read_text()
    assert py.passed == (r.returncode == 0)
    v = py.verdicts()
    assert [x["controller"] for x in v] == ["rbl"] and v[0]["samples"] == 6
    assert "<table>" in py._repr_html_()


def test_a_report_page_from_a_python_result(tmp_path):
    sc = rled.Scenario.from_toml(SMALL)
    res = rled.verify(sc, progress=False)
    index = rled.report(res, tmp_path / "page")
    html = Path(index).read_text()
    assert "Verdicts" in html
    assert (tmp_path / "page" / "report.json").read_text() == res.json


def test_bad_input_raises_value_error_naming_the_field():
    sc = rled.Scenario.default()
    with pytest.raises(ValueError, match=r"gains\.gamma"):
        sc.with_(gamma=-1.0)
    with pytest.raises(ValueError, match=r"simulation\.ts"):
        sc.with_(ts=0.0)
    with pytest.raises(ValueError, match=r"gains\.no_such_gain"):
        sc.with_(gains__no_such_gain=1.0)
    with pytest.raises(ValueError, match=r"controller\.kind"):
        sc.with_(controller="pid")
    with pytest.raises(ValueError, match=r"threads = 0"):
        rled.verify(rled.Scenario.from_toml(SMALL), threads=0)
    with pytest.raises(ValueError, match=r"controllers\[0\]"):
        rled.tune(sc, controllers=["pid"])
    # The message is the command line's: the same line `rled simulate` prints after "error: ".
    with pytest.raises(ValueError) as e:
        rled.Scenario.from_toml("[simulation]\nts = -1e-3\n")
    assert "simulation.ts" in str(e.value)


def test_input_errors_carry_the_field_value_and_reason():
    sc = rled.Scenario.default()
    with pytest.raises(rled.InputError) as e:
        sc.with_(gamma=-1.5)
    assert isinstance(e.value, ValueError)
    assert (e.value.field, e.value.value, e.value.reason) == ("gains.gamma", "-1.5", "must be > 0")
    assert str(e.value) == "gains.gamma = -1.5: must be > 0"
    # A change that does not parse names its dotted path and the value as given.
    with pytest.raises(rled.InputError) as e:
        sc.with_(controller="pid")
    assert e.value.field == "controller.kind" and e.value.value == '"pid"'
    with pytest.raises(rled.InputError) as e:
        rled.verify(rled.Scenario.from_toml(SMALL), threads=0)
    assert (e.value.field, e.value.value) == ("threads", "0")
    # Under a context (`reports[1]: …`) the evidence is the inner error's.
    sc = rled.Scenario.from_toml(SMALL)
    whole = rled.verify(sc, seed=3, progress=False)
    with pytest.raises(rled.InputError) as e:
        rled.merge([rled.verify(sc, seed=3, shard="1/2", progress=False), whole], progress=False)
    assert (e.value.field, e.value.value) == ("shard", "null")
    assert str(e.value).startswith("reports[1]: shard = null: a full report")


def test_file_errors_carry_the_path(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    out = blocker / "page"
    res = rled.verify(rled.Scenario.from_toml(SMALL), seed=3, progress=False)
    with pytest.raises(rled.FileError) as e:
        rled.report(res, out)
    assert isinstance(e.value, OSError)
    assert e.value.path == str(out) and e.value.filename == str(out)
    assert e.value.reason == f"{blocker} is not a directory"
    assert str(e.value) == f"out_dir {out}: {blocker} is not a directory"
    assert not out.exists()
    # A result that is not a report is not a file: a plain ValueError.
    with pytest.raises(ValueError) as e:
        rled.report({"x": 1}, tmp_path / "page")
    assert not isinstance(e.value, OSError)
    assert str(e.value).startswith("result: not a verify report")
    # A file that cannot be read: the operating system's errno comes along.
    missing = tmp_path / "missing.toml"
    with pytest.raises(rled.FileError) as e:
        rled.Scenario.from_toml(missing)
    assert e.value.path == str(missing) and e.value.errno == 2
    assert str(e.value).startswith(f"cannot read scenario file {missing}: ")
    # A file that is not what it should be: the path and the parser's reason.
    bad = tmp_path / "bad.toml"
    bad.write_text("[gains\n")
    with pytest.raises(rled.FileError) as e:
        rled.Scenario.from_toml(bad)
    assert e.value.path == str(bad) and e.value.errno is None
    assert str(e.value) == f"{bad}: {e.value.reason}" and e.value.reason.startswith("line 1: ")


def test_the_cli_and_python_print_the_same_message(binary, tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[gains]\ngamma = -2.0\n")
    r = cli("simulate", "--config", str(cfg), check=False)
    assert r.returncode == 2
    with pytest.raises(ValueError) as e:
        rled.Scenario.from_toml(cfg)
    assert r.stderr.strip() == f"error: {e.value}"


def test_scenario_round_trips_through_toml():
    sc = rled.Scenario.default().with_({"gains.alpha1": 12.5}, payload=0.1)
    back = rled.Scenario.from_toml(sc.to_toml())
    assert back.to_dict() == sc.to_dict()
    assert back["gains.alpha1"] == 12.5 and back["arm.payload"] == 0.1
    assert sc.controller == "rbl" and sc.gamma == 0.15 and sc.ts == 1e-3


def test_ctrl_c_interrupts_a_long_verify():
    # A verify of the default scenario runs for minutes; SIGINT after a second must stop
    # it with KeyboardInterrupt (checked between samples), not after it finishes.
    # Python's own Ctrl-C handler, whatever the parent left: a process started in the
    # background of a non-interactive shell inherits SIGINT ignored.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            rled.verify(rled.Scenario.default(), progress=False)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    # The library is usable afterwards (rayon's pool survived the unwinding).
    assert rled.simulate(rled.Scenario.default().with_(horizon=3.0), trace=False).summary


def test_tune_returns_the_files_and_a_tuned_scenario(tmp_path):
    sc = rled.Scenario.from_toml(SMALL).with_(
        {"tune.rounds": 2, "tune.pool_samples": 2, "tune.attack_every": 2, "tune.attack_samples": 6}
    )
    t = rled.tune(sc, controllers=["rbl"], gammas=[1.0], progress=False)
    assert set(t.files) == {"tuned.toml", "verify.json", "tune.json"}
    assert t.files["tune.json"].decode() == t.json
    tuned = t.tuned_scenario()
    # The spec is fixed: γ and the disturbance class are the input's.
    assert tuned.gamma == 1.0
    assert tuned["verify.distribution"] == sc["verify.distribution"]
    assert tuned["disturbance"] == sc["disturbance"]
    # Its page, as `rled report tune.json` draws it.
    page = Path(rled.report(t, tmp_path / "tune-page"))
    assert "rled tune report" in page.read_text()
    assert (page.parent / "tune.json").read_text() == t.json


def test_shards_merge_into_the_whole_run():
    sc = rled.Scenario.from_toml(SMALL)
    whole = rled.verify(sc, seed=3, progress=False)
    parts = [rled.verify(sc, seed=3, shard=f"{k}/3", progress=False) for k in (1, 2, 3)]
    # A shard has rows and no verdict; the merge is the whole run, byte for byte.
    assert all(d["verdict"] is None for p in parts for d in p.designs)
    assert sorted(r["index"] for p in parts for r in p.designs[0]["rows"]) == list(range(6))
    assert rled.merge(parts[::-1], progress=False).json == whole.json
    with pytest.raises(ValueError, match=r"shard = 2/3: given 2 times"):
        rled.merge([parts[0], parts[1], parts[1]], progress=False)
    with pytest.raises(ValueError, match=r"^shard = 4/3"):
        rled.verify(sc, shard="4/3")
    with pytest.raises(ValueError, match=r"^lanes = 3"):
        rled.verify(sc, lanes=3)


def test_reproduce_writes_what_the_cli_writes(binary, tmp_path):
    # The small scenario keeps both reproductions to seconds; `source` is what the page
    # and report.json call the scenario, as the CLI's --config path.
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL)
    out = tmp_path / "cli"
    r = cli("reproduce", "--quick", "--config", str(cfg), "--out", str(out), "--threads", "1")
    assert r.returncode == 0, r.stderr
    py = rled.reproduce(
        rled.Scenario.from_toml(cfg), quick=True, source=str(cfg), out_dir=tmp_path / "py",
        threads=2, progress=False,
    )
    written = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert sorted(py.files) == written
    for name in written:
        cli_bytes = (out / name).read_bytes()
        assert (tmp_path / "py" / name).read_bytes() == py.files[name], name
        timed = {"report.json": "stage_seconds", "bounds.json": "timing"}.get(name)
        if timed:
            # Only the timings (and the thread count beside them) may differ.
            a, b = json.loads(cli_bytes), json.loads(py.files[name])
            a.pop(timed), b.pop(timed)
            assert a == b, name
        else:
            assert py.files[name] == cli_bytes, name
    # The printed summary is the command's, up to its last line (the files and timings).
    assert r.stdout.startswith(py.text)
    assert py.verify.json == (out / "verify.json").read_text()
    claims = py.claims()
    assert claims and {c["ts"] for c in claims} == {1e-3, 1e-4}
    assert all(isinstance(c["holds"], bool) for c in claims)
    assert "<table>" in py._repr_html_()


def test_a_system_scenario_simulates_as_the_cli_does(binary, tmp_path):
    # `[system] kind = "lti"` (examples/lti.toml: π²/(s² + 0.4πs + π²), H∞ norm
    # 1/(2ζ√(1 − ζ²)) = 2.5516) driven at its resonance, 0.5 Hz: the summary of one run,
    # no trace, the same bytes as the CLI's.
    cfg = tmp_path / "lti.toml"
    cfg.write_text(
        (ROOT / "examples" / "lti.toml").read_text()
        + '\n[disturbance]\nkind = "sinusoid"\namplitude = [1.0]\nfrequency_hz = [0.5]\nphase = [0.0]\n'
    )
    cli("simulate", "--config", str(cfg), "--out", str(tmp_path / "out"))
    r = rled.simulate(rled.Scenario.from_toml(cfg))
    assert r.summary_json == (tmp_path / "out" / "summary.json").read_text()
    assert r.trace is None
    # From rest, no input's truncated gain exceeds the H∞ norm.
    assert 1.0 < r.summary["ratio"] <= 2.5516 * 1.001
