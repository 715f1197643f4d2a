"""Parametric studies: grids, resumable sweeps (serial, local pool, Dask), the figures."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from superhelix_ros import cli
from superhelix_ros.model import SuperhelixError, swim
from superhelix_ros.studies import ResultStore, expand, parse_axis, read_rows, run_sweep
from superhelix_ros.studies.evaluate import COLUMNS, gait_of
from superhelix_ros.studies.figures import FIGURES, make_figures
from superhelix_ros.studies.runner import pool_map

FIXED = {"K": 0.16, "a": 0.28, "N": 3.0}
VOLATILE = {"wall_time"}


def same_rows(a: list[dict], b: list[dict]) -> bool:
    strip = [[{k: v for k, v in r.items() if k not in VOLATILE} for r in rows] for rows in (a, b)]
    return strip[0] == strip[1]


def small_points():
    return expand([parse_axis("R=1,2"), parse_axis("r=0.2,0.4")], FIXED,
                  chiralities=("same", "opposite"), models=("rft", "sbt"))


def test_axis_parsing_and_bad_axes():
    assert parse_axis("R=1:10:19")[1][:3] == [1.0, 1.5, 2.0]
    assert parse_axis("r=0,0.25")[1] == [0.0, 0.25]
    for bad in ("R=1:2", "Q=1:2:3", "R", "R=1:2:0", "r=a,b"):
        with pytest.raises(SuperhelixError):
            parse_axis(bad)
    with pytest.raises(SuperhelixError, match="both fixed and gridded"):
        expand([parse_axis("R=1,2")], {"R": 3.0})


def test_point_gait_uses_simulation_values_and_fixed_slenderness():
    g = gait_of({"species": "culicoides_melleus", "chirality": "same", "model": "sbt",
                 "R": 3.0})
    assert g.R == 3.0 and g.K != 0.16  # the other fields keep the preset's correction
    g = gait_of({"species": None, "chirality": "same", "model": "rft", "R": 1.0, "K": 0.2,
                 "r": 0.01, "N": 2.0, "eps": 1e-3})
    assert g.epsilon == pytest.approx(1e-3)


def test_sweep_rows_match_direct_swims(tmp_path):
    rows = run_sweep(small_points()[:3], ResultStore(tmp_path / "a.csv"), "serial",
                     tol=1e-2)
    for row in rows:
        gait = gait_of(row)
        res = swim(gait, model=row["model"], tol=1e-2)
        assert row["U_tilde"] == pytest.approx(res.U_tilde, rel=1e-12)
        assert row["eta"] == pytest.approx(res.eta, rel=1e-12)


def test_same_rows_serially_with_the_local_pool_and_on_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    points = small_points()
    serial = run_sweep(points, ResultStore(tmp_path / "serial.csv"), "serial")
    local = run_sweep(points, ResultStore(tmp_path / "local.csv"), "local", workers=2)
    assert same_rows(serial, local)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = run_sweep(points, ResultStore(tmp_path / "dask.csv"), cluster.scheduler_address)
    assert same_rows(serial, dask)
    # the files themselves end up identical but for the wall times
    assert same_rows(read_rows(tmp_path / "serial.csv")[0], read_rows(tmp_path / "dask.csv")[0])
    assert all(r["status"] == "ok" and r["error_estimate"] < 1e-2 for r in serial)


SWEEP = ["sweep", "--grid", "R=1:4:7", "--grid", "r=0.2,0.4", "--set", "K=0.16", "--set",
         "a=0.28", "--set", "N=3", "--tol", "1e-2"]


def test_sigkill_mid_sweep_keeps_every_finished_row_and_the_rerun_completes_it(tmp_path):
    out = tmp_path / "killed.csv"
    proc = subprocess.Popen([sys.executable, "-m", "superhelix_ros", *SWEEP, "--out", str(out),
                             "--workers", "1"], stderr=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(read_rows(out)[0]) < 4:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    before, _ = read_rows(out)
    assert 4 <= len(before) < 14
    with open(out, "a") as f:
        f.write("deadbeef,,same,sbt,1.0")  # a torn last line, as a kill mid-write leaves
    assert cli.main([*SWEEP, "--out", str(out), "--workers", "1"]) == 0
    after = {r["key"]: r for r in read_rows(out)[0]}
    assert len(after) == 14
    for row in before:
        assert after[row["key"]]["wall_time"] == row["wall_time"]  # not recomputed
    assert cli.main([*SWEEP, "--out", str(tmp_path / "whole.csv"), "--workers", "1"]) == 0
    assert same_rows(read_rows(out)[0], read_rows(tmp_path / "whole.csv")[0])


def test_invalid_gait_point_is_a_failed_row_and_the_rest_complete(tmp_path, capsys):
    out = tmp_path / "bad.csv"
    # a = 5 at R = 1 is eps = 0.040, 44 times its definiteness limit: the solution does not
    # converge in M (at R = 2, eps = 0.033, it does, to 1.4e-4)
    code = cli.main(["sweep", "--grid", "a=0.28,5", "--set", "R=1", "--set", "K=0.16",
                     "--set", "r=0.3", "--set", "N=3", "--out", str(out), "--workers", "1",
                     "--tol", "1e-2"])
    assert code == 1  # a sweep with points short of the tolerance says so in its exit status
    rows = read_rows(out)[0]
    short = [r for r in rows if r["status"] == "unconverged"]
    assert len(rows) == 2 and len(short) == 1
    assert all(r["a"] == 5.0 and "definiteness limit" in r["error"] and r["converged"] is False
               for r in short)
    out_text, err_text = capsys.readouterr()
    assert "1 not converged" in out_text and err_text.count("not converged: same sbt") == 1
    assert [c for c in COLUMNS if c not in rows[0]] == []


def test_a_grid_beyond_the_point_budget_is_refused_at_once_without_a_results_file(tmp_path,
                                                                                  capsys):
    out = tmp_path / "big.csv"
    fixed = ["--set", "K=0.16", "--set", "a=0.28", "--set", "N=3"]
    for grid in (["--grid", "R=7:9:1000000", "--set", "r=0.4"],  # one axis too long
                 ["--grid", "R=1:10:1000", "--grid", "r=0:1:1000"]):  # a product too large
        code = cli.main(["sweep", *grid, *fixed, "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "allowed" in err[0] and "100000" in err[0], err
    assert not out.exists()


def test_sweep_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    for args in (["--grid", "Q=1:2:3"], ["--model", "bem"], ["--species", "homo_sapiens"],
                 ["--species", "culicoides_melleus", "--grid", "R=1,2", "--scheduler",
                  "tcp://127.0.0.1:9"]):
        code = cli.main(["sweep", *args, "--out", str(tmp_path / "x.csv")])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and err[-1].startswith("superhelix: error: "), err


def test_grid_without_every_gait_field_is_refused_before_it_starts(tmp_path, capsys):
    out = tmp_path / "x.csv"
    code = cli.main(["sweep", "--grid", "R=1,2", "--set", "K=0.16", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "missing r, N, a" in err[0], err
    assert not out.exists()  # nothing started


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    make_figures(out, reduced=True, workers=2)
    return out


def test_figures_writes_every_figure_with_its_data(figures):
    for name in FIGURES:
        png = figures / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert (figures / f"{name}.csv").stat().st_size > 100, name


def test_opposite_chirality_uz_zero_contour_lies_between_R7_and_R9_at_r04(figures):
    import contourpy

    rows = [r for r in read_rows(figures / "rr_maps.csv")[0] if r["chirality"] == "opposite"]
    R = sorted({r["R"] for r in rows})
    rr = sorted({r["r"] for r in rows})
    index = {(row["R"], row["r"]): row["Uz_mean"] for row in rows}
    Z = np.array([[index[(a, b)] for a in R] for b in rr])
    assert index[(7.0, 0.4)] < 0 < index[(9.0, 0.4)]
    crossings = []
    for line in contourpy.contour_generator(R, rr, Z).lines(0.0):
        for (x0, y0), (x1, y1) in zip(line[:-1], line[1:], strict=True):
            if (y0 - 0.4) * (y1 - 0.4) <= 0 and y0 != y1:
                crossings.append(x0 + (0.4 - y0) * (x1 - x0) / (y1 - y0))
    assert crossings and all(7.0 < x < 9.0 for x in crossings)
    same = [r for r in read_rows(figures / "rr_maps.csv")[0] if r["chirality"] == "same"]
    assert all(r["Uz_mean"] < 0 for r in same if r["r"] > 0)


def test_figures_rerun_reuses_the_sweeps(figures):
    before = {r["key"]: r["wall_time"] for r in read_rows(figures / "rr_maps.csv")[0]}
    make_figures(figures, reduced=True, only=["rr_maps"], scheduler="serial")
    after = {r["key"]: r["wall_time"] for r in read_rows(figures / "rr_maps.csv")[0]}
    assert after == before  # every point reused, none recomputed


def test_ctrl_c_keeps_finished_rows_and_records_no_failures(tmp_path):
    out = tmp_path / "interrupted.csv"
    longer = [a if a != "R=1:4:7" else "R=1:8:29" for a in SWEEP]  # 58 points
    inherited = signal.getsignal(signal.SIGINT)  # what the child would start with
    proc = subprocess.Popen([sys.executable, "-m", "superhelix_ros", *longer, "--out", str(out),
                             "--workers", "2"], stderr=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, text=True, start_new_session=True,
                            # a terminal's Ctrl-C reaches a process whose SIGINT is default,
                            # whatever the test process (or an earlier test) set for itself
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(read_rows(out)[0]) < 3:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, (inherited, err[-500:])
    assert "interrupted" in err and "Traceback" not in err
    rows = read_rows(out)[0]
    assert 3 <= len(rows) < 58 and all(r["status"] == "ok" for r in rows)


def test_asymptotics_figure_data_rft_follows_the_small_amplitude_formula(figures):
    import math

    from superhelix_ros.model.asymptotics import small_amplitude_speed

    rows = [r for r in read_rows(figures / "asymptotics.csv")[0] if r["model"] == "rft"]
    assert len(rows) == 32
    deviation = []
    for r in rows:
        chi = 1 if r["chirality"] == "same" else -1
        c0 = -math.log(r["eps"] ** 2 * math.e)
        formula = small_amplitude_speed(r["R"], r["K"], r["r"], r["N"], chi, c0)
        deviation.append(abs(r["Ub_z"] / formula - 1))
    # within 1.5 % over most of the plane; the corner of few minor waves (small R, K ≈ 0.6,
    # opposite chirality) departs by up to 8 %
    assert np.median(deviation) < 0.015 and max(deviation) < 0.10


def test_a_rerun_with_a_tighter_tolerance_recomputes_the_rows_a_looser_one_left(tmp_path):
    points = expand([parse_axis("R=1.5,2")], {"K": 0.2, "r": 0.3, "N": 2.0, "a": 0.3},
                    chiralities=("same",))
    store_path = tmp_path / "s.csv"
    loose = run_sweep(points, ResultStore(store_path), "serial", tol=1e-2)
    tight = run_sweep(points, ResultStore(store_path), "serial", tol=1e-6)
    again = run_sweep(points, ResultStore(store_path), "serial", tol=1e-3)
    assert all(r["tolerance"] == 1e-2 for r in loose)
    assert all(r["tolerance"] == 1e-6 and r["error_estimate"] <= 1e-6 for r in tight)
    assert [r["wall_time"] for r in again] == [r["wall_time"] for r in tight]  # kept, not redone


def test_a_results_line_of_undecodable_bytes_is_skipped_not_a_traceback(tmp_path):
    points = expand([parse_axis("R=1.5,2")], {"K": 0.2, "r": 0.3, "N": 2.0, "a": 0.3},
                    models=("rft",))
    path = tmp_path / "s.csv"
    first = run_sweep(points, ResultStore(path), "serial")
    with open(path, "ab") as f:
        f.write(b"\xff\xfe,garbage\n")
    store = ResultStore(path)
    assert store.skipped == 1 and set(store.rows) == {r["key"] for r in first}


def test_repeated_rows_of_a_point_keep_the_tighter_result_whatever_their_order(tmp_path):
    points = expand([parse_axis("R=1.5")], {"K": 0.2, "r": 0.3, "N": 2.0, "a": 0.3},
                    models=("rft",))
    loose = run_sweep(points, ResultStore(tmp_path / "loose.csv"), "serial", tol=1e-2)[0]
    tight = run_sweep(points, ResultStore(tmp_path / "tight.csv"), "serial", tol=1e-6)[0]
    failed = dict(tight, status="error", error="worker failed", tolerance=1e-8)
    # files concatenated in either order: the tight certified row wins, not the last line
    for name, rows in (("a.csv", (tight, loose, failed)), ("b.csv", (failed, loose, tight))):
        path = tmp_path / name
        store = ResultStore(path)
        for row in rows:
            store.append(row)
        store.close()
        again = ResultStore(path)
        assert again.duplicates == 2
        assert again.rows[tight["key"]]["tolerance"] == 1e-6
        assert again.rows[tight["key"]]["status"] == "ok"
        assert len(read_rows(path)[0]) == 1  # the file holds the one kept row


def test_a_results_file_is_written_by_one_sweep_at_a_time(tmp_path):
    # two sweeps into one file lost each other's rows (the final rewrite in grid order)
    path = tmp_path / "rr.csv"
    points = expand([parse_axis("R=1.5")], {"K": 0.2, "r": 0.3, "N": 2.0, "a": 0.3},
                    models=("rft",))
    first = ResultStore(path)
    (row,) = run_sweep(points, first, "serial")
    with pytest.raises(SuperhelixError, match="rr.csv is being written by another sweep"):
        ResultStore(path)
    (tmp_path / "alias.csv").symlink_to(path)  # another name for the same file
    with pytest.raises(SuperhelixError, match="rr.csv is being written by another sweep"):
        ResultStore(tmp_path / "alias.csv")
    assert read_rows(path)[0][0]["key"] == row["key"]  # the refused one touched nothing
    first.close()
    assert ResultStore(path).done == {row["key"]}


def test_a_results_path_under_a_file_or_on_a_directory_is_one_line_before_any_work(
        tmp_path, capsys):
    (tmp_path / "afile").write_text("notes\n")
    for out, words in ((tmp_path / "afile" / "x.csv", "afile is a file, not a directory"),
                       (tmp_path, "is a directory: allowed a file path")):
        code = cli.main(["sweep", "--species", "culicoides_melleus", "--grid", "R=7,9",
                         "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and words in err[0], err
    assert (tmp_path / "afile").read_text() == "notes\n"


def test_a_results_row_whose_gait_input_is_not_finite_is_skipped_as_malformed(tmp_path):
    points = expand([parse_axis("R=1.5,2")], {"K": 0.2, "r": 0.3, "N": 2.0, "a": 0.3},
                    models=("rft",))
    path = tmp_path / "s.csv"
    run_sweep(points, ResultStore(path), "serial")
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[1].split(",")
    cells[header.index("R")] = "nan"
    path.write_text("\n".join([lines[0], ",".join(cells), *lines[2:]]) + "\n")
    store = ResultStore(path)
    assert store.skipped == 1 and len(store.rows) == 1
    assert all(row["R"] == 2.0 for row in store.rows.values())


def test_wall_and_pair_figures_show_the_fluid_coupling_beyond_the_error_estimates(figures):
    import csv

    def rows(name):
        with open(figures / f"{name}.csv") as f:
            return [{k: (float(v) if k not in ("species",) else v) for k, v in r.items()}
                    for r in csv.DictReader(f)]

    wall = rows("wall")
    assert {r["species"] for r in wall} == {"culicoides_melleus", "tenebrio_molitor"}
    for r in wall:  # the wall changes the height by more than the run's error estimate
        assert r["closest"] > 0 and r["error_estimate"] < 1e-3
    last = [r for r in wall if r["time_periods"] == max(x["time_periods"] for x in wall)]
    assert all(abs(r["height_L"] - r["height_without_wall_L"]) * r["body_length"]
               > 10 * r["error_estimate"] for r in last)
    pair = rows("pair")
    in_phase = [r for r in pair if r["phase_difference"] == 0.0]
    assert all(r["uncoupled_separation_over_start"] == pytest.approx(1.0, abs=1e-9)
               for r in in_phase)  # alone, two in-phase swimmers keep their gap exactly
    assert max(abs(r["separation_over_start"] - 1.0) for r in in_phase) > 1e-5


def _square_or_fail(x: int) -> int:
    if x < 0:
        raise ValueError(f"negative {x}")
    return x * x


def test_the_local_pool_returns_every_result_and_raises_a_workers_exception():
    assert sorted(pool_map(_square_or_fail, [3, 1, 2], workers=2)) == [1, 4, 9]
    with pytest.raises(ValueError, match="negative -1"):
        list(pool_map(_square_or_fail, [2, -1, 3], workers=2))


def _die(_x: int) -> None:
    os._exit(1)


def test_a_worker_that_dies_is_one_error_saying_what_to_do():
    with pytest.raises(SuperhelixError, match=r"a worker process died \(BrokenProcessPool: .*"
                       r"\); run it again$"):
        list(pool_map(_die, [1, 2], workers=2, after_crash="run it again"))


def _case_row(case, model="sbt", tol=1e-4, certificate=None) -> dict:
    return {"species": case[0], "chirality": case[1], "pid": os.getpid()}


def test_the_species_table_comes_in_its_order_from_the_pool(monkeypatch):
    monkeypatch.setattr(cli, "table_row", _case_row)  # pickled by name: workers find it
    rows = cli.table_rows("sbt", workers=2)
    expected = [(name, chi) for name in cli.species_names() for chi in ("same", "opposite")]
    assert [(r["species"], r["chirality"]) for r in rows] == expected
    assert os.getpid() not in {r["pid"] for r in rows}


def test_a_table_row_from_a_worker_is_bit_for_bit_the_one_computed_here():
    case = ("drosophila_obscura", "opposite")
    (pooled,) = pool_map(cli.table_row, [case], workers=1)
    here = cli.table_row(case)
    assert (pooled["U_tilde"], pooled["eta"], pooled["resolution"]) == (
        here["U_tilde"], here["eta"], here["resolution"])
