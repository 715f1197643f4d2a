"""Seeded fuzzing of the command line (issue 13): hundreds of random, mostly invalid
invocations; none may end in a traceback, every refusal is one line ``superhelix: error: …``
and exit 2, and nothing but 0, 1 or 2 is returned."""

from __future__ import annotations

import numpy as np
import pytest
from test_bag import straight_run

from superhelix_ros import cli

NUMBERS = ["0", "-1", "1e-300", "1e300", "nan", "inf", "-inf", "x", "", "0.2", "1.5", "3",
           "1e6", "2.5e-3", "0x10", "1,2"]
GAIT = {"--R": ["1.5"], "--K": ["0.2"], "--r": ["0.3"], "--N": ["1"], "--a": ["0.3"],
        "--c": ["0"]}


def _invocation(rng: np.random.Generator, bag: str, tmp: str, i: int) -> list[str]:
    kind = rng.choice(["simulate", "resistance", "sweep", "analyze", "repair"])
    pick = lambda pool: str(rng.choice(pool))  # noqa: E731
    if kind == "simulate":
        args = ["simulate", "--model", pick(["rft", "rft", "sbt", "bem"])]
        for flag, good in GAIT.items():  # each field good, bad or missing
            roll = rng.random()
            if roll < 0.6:
                args += [flag, good[0]]
            elif roll < 0.9:
                args += [flag, pick(NUMBERS)]
        for flag in ("--modes", "--panels", "--time-samples", "--tol"):
            if rng.random() < 0.3:
                args += [flag, pick(NUMBERS + ["2", "7", "5000", "1e-3"])]
        if rng.random() < 0.3:
            args += ["--chirality", pick(["same", "opposite", "both", "1", ""])]
        return args + (["--json"] if rng.random() < 0.5 else [])
    if kind == "resistance":
        return ["resistance", "--turns", pick(NUMBERS + ["2"]), "--pitch-angle",
                pick(NUMBERS + ["30", "90"]), "--eps", pick(NUMBERS + ["0.01", "0.06"]),
                "--model", "rft"]
    if kind == "sweep":
        axis = pick(["R", "K", "r", "Q", "eps", "a"])
        spec = pick(["1:2:2", "1,2", "1:2:0", "1:2:-3", "a:b:c", "1:2:1000000", "nan,1", ""])
        return ["sweep", "--grid", f"{axis}={spec}", "--set", f"{pick(['K', 'N', 'Z'])}="
                f"{pick(NUMBERS)}", "--model", "rft", "--workers", pick(["1", "0", "-1", "x"]),
                "--tol", pick(["1e-2", "0", "nan", "x"]), "--out", f"{tmp}/s{i}.csv"]
    if kind == "analyze":
        return ["analyze", pick([bag, f"{tmp}/missing.mcap", "/dev/null", tmp]),
                *(["--plot", pick([f"{tmp}/p{i}.xyz", f"{tmp}/p{i}.png"])] if rng.random() < .3
                  else []), *(["--json"] if rng.random() < 0.5 else [])]
    return ["bag", "repair", pick([bag, f"{tmp}/missing.mcap", "/dev/null"]), "-o",
            f"{tmp}/r{i}.mcap"]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_command_lines_never_end_in_a_traceback(seed, tmp_path, capsys):
    bag = str(straight_run(tmp_path / "run.mcap", n=50))
    rng = np.random.default_rng(seed)
    for i in range(100):
        argv = _invocation(rng, bag, str(tmp_path), i)
        try:
            code = cli.main(argv)
        except SystemExit as stop:  # argparse: one line too (OneLineParser)
            code = stop.code
        out, err = capsys.readouterr()
        assert code in (0, 1, 2), (argv, code, err)
        assert "Traceback" not in err and "Traceback" not in out, (argv, err)
        if code == 2:
            errors = [line for line in err.splitlines() if line.startswith("superhelix: error:")]
            assert len(errors) == 1, (argv, err)
