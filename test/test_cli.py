"""The ``superhelix`` command line, run as a user runs it (a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_bag import run_cli

SIMULATE_KEYS = {"U_mean", "U_tilde", "Uz_mean", "Ub_mean", "eta", "L", "eps", "c0", "modes",
                 "model", "chirality", "species", "gait", "units", "error_estimate", "converged",
                 "resolution", "U_mean_si", "scales"}


def run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "superhelix_ros", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_simulate_json_is_one_object_with_the_documented_keys():
    out = run("simulate", "--species", "culicoides_melleus", "--chirality", "opposite", "--json")
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    assert SIMULATE_KEYS <= set(record)
    assert record["U_tilde"] == pytest.approx(0.1501, rel=0.01)
    assert record["eta"] == pytest.approx(0.01488, rel=0.02)  # a fraction, not percent
    assert record["U_tilde"] == pytest.approx(np.linalg.norm(record["U_mean"]))
    assert record["Uz_mean"] == record["U_mean"][2]
    assert set(record["gait"]) == {"R", "K", "r", "c", "N", "a"}
    assert record["gait"]["K"] == pytest.approx(0.16 / (1 + 0.97239 * 0.16), rel=1e-4)


def test_simulate_with_a_head_and_a_load_reports_the_loaded_mean_and_its_error():
    out = run("simulate", "--species", "culicoides_melleus", "--head-radius", "2", "--force",
              "0,0,10", "--load-frame", "body", "--periods", "4", "--json")
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    assert SIMULATE_KEYS <= set(record)
    assert record["head"]["head_radius"] == 2.0 and record["head"]["centre_z"] < 0
    loaded = record["loaded"]
    assert loaded["periods"] == 4.0 and loaded["load_frame"] == "body"
    assert loaded["error_estimate"] < 1e-3
    # pushing along +z slows a swimmer that swims towards -z
    assert record["Uz_mean"] < loaded["U_mean"][2] < 0


def test_resistance_of_a_frozen_gait_is_symmetric_and_a_head_adds_drag():
    plain = json.loads(run("resistance", "--species", "lygaeus", "--t", "1", "--json").stdout)
    headed = run("resistance", "--species", "lygaeus", "--t", "1", "--head-radius", "3",
                 "--json")
    assert headed.returncode == 0, headed.stderr
    R0, R1 = np.array(plain["R"]), np.array(json.loads(headed.stdout)["R"])
    assert 0 < json.loads(headed.stdout)["error_estimate"] < 1e-4
    for R in (R0, R1):
        assert np.abs(R - R.T).max() < 1e-3 * np.abs(R).max()
        assert np.linalg.eigvalsh(0.5 * (R + R.T))[0] > 0
    assert all(R1[i, i] > R0[i, i] for i in range(6))


def test_simulate_text_reports_the_wavelength_conversion_and_direction():
    out = run("simulate", "--species", "culicoides_melleus", "--chirality", "same", "--model",
              "rft")
    assert out.returncode == 0, out.stderr
    assert "2-D -> 3-D minor wavelength applied" in out.stdout
    assert "against the wave" in out.stdout and "model rft" in out.stdout


def test_command_line_gait_overrides_the_preset_without_correction():
    out = run("simulate", "--species", "culicoides_melleus", "--chirality", "opposite", "--R",
              "2.0", "--modes", "90", "--json")
    record = json.loads(out.stdout)
    assert record["gait"]["R"] == 2.0 and record["modes"] == 90


@pytest.mark.parametrize(
    "args, words",
    [
        (["simulate", "--R", "-1", "--K", "0.2", "--r", "0.3", "--N", "3", "--a", "0.2"],
         "R = -1 is out of range"),
        (["simulate", "--R", "nan", "--K", "0.2", "--r", "0.3", "--N", "3", "--a", "0.2"],
         "R = nan is not a finite number"),
        (["simulate", "--R", "1", "--K", "0.2", "--r", "0.3", "--N", "0", "--a", "0.2"],
         "N = 0 is out of range"),
        (["simulate", "--R", "1", "--K", "0.2", "--r", "0.3", "--N", "3", "--a", "9"],
         "eps"),
        (["simulate", "--species", "homo_sapiens", "--chirality", "same"], "not known"),
        (["simulate", "--species", "lygaeus", "--chirality", "same", "--modes", "5000"],
         "modes = 5000 is out of range: allowed integer 2 <= modes <= 1500"),
        (["simulate", "--species", "lygaeus", "--tol", "0"],
         "tolerance = 0.0 is out of range: allowed 1e-12 <= tolerance <= 0.5"),
        (["resistance", "--turns", "3", "--pitch-angle", "30", "--eps", "0.5"], "eps = 0.5"),
        (["simulate", "--species", "culicoides_melleus", "--R", "1e300"], "0.001 <= R <= 100"),
        (["simulate", "--species", "culicoides_melleus", "--R", "1e-300"], "0.001 <= R <= 100"),
        (["sweep", "--species", "culicoides_melleus", "--grid", "R=1,2", "--workers", "-1"],
         "--workers = -1 is out of range: allowed 1 to 64"),
        (["simulate", "--species", "lygaeus", "--force", "1,2"],
         "--force '1,2' is not three finite numbers: allowed X,Y,Z"),
        (["simulate", "--species", "lygaeus", "--force", "1,nan,0"], "--force '1,nan,0'"),
        (["simulate", "--species", "lygaeus", "--head-radius", "0"],
         "head_radius = 0 is out of range: allowed 0 < head_radius <= 1000"),
        (["simulate", "--species", "lygaeus", "--head-radius", "1", "--head-aspect", "0.5"],
         "head_aspect = 0.5 is out of range: allowed 1 <= head_aspect <= 100"),
        (["simulate", "--species", "lygaeus", "--force", "0,0,1", "--periods", "0"],
         "periods = 0 is out of range: allowed 0.01 <= periods <= 1000"),
        (["simulate", "--species", "lygaeus", "--field", "0,0,1"],
         "a magnetic torque needs both --field and --moment"),
        (["resistance", "--species", "lygaeus", "--turns", "3"], "not both"),
        (["resistance", "--turns", "3", "--pitch-angle", "40", "--eps", "0.01", "--t", "5"],
         "not both"),
        (["simulate", "--species", "lygaeus", "--field-frequency", "5"],
         "--field-frequency needs --field and --moment"),
        (["simulate", "--species", "lygaeus", "--force", ""], "--force '' is not three numbers"),
        (["simulate", "--species", "lygaeus", "--force", "0,0,1", "--load-at", "head"],
         "--load-at head needs a head (--head-radius)"),
        (["simulate", "--species", "lygaeus", "--periods", "3"], "--periods needs a load"),
        (["simulate", "--species", "lygaeus", "--force", "1e20,0,0"],
         "allowed <= 10, a load of at most"),
        (["simulate", "--species", "lygaeus", "--field", "1,0,0", "--moment", "0,1,0",
          "--field-frequency", "1e308"], "allowed |field_frequency| <= 10"),
        (["simulate", "--species", "lygaeus", "--head-radius", "1", "--head-gap", "0.01"],
         "head_gap = 0.01 is out of range: allowed head_gap > a"),
        (["resistance", "--species", "lygaeus", "--t", "nan"], "t = nan is out of range"),
        (["resistance", "--species", "lygaeus", "--t", "1e308"],
         "allowed a finite phase, |t| <= 1e+06"),
        (["resistance", "--species", "lygaeus", "--t", "-1e7"],  # a negative exponent value
         "allowed a finite phase, |t| <= 1e+06"),
        (["sweep", "--species", "culicoides_melleus", "--grid", "R=1,2", "--workers",
          "1000000"], "--workers = 1000000 is out of range: allowed 1 to 64"),
        (["sweep", "--species", "culicoides_melleus", "--grid", "R=1,2", "--scheduler",
          "ftp://x"], "allowed serial, local or a Dask scheduler address"),
        (["sweep", "--species", "culicoides_melleus", "--grid", "R=2,-1"],
         "the sweep's R = -1.0 makes no gait (R = -1 is out of range"),
        (["sweep", "--species", "culicoides_melleus", "--grid", "R=nan:2:3"],
         "nan is not a finite number"),
        (["sweep", "--species", "culicoides_melleus", "--grid", "R=7,9", "--set", "K=1e-12"],
         "the sweep's first point (R=7.0, K=1e-12"),
    ],
)
def test_bad_input_exits_2_with_one_clear_line_and_no_traceback(args, words):
    out = run(*args)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert words in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_resistance_json_gives_a_symmetric_positive_definite_matrix():
    out = run("resistance", "--turns", "2", "--pitch-angle", "40", "--eps", "0.01", "--json")
    assert out.returncode == 0, out.stderr
    R = np.array(json.loads(out.stdout)["R"])
    assert R.shape == (6, 6)
    assert np.abs(R - R.T).max() < 1e-10 * np.abs(R).max()
    assert np.linalg.eigvalsh((R + R.T) / 2).min() > 0


@pytest.mark.slow
def test_table_lists_all_species_with_progress_on_stderr():
    out = run("table", "--json", timeout=600)
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)["rows"]
    assert len(rows) == 16
    assert {r["chirality"] for r in rows} == {"same", "opposite"}
    assert "100.0%" in out.stderr
    culi = [r for r in rows if r["species"] == "culicoides_melleus"]
    assert all(abs(r["published"]["dU"]) < 0.08 for r in culi)


def test_console_script_is_installed_beside_the_interpreter():
    script = Path(sys.executable).with_name("superhelix")
    if not script.exists():
        pytest.skip("package not pip-installed in this interpreter's environment")
    out = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "simulate" in out.stdout


def test_every_command_and_executable_answers_help_in_plain_text():
    for args in (["--help"], ["simulate", "--help"], ["sweep", "--help"], ["replay", "--help"],
                 ["record", "--help"], ["analyze", "--help"], ["parameters", "--help"]):
        out = run(*args)
        assert out.returncode == 0, (args, out.stderr)
        assert out.stdout.startswith("usage: superhelix"), (args, out.stdout[:80])
        assert "``" not in out.stdout and ":mod:" not in out.stdout


def test_simulate_defaults_to_opposite_chirality_as_the_node_does():
    out = run("simulate", "--species", "culicoides_melleus", "--json")
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    assert record["chirality"] == "opposite"
    assert record["U_tilde"] == pytest.approx(0.1501, rel=1e-3)


def test_simulate_text_and_json_report_the_same_resolution_and_the_accuracy():
    text = run("simulate", "--species", "culicoides_melleus", "--convergence").stdout
    record = json.loads(run("simulate", "--species", "culicoides_melleus", "--convergence",
                            "--json").stdout)
    res = record["resolution"]
    assert (f"{res['panels']} panels ({res['graded_panels']} after end grading) x 12 = "
            f"{res['nodes']} nodes") in text
    assert record["error_estimate"] <= 1e-4 and record["converged"] is True
    assert record["tolerance"] == 1e-4 and record["accuracy"]["levels"] == len(record["levels"])
    assert f"error estimate {record['error_estimate']:.1e}" in text
    assert "tolerance 0.0001: converged" in text
    assert record["units"]["eta"].startswith("fraction")


def test_too_few_modes_are_refused_with_the_allowed_range():
    out = run("simulate", "--species", "culicoides_melleus", "--modes", "1")
    assert out.returncode == 2
    assert "modes = 1 is out of range: allowed integer 2 <= modes" in out.stderr


def test_a_resistance_matrix_that_is_not_positive_definite_is_flagged_and_exits_1(capsys):
    code, out, err = run_cli(capsys, "resistance", "--turns", "50", "--pitch-angle", "60",
                             "--eps", "0.005")
    assert code == 1 and "NOT PHYSICAL: R is not positive definite" in err
    assert "definiteness limit 68" in err and "R (rows" in out
    code, _, err = run_cli(capsys, "resistance", "--turns", "3", "--pitch-angle", "30",
                           "--eps", "0.005")
    assert code == 0 and err == ""


def test_too_few_modes_to_truncate_are_never_reported_as_exact(capsys):
    code, out, err = run_cli(capsys, "simulate", "--species", "lygaeus", "--modes", "2",
                             "--json", "--certificate", "levels")
    rec = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert code == 1 and rec["converged"] is False and rec["error_estimate"] is None
    assert rec["accuracy"]["components"]["modes"] is None  # infinite: nothing bounds it
    assert "not converged" in err
    # the residual certificate needs no truncation: it judges 2 modes, far off
    code, out, err = run_cli(capsys, "simulate", "--species", "lygaeus", "--modes", "2",
                             "--json")
    rec = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert code == 1 and rec["converged"] is False and rec["error_estimate"] > 1.0


def test_argparse_errors_are_one_line_naming_the_help_to_read():
    for args, words in ((["simulate", "--tol", "abc"], "invalid float value: 'abc'"),
                        (["bogus"], "invalid choice: 'bogus'"),
                        (["bag", "repair"], "required: bag")):
        out = run(*args, timeout=60)
        lines = out.stderr.strip().splitlines()
        assert out.returncode == 2 and len(lines) == 1, (args, out.stderr)
        assert lines[0].startswith("superhelix: error: ") and words in lines[0]
        assert "--help)" in lines[0] and "usage:" not in out.stderr


def test_a_filament_beyond_slender_body_theory_is_said_once_and_has_no_efficiency(capsys):
    # eps = 0.031 puts the first guess (127 modes) far beyond the definiteness limit (11):
    # the operator is not dissipative, the power negative, and an efficiency meaningless
    code, out, err = run_cli(capsys, "simulate", "--species", "culicoides_melleus", "--a", "5",
                             "--certificate", "levels")
    assert code == 1
    assert out.count("not dissipative at") == 1 and "; and" not in out
    assert "eta          0 %: the mean power <P> = -" in out
    assert err.count("\n") == 1 and "not converged to 0.0001" in err


def test_a_reader_that_goes_away_ends_the_output_without_a_traceback():
    proc = subprocess.Popen([sys.executable, "-m", "superhelix_ros", "parameters"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # as `| head` does, before the command has written
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1
    assert err == ""


def test_a_progress_bar_off_a_terminal_writes_whole_lines_only_now_and_then():
    import io

    from superhelix_ros.progress import ProgressBar

    def drawn(**intervals: float) -> str:
        stream = io.StringIO()  # not a terminal
        bar = ProgressBar(4, stream=stream, **intervals)
        for done in range(5):
            bar.update(done, f"case {done}")
        bar.close()
        return stream.getvalue()

    quick = drawn(interval=0.0)
    assert quick.count("\n") == 1 and "\r" not in quick
    assert quick.startswith("[" + "#" * 30 + "] 100.0%")
    # a long run still says it is alive: a whole line per log interval
    slow = drawn(log_interval=0.0)
    assert slow.count("\n") == 5 and "\r" not in slow


def test_an_empty_path_or_species_is_refused_not_taken_for_the_working_directory(capsys):
    for args, words in ((["sweep", "--species", "lygaeus", "--grid", "R=1,2", "--out", ""],
                         "argument --out: '' is an empty path"),
                        (["interact", "--config", " "], "argument --config: ' ' is an empty"),
                        (["simulate", "--species", ""], "species = '' is not known"),
                        (["sweep", "--species", "lygaeus", "--grid", "R=1,2", "--set", "c=abc"],
                         "--set 'c=abc': values must be")):
        if "argument" in words:  # argparse's own exit
            with pytest.raises(SystemExit, match="2"):
                run_cli(capsys, *args)
            err = capsys.readouterr().err
        else:
            code, _, err = run_cli(capsys, *args)
            assert code == 2
        assert words in err and err.count("\n") == 1, err
