"""The ``superhelix`` command line: ``simulate``, ``table``, ``resistance`` (the physics core),
``sweep`` and ``figures`` (parametric studies), ``analyze`` and ``bag repair`` (bags),
``replay`` and ``record`` (over a ROS graph).

Bad input (a gait out of range, an unknown species, an unresolvable resolution, a malformed bag)
is reported as one line on stderr with exit status 2, never a traceback; warnings (a bag read
only in part) go to stderr as ``superhelix: warning: …``.
"""

from __future__ import annotations

import os

# These matrices are small for a threaded BLAS: one thread is faster and steadier (see README).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from typing import Any

from .model import (  # noqa: E402
    SPECIES,
    Gait,
    Scales,
    SuperhelixError,
    get_species,
    helix_resistance,
    preset,
    species_names,
    swim,
)
from .model.convergence import convergence_report  # noqa: E402
from .model.gait import parse_chirality  # noqa: E402
from .model.species import gait_from, wavelength_factor  # noqa: E402
from .model.swimming import SwimResult  # noqa: E402
from .progress import ProgressBar  # noqa: E402
from .simulation.config import GAIT_FIELDS  # noqa: E402

CHIRALITY_LABEL = {1: "same", -1: "opposite"}


def _gait_from_args(args: argparse.Namespace) -> tuple[Gait, str | None, float | None]:
    overrides = {k: getattr(args, k) for k in GAIT_FIELDS if getattr(args, k) is not None}
    if args.species:
        if args.chirality is None:
            raise SuperhelixError("--chirality is required with --species: use same or opposite")
        chi = parse_chirality(args.chirality)
        sp = get_species(args.species)
        return preset(sp.name, chi, **overrides), sp.name, wavelength_factor(sp, chi)
    missing = [k for k in GAIT_FIELDS if k not in overrides and k != "c"]
    if missing:
        raise SuperhelixError(
            "without --species give the whole gait: missing " + ", ".join(f"--{m}" for m in missing)
        )
    return gait_from(None, args.chirality or "same", **overrides), None, None


def result_record(result: SwimResult, species: str | None) -> dict[str, Any]:
    """JSON-ready record of a swim result (keys of ``superhelix simulate --json``)."""
    g = result.gait
    return {
        "species": species,
        "chirality": CHIRALITY_LABEL[g.chirality],
        "model": result.model,
        "gait": {k: getattr(g, k) for k in GAIT_FIELDS},
        "L": result.L,
        "eps": result.eps,
        "c0": result.c0,
        "modes": result.resolution.modes,
        "resolution": result.resolution.as_dict(),
        "U_mean": [float(x) for x in result.U_mean],
        "U_tilde": result.U_tilde,
        "Uz_mean": result.Uz_mean,
        "direction": result.direction,
        "Ub_mean": [float(x) for x in result.Ub_mean],
        "eta": result.eta,
        "wall_time": result.wall_time,
    }


def cmd_simulate(args: argparse.Namespace) -> int:
    """``superhelix simulate``: mean swimming of one gait."""
    gait, species, factor = _gait_from_args(args)
    result = swim(gait, args.model, modes=args.modes)
    record = result_record(result, species)
    if args.convergence:
        record["convergence"] = convergence_report(gait, args.model, result.resolution)
    if args.json:
        print(json.dumps(record))
        return 0
    chir = CHIRALITY_LABEL[gait.chirality]
    if species:
        print(f"species      {species} ({chir} chirality)")
        print(f"             2-D -> 3-D minor wavelength applied: f = 1 - chi*alpha*K_s = "
              f"{factor:.5f} (K = K_s/f, R = R_s f, a = a_s f)")
    else:
        print(f"gait         given directly ({chir} chirality, no wavelength correction)")
    print("gait         " + "  ".join(f"{k}={getattr(gait, k):.5g}" for k in GAIT_FIELDS))
    print(f"length       L' = {gait.param_length:.5g}   L = {result.L:.5g}   "
          f"eps = {result.eps:.4e}   c0 = {result.c0:.5g}")
    solver = result.solver
    res = result.resolution
    print(f"resolution   model {args.model}: modes M = {res.modes}, {solver.disc.panels} panels x "
          f"{res.order} = {solver.disc.size} nodes, {res.time_samples} time samples/period")
    u = result.U_mean
    print(f"<U> (lab)    ({u[0]:+.5g}, {u[1]:+.5g}, {u[2]:+.5g})")
    print(f"U~           {result.U_tilde:.5g}  (units of the minor wave speed c_m)")
    print(f"<U_z>        {result.Uz_mean:+.5g}  ({result.direction} the wave)")
    ub = result.Ub_mean
    print(f"<U_b> (body) ({ub[0]:+.5g}, {ub[1]:+.5g}, {ub[2]:+.5g})")
    print(f"eta          {result.eta * 100:.4g} %")
    if gait.has_scales:
        sc = Scales.from_wave(gait.k_m, gait.c_m)
        print(f"physical     mean speed {sc.to_si_velocity(result.U_tilde) * 1e6:.4g} um/s, "
              f"time unit {sc.time * 1e3:.4g} ms, length unit {sc.length * 1e6:.4g} um")
    if args.convergence:
        est = record["convergence"]["estimate"]
        print(f"convergence  largest relative change of U~, eta on refinement: {est:.2e}")
    print(f"wall time    {result.wall_time:.3f} s")
    return 0


def table_rows(model: str, progress: ProgressBar | None = None) -> list[dict[str, Any]]:
    """All species × both chiralities, with published/converged values where model.md has them."""
    rows = []
    names = species_names()
    for i, name in enumerate(names):
        sp = SPECIES[name]
        for j, chi in enumerate((1, -1)):
            case = 2 * i + j
            gait = preset(name, chi)
            counter = {"n": 0}

            def tick(case=case, label=f"{name} {CHIRALITY_LABEL[chi]}", counter=counter):
                counter["n"] += 1
                if progress is not None:
                    progress.update(case + counter["n"] / 4.0 * 0.999, label)

            result = swim(gait, model, progress=tick)
            rec = result_record(result, name)
            sign = "+" if chi == 1 else "-"
            for source in ("published", "converged"):
                ref = getattr(sp, source) or {}
                if f"U{sign}" in ref:
                    rec[source] = {"U_tilde": ref[f"U{sign}"], "eta": ref[f"eta{sign}"]}
                    rec[source]["dU"] = result.U_tilde / ref[f"U{sign}"] - 1
                    rec[source]["deta"] = result.eta / ref[f"eta{sign}"] - 1
            rows.append(rec)
            if progress is not None:
                progress.update(case + 1, f"{name} {CHIRALITY_LABEL[chi]}")
    return rows


def cmd_table(args: argparse.Namespace) -> int:
    """``superhelix table``: the species table."""
    start = time.perf_counter()
    bar = ProgressBar(2 * len(SPECIES))
    rows = table_rows(args.model, bar)
    bar.close()
    total = time.perf_counter() - start
    if args.json:
        print(json.dumps({"model": args.model, "rows": rows, "wall_time": total}))
        return 0
    print(f"model {args.model}; U in units of c_m; published/converged values from model.md §6")
    head = (f"{'species':20s} {'chir':8s} {'modes':>5s} {'U~':>8s} {'<U_z>':>9s} {'eta %':>7s}"
            f" {'V meas':>6s} {'U~ pub':>7s} {'dU':>7s} {'eta pub':>7s} {'deta':>7s}"
            f" {'U~ conv':>7s} {'dU':>8s}")
    print(head)
    print("-" * len(head))
    for row in rows:
        sp = SPECIES[row["species"]]
        pub, conv = row.get("published"), row.get("converged")
        line = (f"{row['species']:20s} {row['chirality']:8s} {row['modes']:5d} "
                f"{row['U_tilde']:8.4f} {row['Uz_mean']:+9.4f} {row['eta'] * 100:7.3f} "
                f"{sp.V if sp.V is not None else float('nan'):6.2f}")
        if pub:
            line += (f" {pub['U_tilde']:7.3f} {pub['dU'] * 100:+6.1f}% {pub['eta'] * 100:7.2f}"
                     f" {pub['deta'] * 100:+6.1f}%")
        if conv:
            line += f" {conv['U_tilde']:7.4f} {conv['dU'] * 100:+7.3f}%"
        print(line.replace("nan", "  - "))
    print(f"wall time {total:.1f} s")
    return 0


def cmd_resistance(args: argparse.Namespace) -> int:
    """``superhelix resistance``: 6×6 resistance matrix of a rigid helix."""
    start = time.perf_counter()
    R, res = helix_resistance(args.turns, args.pitch_angle, args.eps, args.model, args.modes)
    wall = time.perf_counter() - start
    if args.json:
        print(json.dumps({"R": R.tolist(), "turns": args.turns, "pitch_angle": args.pitch_angle,
                          "eps": args.eps, "model": args.model, "modes": res.modes,
                          "wall_time": wall}))
        return 0
    print(f"rigid helix: {args.turns:g} turns, pitch angle {args.pitch_angle:g} deg, "
          f"eps = {args.eps:g}, model {args.model}, modes {res.modes}")
    print("R (rows: Fx Fy Fz Tx Ty Tz on the fluid; columns: Ux Uy Uz Wx Wy Wz), mu = 1")
    for row in R:
        print("  " + " ".join(f"{x:+11.5f}" for x in row))
    print(f"wall time {wall:.3f} s")
    return 0


def _vector(v: list[float] | None, scale: float, unit: str) -> str:
    if v is None:
        return "-"
    return "(" + ", ".join(f"{x * scale:+.4g}" for x in v) + f") {unit}"


def cmd_analyze(args: argparse.Namespace) -> int:
    """``superhelix analyze``: what a bag holds and the run's mean velocities."""
    from .bag.analysis import load, plot, summarize

    data = load(args.bag, args.pose_topic, args.twist_topic, clouds="last" if args.plot else
                "none")
    out = summarize(data)
    if args.plot:
        out["plot"] = str(plot(data, args.plot))
    for warning in data.warnings:
        print(f"superhelix: warning: {warning}", file=sys.stderr)
    if args.json:
        print(json.dumps(out))
        return 0
    run = out["run"] or {}
    si = run.get("dimensionless") is not True
    scale, unit = (1e6, "um/s") if si else (1.0, "")
    print(f"bag          {out['bag']}")
    span = out["sim_time_span_s"]
    print(f"duration     {out['duration_s']:.3f} s recorded"
          + (f", {span:.3f} s of simulation time" if span is not None else ""))
    print("messages     " + ", ".join(f"{t} {n}" for t, n in sorted(out["counts"].items())))
    if run:
        gait = run.get("gait", {})
        print(f"gait         {run.get('species')} {run.get('chirality')} {run.get('model')}: "
              + "  ".join(f"{k}={gait[k]:.5g}" for k in GAIT_FIELDS if k in gait))
        if run.get("mean_velocity") is not None:
            print(f"core <U>     {_vector(run['mean_velocity'], scale, unit)}")
    print(f"<U> lab      {_vector(out['mean_lab_velocity'], scale, unit)}"
          + (f"  speed {out['mean_speed'] * scale:.4g} {unit}" if out["mean_speed"] else "")
          + (f"  (poses on {out['pose_topic']})" if out["pose_topic"] else ""))
    print(f"<U> body     {_vector(out['mean_body_velocity'], scale, unit)}"
          + (f"  (twists on {out['twist_topic']})" if out["twist_topic"] else ""))
    print(f"<W> body     {_vector(out['mean_body_angular_velocity'], 1.0, 'rad/s')}")
    if args.plot:
        print(f"plot         {out['plot']}")
    return 0


def cmd_repair(args: argparse.Namespace) -> int:
    """``superhelix bag repair``: rewrite a truncated bag with a summary and footer."""
    from .bag.reader import repair

    target, bag = repair(args.bag, args.output)
    for warning in bag.warnings:
        print(f"superhelix: warning: {warning}", file=sys.stderr)
    state = "was complete" if bag.complete else "was truncated"
    print(f"repaired {args.bag} -> {target}: {sum(bag.counts.values())} messages ({state})")
    return 0


def _fixed_values(items: list[str]) -> dict[str, float]:
    from .studies.grid import parse_axis

    fixed = {}
    for item in items:
        name, values = parse_axis(item)
        if len(values) != 1:
            raise SuperhelixError(f"--set {item!r} must give one value")
        fixed[name] = values[0]
    return fixed


def _chiralities(text: str) -> tuple[str, ...]:
    if text == "both":
        return ("same", "opposite")
    return tuple(CHIRALITY_LABEL[parse_chirality(c)] for c in text.split(","))


def _models(text: str) -> tuple[str, ...]:
    models = tuple(m.strip() for m in text.split(","))
    bad = [m for m in models if m not in ("sbt", "rft")]
    if bad:
        raise SuperhelixError(f"--model {text!r}: {', '.join(bad)} not known: allowed sbt, rft")
    return models


def _scheduler(args: argparse.Namespace) -> str:
    return args.scheduler or ("serial" if args.workers == 1 else "local")


def cmd_sweep(args: argparse.Namespace) -> int:
    """``superhelix sweep``: a resumable grid of gaits into a CSV file."""
    from .studies import ResultStore, expand, parse_axis, run_sweep

    if args.species:
        get_species(args.species)
    axes = [parse_axis(g) for g in args.grid]
    points = expand(axes, _fixed_values(args.set), args.species, _chiralities(args.chirality),
                    _models(args.model))
    store = ResultStore(args.out)
    if store.skipped:
        print(f"superhelix: warning: skipped {store.skipped} torn or malformed lines of "
              f"{args.out}", file=sys.stderr)
    if args.retry_failed:
        store.forget_failed()
    bar = ProgressBar(len(points))
    try:
        rows = run_sweep(points, store, _scheduler(args), args.workers, not args.no_convergence,
                         lambda done, total: bar.update(done, f"{done}/{total} points"))
    except KeyboardInterrupt:
        bar.close()
        print(f"superhelix: interrupted: {len(store.done)} of {len(points)} points are in "
              f"{args.out}; run the same command again to finish", file=sys.stderr)
        return 130
    bar.close()
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"{len(rows)} points in {args.out} ({len(failed)} failed)")
    for row in failed[:5]:
        print(f"  failed: {row['chirality']} {row['model']} "
              + " ".join(f"{k}={row[k]:g}" for k in GAIT_FIELDS if row.get(k) is not None)
              + f": {row['error']}")
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    """``superhelix figures``: the paper's figures and their data."""
    from .studies.figures import make_figures

    bar = {"name": None, "bar": None}

    def progress(name: str, done: int, total: int) -> None:
        if bar["name"] != name:
            if bar["bar"] is not None:
                bar["bar"].close()
            bar["name"], bar["bar"] = name, ProgressBar(total)
        bar["bar"].update(done, f"{name} {done}/{total}")

    try:
        paths = make_figures(args.out, args.reduced, args.only, _scheduler(args), args.workers,
                             progress)
    finally:
        if bar["bar"] is not None:
            bar["bar"].close()
    for path in paths:
        print(f"wrote {path} (data {path.with_suffix('.csv')})")
    return 0


def _delegate(args: argparse.Namespace) -> int:
    """``replay`` and ``record`` run the ROS executables' own entry points."""
    if args.command == "replay":
        from .player import main as player_main

        return player_main(["superhelix replay", *args.rest], prog="superhelix replay")
    from .recorder import main as recorder_main

    return recorder_main(["superhelix record", *args.rest])


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``superhelix``."""
    parser = argparse.ArgumentParser(prog="superhelix", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="mean swimming of one gait")
    sim.add_argument("--species", help=f"preset: one of {', '.join(species_names())}")
    sim.add_argument("--chirality", help="same or opposite (minor vs major helix)")
    for name in GAIT_FIELDS:
        sim.add_argument(f"--{name}", type=float, help=f"simulation value of {name} (overrides)")
    sim.add_argument("--modes", type=int, help="Legendre modes (default: from the gait)")
    sim.add_argument("--convergence", action="store_true", help="add a convergence report")
    for p in (sim, sub.add_parser("table", help="all species, both chiralities")):
        p.add_argument("--model", choices=("sbt", "rft"), default="sbt")
        p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    res = sub.add_parser("resistance", help="6x6 resistance matrix of a rigid helix")
    res.add_argument("--turns", type=float, required=True)
    res.add_argument("--pitch-angle", type=float, required=True, help="degrees")
    res.add_argument("--eps", type=float, required=True, help="a_max / L")
    res.add_argument("--modes", type=int)
    res.add_argument("--model", choices=("sbt", "rft"), default="sbt")
    res.add_argument("--json", action="store_true")
    ana = sub.add_parser("analyze", help="durations, counts and mean velocities of a bag")
    ana.add_argument("bag", help="MCAP file or rosbag2 bag directory")
    ana.add_argument("--plot", metavar="PNG", help="write trajectory/velocity/flagellum figure")
    ana.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ana.add_argument("--pose-topic", help="PoseStamped or Odometry topic (default: the first)")
    ana.add_argument("--twist-topic", help="TwistStamped or Odometry topic (default: the first)")
    ana.set_defaults(func=cmd_analyze)
    bag = sub.add_parser("bag", help="bag maintenance").add_subparsers(dest="bag_command",
                                                                         required=True)
    rep = bag.add_parser("repair", help="rewrite a truncated MCAP with a summary and footer")
    rep.add_argument("bag")
    rep.add_argument("-o", "--output", help="write here instead of replacing the file")
    rep.set_defaults(func=cmd_repair)
    swp = sub.add_parser("sweep", help="resumable grid of gaits into a CSV file")
    swp.add_argument("--grid", action="append", default=[], metavar="NAME=START:STOP:COUNT",
                     help="a gridded parameter (R K r c N a eps), or NAME=V1,V2,...")
    swp.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                     help="a fixed parameter")
    swp.add_argument("--species", help="preset for the fields not gridded or set")
    swp.add_argument("--chirality", default="same", help="same, opposite or both")
    swp.add_argument("--model", default="sbt", help="sbt, rft or sbt,rft")
    swp.add_argument("--out", default="sweep.csv", help="results file (resumable)")
    swp.add_argument("--no-convergence", action="store_true",
                     help="skip the coarser solve that estimates the error of each row")
    swp.add_argument("--retry-failed", action="store_true", help="recompute failed rows")
    fig = sub.add_parser("figures", help="the paper's figures (PNG) and their data (CSV)")
    fig.add_argument("--out", default="figures", help="directory")
    fig.add_argument("--reduced", action="store_true", help="coarse grids (a quick check)")
    fig.add_argument("--only", nargs="+", metavar="NAME", help="some figures only")
    for p in (swp, fig):
        p.add_argument("--workers", type=int, help="local processes (default: all cores; 1: "
                                                    "serial)")
        p.add_argument("--scheduler", help="serial, local, or a Dask scheduler tcp://host:port")
    swp.set_defaults(func=cmd_sweep)
    fig.set_defaults(func=cmd_figures)
    for name, text in (("replay", "republish a bag on its topics (see bag_player --help)"),
                       ("record", "record topics of the graph (see bag_recorder --help)")):
        p = sub.add_parser(name, help=text, add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER)
        p.set_defaults(func=_delegate)
    sim.set_defaults(func=cmd_simulate)
    sub.choices["table"].set_defaults(func=cmd_table)
    res.set_defaults(func=cmd_resistance)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 on bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except SuperhelixError as exc:
        print(f"superhelix: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("superhelix: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
