"""The command line: every command, its JSON, its help, and its errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from flexantenna.cli import build_parser, main


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict[str, object]:
    assert main(argv) == 0
    out: dict[str, object] = json.loads(capsys.readouterr().out)
    return out


def test_score_json(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(
        capsys, ["score", "--masses", "0.49,0.41,0.10", "--positions", "0.26,0.70,1", "--json"]
    )
    assert out["mse"] == pytest.approx(0.00802, abs=5e-5)
    assert isinstance(out["mse_fine"], float)


def test_fit_json(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, ["fit", "--masses", "2", "--json"])
    assert set(out) >= {"masses", "positions", "mse", "method"}
    assert out["method"] == "optimize" and len(out["masses"]) == 2  # type: ignore[arg-type]
    grid = _json(capsys, ["fit", "--masses", "2", "--method", "grid", "--json"])
    assert out["mse"] <= grid["mse"]  # type: ignore[operator]


def test_modes_json(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, ["modes", "--contact", "0.5", "--json"])
    exact, model = out["exact"], out["model"]
    assert exact[0] == pytest.approx(math.pi**2, abs=1e-4)  # type: ignore[index]
    assert model[0] == pytest.approx(exact[0], rel=0.01)  # type: ignore[index]
    assert len(exact) == 3  # type: ignore[arg-type]
    free = _json(capsys, ["modes", "--json"])
    assert free["exact"][0] == pytest.approx(3.5160, abs=1e-4)  # type: ignore[index]
    at_mass = _json(capsys, ["modes", "--contact", "0.7", "--json"])
    assert len(at_mass["model"]) == 2 and at_mass["kind"] == "at_mass"  # type: ignore[arg-type]
    custom = _json(
        capsys,
        ["modes", "--contact", "0.4", "--masses", "0.6,0.4", "--positions", "0.5,1", "--json"],
    )
    assert len(custom["model"]) == 2  # type: ignore[arg-type]


def test_modes_from_a_parameter_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text("[layout]\nmasses = [0.6, 0.4]\npositions = [0.5, 1.0]\n")
    out = _json(capsys, ["modes", "--params", str(path), "--json"])
    assert len(out["model"]) == 2  # type: ignore[arg-type]


def test_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["modes", "--contact", "0.9"]) == 0
    assert "exact" in capsys.readouterr().out
    assert main(["score", "--masses", "1", "--positions", "1"]) == 0
    assert "infinite" in capsys.readouterr().out


def test_infinite_mse_is_null_in_json(capsys: pytest.CaptureFixture[str]) -> None:
    """An infinite MSE is null in the JSON, and the JSON says why (``fit`` once left it
    unexplained); a finite one carries no note."""
    for argv in (["score", "--masses", "1", "--positions", "1"], ["fit", "--masses", "1"]):
        out = _json(capsys, [*argv, "--json"])
        assert out["mse"] is None and "no vibration mode" in str(out["mse_note"])
    assert "mse_note" not in _json(capsys, ["fit", "--masses", "2", "--json"])


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["score", "--masses", "0.5,0.4", "--positions", "0.5,1"], "sum to 0.9"),
        (["score", "--masses", "0.5,0.5", "--positions", "0.5,0.9"], "must be 1"),
        (["run", "--rdt-port", "5"], "--rdt-port is for --hil HOST (a served twin) only"),
        (["modes", "--masses", "1"], "give both --masses and --positions"),
        (["modes", "--params", "/nonexistent/p.toml"], "cannot read parameter file"),
        (["fit", "--masses", "4", "--method", "grid"], "n <= 3"),
    ],
)
def test_user_errors_give_one_line_and_status_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexantenna: error:") and message in err and "\n" not in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["score", "--masses", "a,b", "--positions", "1"], "not a comma-separated list"),
        (["modes", "--contact", "x"], "'x' is not a number"),
        (["fit", "--masses", "0"], "--masses"),
        (["modes", "--contact", "nan"], "'nan' is not finite"),
        (["modes", "--contact", "1.5"], "not a contact point in [0.001, 1]"),
        (["modes", "--contact", "0"], "not a contact point in [0.001, 1]"),
        # Once a division by zero and a mesh error: a contact at the clamp.
        (["modes", "--contact", "5e-324"], "not a contact point in [0.001, 1]"),
        (["twin", "modes", "--contact", "5e-324"], "not a contact point in [0.001, 1]"),
        (["design", "--contact", "1e-9"], "not a contact point in [0.001, 1]"),
        # Once an encoding error from the name resolver.
        (["run", "--hil", "not..a..host"], "'not..a..host' is not an IP address or a host name"),
        (["twin", "serve", "--host", "bad_name"], "is not an IP address or a host name"),
    ],
)
def test_argument_errors_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_every_command_has_help() -> None:
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    assert set(commands) >= {"fit", "score", "modes", "report"}
    for name in commands:
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0


def test_installed_entry_point_never_shows_a_traceback() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "flexantenna.cli", "score", "--masses", "2", "--positions", "1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1


HEAVY = ("numpy", "scipy", "control", "matplotlib", "sympy", "pyarrow", "dask")

# Every command's --help in one fresh interpreter, then the heavy packages it has loaded.
_EVERY_HELP = """
import argparse, contextlib, io, json, sys
from flexantenna.cli import build_parser, main

def commands(parser, prefix):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield [*prefix, name]
                yield from commands(sub, [*prefix, name])

argvs = [[], *commands(build_parser(), [])]
for argv in argvs:
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            main([*argv, "--help"])
        except SystemExit as exc:
            assert exc.code == 0, argv
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(sys.argv[1:]))
print(json.dumps({"helps": len(argvs), "heavy": heavy}))
"""


def test_help_imports_no_numerical_code() -> None:
    # Structure, not time: --help must not load numpy, scipy, python-control, matplotlib,
    # sympy, pyarrow or dask (each command imports them when it runs); benchmarks/run.py
    # times it.
    proc = subprocess.run(
        [sys.executable, "-c", _EVERY_HELP, *HEAVY],
        capture_output=True, text=True, check=True, timeout=120,
    )  # fmt: skip
    out = json.loads(proc.stdout)
    assert out["helps"] >= 17  # the top level, every command and the twin/hardware ones
    assert out["heavy"] == []


def test_the_parser_offers_the_truncations_the_model_has() -> None:
    from flexantenna.cli.model import TRUNCATIONS
    from flexantenna.linear import TRUNCATIONS as MODEL_TRUNCATIONS

    assert TRUNCATIONS == MODEL_TRUNCATIONS


def test_a_late_loop_says_its_timing_and_what_to_try() -> None:
    """A run that ended ``late_loop`` prints the loop's period percentiles and late ticks,
    and the options it did not use (a real-time priority, locked memory), besides an idle
    machine."""
    from flexantenna.cli.summary import late_loop_advice

    summary = {"loop_period_p50_us": 1000.2, "loop_period_p99_us": 2350.0,
               "loop_period_max_us": 9120.0, "late_ticks": 7}  # fmt: skip
    plain = late_loop_advice(summary, 3, priority=None, lock_memory=False)
    assert "p50 1000 us, p99 2350 us, max 9120 us; 7 late ticks" in plain
    assert "more than 3 in a row" in plain
    assert "--rt-priority" in plain and "--lock-memory" in plain and "idle machine" in plain
    tuned = late_loop_advice(summary, 3, priority=80, lock_memory=True)
    assert "--rt-priority" not in tuned and "--lock-memory" not in tuned
    assert "idle machine" in tuned
    assert "p99 ? us" in late_loop_advice({}, 3, priority=None, lock_memory=False)
