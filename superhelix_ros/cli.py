"""The ``superhelix`` command line.

Commands: simulate, table, resistance (the physics core); sweep, figures (parametric studies);
analyze, bag repair (bags); replay, record (over a ROS graph). Bad input (a gait out of range,
an unknown species, an unresolvable resolution, a malformed bag) is one line on stderr with
exit status 2, never a traceback; warnings go to stderr as ``superhelix: warning: ...``. A
result that is printed but not converged (simulate, sweep) or not physical (resistance) exits
with status 1.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Sequence
from functools import partial
from typing import Any

import numpy as np

from .arguments import OneLineParser, path_text
from .model import (
    GAIT_FIELDS,
    SPECIES,
    Chirality,
    Gait,
    RunRecord,
    Scales,
    SuperhelixError,
    definiteness_limit,
    gait_from,
    get_species,
    helix_resistance,
    preset,
    species_names,
    swim,
)
from .model.accuracy import TOLERANCE, check_tolerance
from .model.certify import CERTIFICATES, DEFAULT_CERTIFICATE
from .model.head import MAX_HEAD_ASPECT, MAX_HEAD_RADIUS, Head
from .model.loaded_motion import (
    MAX_PERIODS,
    MIN_PERIODS,
    LoadedMotion,
    check_periods,
    loaded_motion,
)
from .model.loads import LOAD_FRAMES, MAX_FIELD_RATE, Load
from .model.record import strict_json
from .model.resistance import gait_resistance, head_error
from .model.species import wavelength_factor
from .progress import ProgressBar
from .ros.launch import DELEGATED, delegate

#: What ``superhelix --help`` says first.
DESCRIPTION = ("Superhelical flagellum swimmer: slender body theory (SBT) and resistive force "
               "theory (RFT), parametric studies, and MCAP bags of the ROS 2 node. Bad input: "
               "one line on stderr, exit 2. Model: docs/model.md.")
#: Most local worker processes of sweep and figures (each holds a solver's matrices).
MAX_WORKERS = 64
#: Address schemes of a Dask scheduler.
DASK_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")
#: The chirality used when none is given: the node's default, the paper's faster Culicoides.
DEFAULT_CHIRALITY = "opposite"


def _gait_from_args(args: argparse.Namespace) -> tuple[Gait, str | None, float | None]:
    overrides = {k: getattr(args, k) for k in GAIT_FIELDS if getattr(args, k) is not None}
    chi = Chirality.parse(args.chirality or DEFAULT_CHIRALITY)
    head = None
    if args.head_radius is not None:
        aspect = 1.0 if args.head_aspect is None else args.head_aspect
        head = Head(args.head_radius, aspect, args.head_gap)
    elif args.head_aspect is not None or args.head_gap is not None:
        given = [o for o, v in (("--head-aspect", args.head_aspect), ("--head-gap", args.head_gap))
                 if v is not None]
        raise SuperhelixError(f"{' and '.join(given)} need{'s' if len(given) == 1 else ''} "
                              "--head-radius")
    if args.species is not None:
        sp = get_species(args.species)
        gait = preset(sp.name, chi, **overrides)
        return gait.replace(head=head), sp.name, wavelength_factor(sp, chi)
    missing = Gait.missing_fields(overrides)
    if missing:
        raise SuperhelixError(
            "without --species give the whole gait: missing " + ", ".join(f"--{m}" for m in missing)
        )
    return gait_from(None, chi, **overrides).replace(head=head), None, None


def _add_gait_arguments(p: argparse.ArgumentParser) -> None:
    """The gait options shared by simulate and resistance."""
    p.add_argument("--species", help=f"preset: one of {', '.join(species_names())}")
    p.add_argument("--chirality",
                   help="same or opposite: minor vs major helix (default: opposite, as the "
                        "node)")
    for name in GAIT_FIELDS:
        p.add_argument(f"--{name}", type=float, metavar="VALUE",
                       help=f"simulation value of {name} (overrides the preset)")
    p.add_argument("--head-radius", type=float, metavar="B",
                   help="a rigid head of equatorial radius B behind the filament (dimensionless "
                        f"like every length, 0 < B <= {MAX_HEAD_RADIUS:g}; default: headless)")
    p.add_argument("--head-aspect", type=float, metavar="A",
                   help="prolate head: polar/equatorial semi-axis, 1 <= A <= "
                        f"{MAX_HEAD_ASPECT:g} (default 1, a sphere)")
    p.add_argument("--head-gap", type=float, metavar="G",
                   help="head to filament's lowest point, a < G <= 1000 (default 2a)")


def _load_from_args(args: argparse.Namespace, gait: Gait) -> Load | None:
    """The load of ``simulate``'s options (None: free swimming); an option that would do
    nothing is refused."""
    wrench = args.force is not None or args.torque is not None
    if (args.load_frame is not None or args.load_at is not None) and not wrench:
        raise SuperhelixError("--load-frame and --load-at need --force or --torque")
    if (args.field is None) != (args.moment is None):
        raise SuperhelixError("a magnetic torque needs both --field and --moment")
    if args.field_frequency is not None and args.field is None:
        raise SuperhelixError("--field-frequency needs --field and --moment")
    if not wrench and args.field is None:
        return None
    if args.load_at == "head" and gait.head is None:
        raise SuperhelixError("--load-at head needs a head (--head-radius)")

    def vector(option: str, text: str | None) -> np.ndarray:
        return np.zeros(3) if text is None else parse_vector(option, text)

    return Load(force=vector("--force", args.force), torque=vector("--torque", args.torque),
                frame=args.load_frame or "lab", at_head=args.load_at == "head",
                moment=vector("--moment", args.moment), field=vector("--field", args.field),
                field_rate=args.field_frequency or 0.0)


#: The load options (their argparse names).
LOAD_OPTIONS = ("force", "torque", "load_frame", "load_at", "field", "moment",
                "field_frequency")


def _add_load_arguments(p: argparse.ArgumentParser, note: str) -> argparse._ArgumentGroup:
    """The load options shared by simulate and interact (their group, for more)."""
    loads = p.add_argument_group(
        "loads", "dimensionless like the core (mu = 1): force in units of mu c_m/k_m, torque "
        f"of mu c_m/k_m^2; {note}")
    loads.add_argument("--force", metavar="FX,FY,FZ", help="external force on the swimmer")
    loads.add_argument("--torque", metavar="TX,TY,TZ", help="external torque on the swimmer")
    loads.add_argument("--load-frame", choices=LOAD_FRAMES,
                       help="frame of --force and --torque (default lab)")
    loads.add_argument("--load-at", choices=("origin", "head"),
                       help="where the force acts (default the body origin)")
    loads.add_argument("--field", metavar="BX,BY,BZ", help="uniform magnetic field (lab)")
    loads.add_argument("--moment", metavar="MX,MY,MZ", help="magnetic moment (body frame); "
                       "the torque is m x B")
    loads.add_argument("--field-frequency", type=float, metavar="W",
                       help="the field rotates about lab z at angular frequency W, rad per time "
                            f"unit, |W| <= {MAX_FIELD_RATE:g} (default 0)")
    return loads


def parse_vector(option: str, text: str) -> np.ndarray:
    """``X,Y,Z`` → three finite numbers (SuperhelixError naming the option otherwise)."""
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise SuperhelixError(f"{option} {text!r} is not three numbers: allowed X,Y,Z") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise SuperhelixError(f"{option} {text!r} is not three finite numbers: allowed X,Y,Z")
    return v


def cmd_simulate(args: argparse.Namespace) -> int:
    """``superhelix simulate``: mean swimming of one gait, certified to ``--tol``."""
    gait, species, factor = _gait_from_args(args)
    load = _load_from_args(args, gait)
    if load is None and args.periods is not None:
        raise SuperhelixError("--periods needs a load (--force, --torque or --field and "
                              "--moment): free swimming is periodic, its mean is exact")
    if load is not None:  # refuse a bad --periods before the solve
        args.periods = check_periods(10.0 if args.periods is None else args.periods)
    result = swim(gait, model=args.model, modes=args.modes, panels=args.panels,
                  time_samples=args.time_samples, tol=args.tol, certificate=args.certificate)
    record = RunRecord.from_result(result, species=species)
    acc = result.accuracy
    motion = None if load is None else loaded_motion(result, load, args.periods)
    # a loaded motion that misses the tolerance is unconverged, exactly like a free swim
    loaded_ok = motion is None or motion.error <= acc.tolerance
    status = 0 if acc.converged and loaded_ok else 1
    if args.json:
        out = record.as_json()
        if args.convergence:
            out["levels"] = strict_json(list(acc.history))
        if motion is not None:
            out["loaded"] = _loaded_json(motion) | {"converged": loaded_ok}
            out["converged"] = bool(out["converged"] and loaded_ok)
        print(json.dumps(out, allow_nan=False))
        _warn_loaded(motion, acc.tolerance)
        if not acc.converged:
            print(f"superhelix: warning: not converged to {acc.tolerance:g}: {acc.summary()}",
                  file=sys.stderr)
        return status
    chir = gait.chirality.label
    if species:
        print(f"species      {species} ({chir} chirality)")
        print(f"             2-D -> 3-D minor wavelength applied: f = 1 - chi*alpha*K_s = "
              f"{factor:.5f} (K = K_s/f, R = R_s f, a = a_s f)")
    else:
        print(f"gait         given directly ({chir} chirality, no wavelength correction)")
    print("gait         " + "  ".join(f"{k}={getattr(gait, k):.5g}" for k in GAIT_FIELDS))
    if gait.head is not None:
        centre = result.solver.head_centre
        print(f"head         radius {gait.head.radius:.5g}, aspect {gait.head.aspect:.5g}, gap "
              f"{gait.head.gap_for(gait.a):.5g}: centre z = {centre[2]:.5g} (spins at Kc = "
              f"{gait.K * gait.c:.5g} in the c = 0 frame; docs/model.md §8)")
    print(f"length       L' = {gait.param_length:.5g}   L = {result.L:.5g}   "
          f"eps = {result.eps:.4e}   c0 = {result.c0:.5g}")
    res = record.resolution
    print(f"resolution   model {args.model}: modes M = {res['modes']}, {res['panels']} panels "
          f"({res['graded_panels']} after end grading) x {res['order']} = {res['nodes']} nodes, "
          f"{res['time_samples']} time samples/period")
    u = result.U_mean
    print(f"<U> (lab)    ({u[0]:+.5g}, {u[1]:+.5g}, {u[2]:+.5g})")
    print(f"U~           {result.U_tilde:.5g}  (units of the minor wave speed c_m)")
    print(f"<U_z>        {result.Uz_mean:+.5g}  ({result.direction} the wave)")
    ub = result.Ub_mean
    print(f"<U_b> (body) ({ub[0]:+.5g}, {ub[1]:+.5g}, {ub[2]:+.5g})")
    if result.power_mean > 0:
        print(f"eta          {result.eta * 100:.4g} %")
    else:  # eta is 0 by definition there (docs/model.md §4), in JSON and sweep rows too
        print(f"eta          0 %: the mean power <P> = {result.power_mean:.4g} is not positive, "
              "so there is no efficiency (the discretised operator is not dissipative)")
    if motion is not None:
        m = motion.U_mean
        x = motion.end.x
        print(f"loaded       {motion.periods:g} periods under the load: mean lab velocity "
              f"({m[0]:+.5g}, {m[1]:+.5g}, {m[2]:+.5g}), |U| {motion.U_tilde:.5g}")
        print(f"             end position ({x[0]:+.5g}, {x[1]:+.5g}, {x[2]:+.5g}), orientation "
              f"(w x y z) ({', '.join(f'{q:+.5f}' for q in motion.end.q)})")
        print(f"             error estimate {motion.error:.1e} (end position: steps halved "
              f"{motion.integration_error:.1e}, {motion.time_samples // 2} instead of "
              f"{motion.time_samples} time samples {motion.sampling_error:.1e}): "
              f"{'converged' if loaded_ok else 'NOT CONVERGED'} to {acc.tolerance:g}")
        _warn_loaded(motion, acc.tolerance)
    if gait.has_scales:
        sc = Scales.from_wave(gait.k_m, gait.c_m)
        print(f"physical     mean speed {sc.to_si_velocity(result.U_tilde) * 1e6:.4g} um/s, "
              f"time unit {sc.time * 1e3:.4g} ms, length unit {sc.length * 1e6:.4g} um")
    print(f"accuracy     {acc.summary()}")
    print(f"             (relative, the larger of U~ and eta; {acc.certificate} certificate, "
          f"{acc.levels} resolution{'s' if acc.levels > 1 else ''} tried; docs/model.md §3.7)")
    if acc.handed_over:
        print(f"             (levels certificate because {acc.handed_over})")
    if args.convergence:
        for level in acc.history:
            r = level["resolution"]
            parts = "  ".join(f"{k} {level[k]:.1e}" if level[k] is not None else f"{k} -"
                              for k in ("modes", "panels", "time"))
            print(f"  level      M {r['modes']:4d}  panels {r['panels']:4d}  time samples "
                  f"{r['time_samples']:3d}:  {parts}  (rcond {level['rcond']:.1e})")
    print(f"wall time    {result.wall_time:.3f} s")
    if not acc.converged:  # the reason is on the accuracy line above
        print(f"superhelix: warning: not converged to {acc.tolerance:g} (error estimate "
              f"{acc.estimate:.1e}; the reason is on the accuracy line)", file=sys.stderr)
    return status


def table_row(case: tuple[str, str], model: str = "sbt", tol: float = TOLERANCE,
              certificate: str | None = None) -> dict[str, Any]:
    """One row of the species table: the preset ``case = (species, chirality)`` certified to
    ``tol``, with the published and converged reference values where they exist
    (docs/model.md §6)."""
    name, chi_name = case
    sp = SPECIES[name]
    chi = Chirality.parse(chi_name)
    result = swim(preset(name, chi), model=model, tol=tol, certificate=certificate)
    rec = RunRecord.from_result(result, species=name).as_json()
    sign = chi.sign
    for source, key in (("published", "published"), ("converged", "reference")):
        ref = getattr(sp, source) or {}
        if f"U{sign}" in ref:
            rec[key] = {"U_tilde": ref[f"U{sign}"], "eta": ref[f"eta{sign}"]}
            rec[key]["dU"] = result.U_tilde / ref[f"U{sign}"] - 1
            rec[key]["deta"] = result.eta / ref[f"eta{sign}"] - 1
    return rec


def table_rows(model: str, progress: ProgressBar | None = None, tol: float = TOLERANCE,
               workers: int | None = None, certificate: str | None = None
               ) -> list[dict[str, Any]]:
    """All species × both chiralities (:func:`table_row`), in the table's order, computed on
    a local process pool (``workers`` or every core; longest first, so that no worker idles
    at the end; one process: in this one, where the assembly uses the cores)."""
    from .studies.evaluate import estimated_cost
    from .studies.runner import pool_map

    cases = [(name, chi.label) for name in species_names() for chi in Chirality]
    work = partial(table_row, model=model, tol=tol, certificate=certificate)
    if (workers or os.cpu_count() or 1) <= 1:
        rows = []
        for k, case in enumerate(cases):
            rows.append(work(case))
            if progress is not None:
                progress.update(k + 1, " ".join(case))
        return rows
    order = sorted(cases, key=lambda c: estimated_cost(
        {"species": c[0], "chirality": c[1], "model": model}), reverse=True)
    done: dict[tuple[str, str], dict[str, Any]] = {}
    for row in pool_map(work, order, workers):
        done[(row["species"], row["chirality"])] = row
        if progress is not None:
            progress.update(len(done), f"{row['species']} {row['chirality']}")
    return [done[case] for case in cases]


def cmd_interact(args: argparse.Namespace) -> int:
    """``superhelix interact``: several swimmers (and a wall) coupled through the fluid."""
    from .layouts import load_layout, side_by_side
    from .model.interaction import (
        CoupledMotion,
        certify_gaits,
        check_position_tol,
        run_to_tolerance,
        travelled,
    )

    check_tolerance(args.tol)
    CoupledMotion.check_settings(args.steps_per_period, args.periods)  # before any solve
    check_position_tol(args.position_tol, "--position-tol")
    if args.config is not None:
        given = [f"--{k.replace('_', '-')}" for k in ("species", "chirality", "count",
                                                       "spacing", "wall_distance", *GAIT_FIELDS,
                                                       "head_radius", "head_aspect", "head_gap",
                                                       *LOAD_OPTIONS)
                 if getattr(args, k) is not None]
        if given:
            raise SuperhelixError(f"--config gives the whole layout: {', '.join(given)} would "
                                  "do nothing (put them in the file)")
        starts, wall = load_layout(args.config)
    else:
        gait, _, _ = _gait_from_args(args)
        load = _load_from_args(args, gait)
        count = args.count if args.count is not None else 1 if args.spacing is None else 2
        starts, wall = side_by_side(gait, count, args.spacing, args.wall_distance, load=load)
    results = certify_gaits(starts, args.tol)  # each distinct gait at its certified resolution
    solvers = {gait: r.solver for gait, r in results.items()}
    accuracy = [r.accuracy for r in results.values()]
    bar = None if args.json or not sys.stderr.isatty() else ProgressBar(1.0)
    run, steps_met = run_to_tolerance(
        starts, wall, args.periods, args.position_tol, args.steps_per_period, args.coupling,
        solvers, progress=None if bar is None else
        (lambda done, total: bar.update(done / total, f"step {done}/{total}")))
    if bar is not None:
        bar.close()
    single = max(a.estimate for a in accuracy)
    converged = all(a.converged for a in accuracy)
    lengths = [solvers[s.gait].length0 for s in starts]
    length = lengths[0]
    closest = run.closest if np.isfinite(run.closest) else None  # alone, nothing is near
    span = float(run.times[-1])
    travel = travelled(run)
    resolution = single * travel  # each swimmer's own resolution, over its travel
    error = run.error + run.far_error + resolution
    met = None if args.position_tol is None else bool(error <= args.position_tol * travel)
    status = 0 if converged and met is not False else 1  # as an unconverged simulate
    swimmers = [{"U_mean": u.tolist(), "start": p[0].tolist(), "end": p[-1].tolist(),
                 "end_orientation": q[-1].tolist()}
                for u, p, q in zip(run.mean_velocity, run.positions, run.quaternions,
                                   strict=True)]
    if args.json:
        print(json.dumps({
            "swimmers": swimmers,
            "wall": None if wall is None else {"point": wall.point.tolist(),
                                               "normal": wall.normal.tolist()},
            "periods": span / (2 * np.pi), "steps_per_period": run.steps_per_period,
            "coupling": args.coupling, "error": error, "closest": closest,
            "body_length": length, "body_lengths": lengths, "solves": run.solves,
            "wall_time": run.seconds,
            "accuracy": {"single_swimmer": single, "converged": converged,
                         "end_position": error, "steps": run.error,
                         "far_field": run.far_error, "resolution": resolution,
                         "position_tol": args.position_tol,
                         "position_converged": met}}, allow_nan=False))
        return status
    where = "no wall"
    if wall is not None:
        where = (f"wall through ({', '.join(f'{v:.5g}' for v in wall.point)}) normal "
                 f"({', '.join(f'{v:.3g}' for v in wall.normal)})")
    sizes = (f"body length L = {length:.5g}" if len(set(lengths)) == 1 else
             "body lengths " + ", ".join(f"{v:.5g}" for v in lengths))
    print(f"swimmers     {len(starts)}, {where}; {sizes} (model lengths)")
    print(f"run          {span / (2 * np.pi):g} periods, {run.steps_per_period} steps per "
          f"period, coupling at every {args.coupling}")
    for k, sw in enumerate(swimmers):
        u, x0, x1 = sw["U_mean"], sw["start"], sw["end"]
        print(f"swimmer {k:<4d} <U> ({u[0]:+.5g}, {u[1]:+.5g}, {u[2]:+.5g})  from "
              f"({x0[0]:.5g}, {x0[1]:.5g}, {x0[2]:.5g}) to ({x1[0]:.5g}, {x1[1]:.5g}, "
              f"{x1[2]:.5g})")
    if closest is not None:
        print(f"closest      {closest:.4g} (smallest gap met, to the wall or between two "
              "swimmers; for swimmers far apart a lower bound)")
    print(f"accuracy     end positions to {error:.1e} (steps halved {run.error:.1e}, far-field "
          f"rule {run.far_error:.1e}, each swimmer's resolution {resolution:.1e}: alone to "
          f"{single:.1e} relative, {'converged' if converged else 'NOT converged'} to "
          f"{args.tol:g})")
    if args.position_tol is not None:
        why = ""
        if not met:
            why = (" (the steps are within it: the rest is the far-field rule and each "
                   "swimmer's resolution; a smaller --tol lowers the latter)" if steps_met else
                   " (the steps per period, or the run's length in steps, are at their limit)")
        print(f"control      {'met' if met else 'NOT met'}: end positions within "
              f"{args.position_tol:g} of the largest distance travelled at "
              f"{run.steps_per_period} steps per period{why}")
    print(f"cost         {run.solves} coupled solves in {run.seconds:.3f} s")
    if met is False:
        print(f"superhelix: warning: the end positions are not within --position-tol "
              f"{args.position_tol:g} of the distance travelled: {error:.1e} at "
              f"{run.steps_per_period} steps per period", file=sys.stderr)
    for acc in accuracy:
        if not acc.converged:
            print(f"superhelix: warning: a swimmer alone is not converged to {acc.tolerance:g}: "
                  f"{acc.summary()}", file=sys.stderr)
    return status


def cmd_table(args: argparse.Namespace) -> int:
    """``superhelix table``: the species table."""
    start = time.perf_counter()
    bar = ProgressBar(2 * len(SPECIES))
    rows = table_rows(args.model, bar, args.tol, certificate=args.certificate)
    bar.close()
    total = time.perf_counter() - start
    if args.json:
        print(json.dumps({"model": args.model, "rows": rows, "wall_time": total}))
        return 0
    print(f"model {args.model}; U in units of c_m; 'pub': the paper's values (2 digits), 'conv':"
          " the converged reference (docs/model.md §6)")
    head = (f"{'species':20s} {'chir':8s} {'modes':>5s} {'U~':>8s} {'<U_z>':>9s} {'eta %':>7s}"
            f" {'V meas':>6s} {'U~ pub':>7s} {'dU pub':>7s} {'eta pub':>7s} {'deta':>7s}"
            f" {'U~ conv':>7s} {'dU conv':>8s} {'error':>7s}")
    print(head)
    print("-" * len(head))
    for row in rows:
        sp = SPECIES[row["species"]]
        pub, conv = row.get("published"), row.get("reference")
        line = (f"{row['species']:20s} {row['chirality']:8s} {row['resolution']['modes']:5d} "
                f"{row['U_tilde']:8.4f} {row['Uz_mean']:+9.4f} {row['eta'] * 100:7.3f} "
                f"{sp.V if sp.V is not None else float('nan'):6.2f}")
        line += (f" {pub['U_tilde']:7.3f} {pub['dU'] * 100:+6.1f}% {pub['eta'] * 100:7.2f}"
                 f" {pub['deta'] * 100:+6.1f}%" if pub else " " * 32)
        line += (f" {conv['U_tilde']:7.4f} {conv['dU'] * 100:+7.3f}%" if conv else " " * 17)
        flag = "" if row["converged"] else " NOT CONVERGED"
        print(line.replace("nan", "  - ") + f" {row['error_estimate']:7.1e}{flag}")
    worst = max(row["error_estimate"] for row in rows)
    bad = sum(1 for row in rows if not row["converged"])
    print(f"accuracy: 'error' is each row's certified error estimate (relative, the larger of "
          f"U~ and eta); largest {worst:.1e}, tolerance {args.tol:g}: "
          + ("every row converged" if not bad else f"{bad} rows NOT converged"))
    print(f"wall time {total:.1f} s")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """``superhelix view``: serve the running swimmer (or a swarm's layout) live over the
    Foxglove WebSocket protocol, without ROS, until Ctrl-C (exit 0) or --duration."""
    import signal
    import threading

    from .runtime.config import config_from, params_file_values
    from .runtime.parameters import PARAMETERS
    from .runtime.swarm import check_values
    from .runtime.swarm_parameters import SWARM_PARAMETERS
    from .view import SwarmView, SwimmerView

    if args.duration is not None and not args.duration > 0:
        raise SuperhelixError(f"--duration = {args.duration} is out of range: allowed > 0")
    if not 0 <= args.port <= 65535:
        raise SuperhelixError(f"--port = {args.port} is out of range: allowed 0 to 65535 "
                              "(0 picks a free one)")
    rate = args.real_time_factor
    if args.layout and args.params_file:
        raise SuperhelixError("--layout and --params-file: allowed one of them (a layout gives "
                              "every swimmer's gait; a params file one swimmer's parameters)")
    if args.layout:
        values = {k: spec.default for k, spec in SWARM_PARAMETERS.items()} | {
            "layout": args.layout}
        if rate is not None:
            values["real_time_factor"] = rate
        check_values(values)
        view = SwarmView(values, args.host, args.port)
        what = (f"{view.swarm.count} swimmers{' and a wall' if view.swarm.wall else ''} "
                f"(each gait certified alone)")
    else:
        values = params_file_values(args.params_file) if args.params_file else {}
        for name in sorted(set(values) - set(PARAMETERS)):  # as the node: warned, ignored
            if name not in ("use_sim_time", "start_type_description_service"):
                print(f"superhelix view: warning: ignoring unknown parameter {name}: allowed "
                      f"{', '.join(PARAMETERS)}", file=sys.stderr)
            del values[name]
        if rate is not None:
            values["real_time_factor"] = rate
        view = SwimmerView(config_from(values), args.host, args.port,
                           log=lambda level, text: print(f"superhelix view: {text}",
                                                         file=sys.stderr))
        prep = view.runtime.prepared
        what = f"the swimmer: {prep.describe()}; {prep.result.accuracy.summary()}"
    stop = threading.Event()  # from here Ctrl-C and SIGTERM end the serving, exit 0
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(f"serving {what}\non {view.view.url} (Foxglove: Open connection, Foxglove "
          "WebSocket; layout config/superhelix.foxglove.json). Ctrl-C stops.", flush=True)
    view.run(stop, args.duration)
    return 0


def cmd_parameters(args: argparse.Namespace) -> int:
    """``superhelix parameters [--node NAME]``: a node's parameter table (as in docs/ros.md)."""
    from .runtime.parameters import parameter_table
    from .runtime.tables import NODE_TABLES

    specs, source = NODE_TABLES[args.node]
    print(parameter_table(specs, source))
    return 0


def _warn_loaded(motion: LoadedMotion | None, tolerance: float) -> None:
    if motion is not None and not motion.error <= tolerance:
        print(f"superhelix: warning: the loaded motion is not converged to {tolerance:g}: "
              f"error estimate {motion.error:.1e} (fewer --periods or a weaker load)",
              file=sys.stderr)


def _loaded_json(motion: LoadedMotion) -> dict[str, Any]:
    load = motion.load
    return {"periods": motion.periods, "U_mean": motion.U_mean.tolist(),
            "U_tilde": motion.U_tilde, "end_position": motion.end.x.tolist(),
            "end_orientation": motion.end.q.tolist(), "error_estimate": motion.error,
            "integration_error": motion.integration_error,
            "sampling_error": motion.sampling_error, "time_samples": motion.time_samples,
            "force": load.force.tolist(), "torque": load.torque.tolist(),
            "load_frame": load.frame, "load_at": "head" if load.at_head else "origin",
            "field": load.field.tolist(), "moment": load.moment.tolist(),
            "field_frequency": load.field_rate}


def cmd_resistance(args: argparse.Namespace) -> int:
    """``superhelix resistance``: 6×6 resistance matrix of a rigid helix, or of a gait frozen
    at the phase ``--t`` (with its head)."""
    helix = [args.turns, args.pitch_angle, args.eps]
    gaitwise = args.species is not None or any(
        getattr(args, k) is not None for k in (*GAIT_FIELDS, "chirality", "head_radius",
                                               "head_aspect", "head_gap", "t"))
    if args.wall_distance is not None and not gaitwise:
        raise SuperhelixError("--wall-distance needs a gait (--species or --R --K --r --N --a), "
                              "not a rigid helix")
    if args.wall_distance is not None and args.model != "sbt":
        raise SuperhelixError(f"--wall-distance needs --model sbt (the wall is coupled through "
                              f"the non-local model): --model {args.model}")
    if gaitwise and any(v is not None for v in helix):
        raise SuperhelixError("give a rigid helix (--turns --pitch-angle --eps) or a gait "
                              "(--species or --R --K --r --N --a), not both")
    start = time.perf_counter()
    if gaitwise:
        gait, species, _ = _gait_from_args(args)
        args.t = 0.0 if args.t is None else args.t
        R, res, estimate = gait_resistance(gait, args.t, model=args.model, modes=args.modes,
                                           wall_distance=args.wall_distance)
        eps = gait.epsilon
        what = {"gait": gait.as_dict(), "species": species, "t": args.t,
                "wall_distance": args.wall_distance}
        title = (f"{species or 'gait'} ({gait.chirality.label}) frozen at t = {args.t:g}"
                 + ("" if gait.head is None else
                    f", head radius {gait.head.radius:g} aspect {gait.head.aspect:g}")
                 + ("" if args.wall_distance is None else
                    f", beside a wall at x = -{args.wall_distance:g}"))
    else:
        missing = [o for o, v in zip(("--turns", "--pitch-angle", "--eps"), helix, strict=True)
                   if v is None]
        if missing:
            raise SuperhelixError("a rigid helix needs --turns, --pitch-angle and --eps "
                                  f"(missing {', '.join(missing)}), or give a gait")
        R, res, estimate = helix_resistance(args.turns, args.pitch_angle, args.eps,
                                            model=args.model, modes=args.modes)
        eps = args.eps
        what = {"turns": args.turns, "pitch_angle": args.pitch_angle, "eps": args.eps}
        title = (f"rigid helix: {args.turns:g} turns, pitch angle {args.pitch_angle:g} deg, "
                 f"eps = {args.eps:g}")
    head_slip = (head_error(gait, args.wall_distance is not None)
                 if gaitwise and args.model == "sbt" else 0.0)
    wall = time.perf_counter() - start
    smallest = float(np.linalg.eigvalsh(0.5 * (R + R.T))[0])
    physical = smallest > 0  # Stokes drag dissipates: R must be positive definite
    if args.json:
        print(json.dumps({"R": R.tolist(), **what, "model": args.model, "modes": res.modes,
                          "error_estimate": estimate, "head_slip": head_slip or None,
                          "positive_definite": physical,
                          "wall_time": wall}))
    else:
        _print_resistance(f"{title}, model {args.model}, modes {res.modes}", R, wall,
                          ("RFT: no modes to estimate" if args.model == "rft" else
                           f"no error estimate: {res.modes} modes are too few to compare with "
                           "fewer") if estimate is None else
                          f"error estimate {estimate:.1e} (the largest change of an entry at "
                          f"{int(0.85 * res.modes)} modes"
                          + (", or with the head's sources a level coarser"
                             if args.wall_distance is not None and gaitwise
                             and gait.head is not None else "")
                          + ", relative to the largest entry of its 3x3 block"
                          + ("" if not head_slip else
                             f"; at least the head's surface slip {head_slip:.1e}")
                          + ")")
    if not physical:
        limit = definiteness_limit(eps) if args.model == "sbt" else None
        hint = (f" ({res.modes} modes, definiteness limit {limit} at eps = {eps:g}: "
                "fewer --modes, a larger --eps or fewer --turns)" if limit is not None else "")
        print(f"superhelix: warning: NOT PHYSICAL: R is not positive definite (smallest "
              f"eigenvalue {smallest:.3g}); the discretised operator does not dissipate"
              f"{hint}", file=sys.stderr)
        return 1
    return 0


def _print_resistance(title: str, R: np.ndarray, wall: float, accuracy: str) -> None:
    print(title)
    print("R (rows: Fx Fy Fz Tx Ty Tz on the fluid; columns: Ux Uy Uz Wx Wy Wz), mu = 1")
    for row in R:
        print("  " + " ".join(f"{x:+11.5f}" for x in row))
    print(f"accuracy  {accuracy}")
    print(f"wall time {wall:.3f} s")


def _vector(v: list[float] | None, scale: float, unit: str) -> str:
    if v is None:
        return "-"
    return "(" + ", ".join(f"{x * scale:+.4g}" for x in v) + f") {unit}"


def cmd_analyze(args: argparse.Namespace) -> int:
    """``superhelix analyze``: what a bag holds and the run's mean velocities."""
    from .bag.analysis import load, plot, plot_path, summarize

    if args.plot:
        plot_path(args.plot, args.bag)  # refused before the bag is read
    data = load(args.bag, args.pose_topic, args.twist_topic, clouds="last" if args.plot else
                "none")
    out = summarize(data)
    if args.plot:
        out["plot"] = str(plot(data, args.plot, out))
    for warning in out["warnings"]:
        print(f"superhelix: warning: {warning}", file=sys.stderr)
    if args.json:
        print(json.dumps(out))
        return 0
    record = out["run"] or {}
    if out["dimensionless"]:
        scale, unit, tunit, wunit = 1.0, "c_m", "time units 1/(c_m k_m)", "c_m k_m"
    else:
        scale, unit, tunit, wunit = 1e6, "um/s", "s", "rad/s"
    print(f"bag          {out['bag']}")
    span = out["sim_time_span"]
    print(f"duration     {out['duration_s']:.3f} s recorded"
          + (f", {span:.4g} {tunit} of simulation time" if span is not None else "")
          + (f" ({out['beats']:.1f} beats)" if out["beats"] is not None else ""))
    print("messages     " + ", ".join(f"{t} {n}" for t, n in sorted(out["counts"].items())))
    if record:
        gait = record.get("gait", {})
        print(f"gait         {record.get('species')} {record.get('chirality')} "
              f"{record.get('model')}: "
              + "  ".join(f"{k}={gait[k]:.5g}" for k in GAIT_FIELDS if k in gait))
        print(f"core <U>     {_vector(out['core_mean_velocity'], scale, unit)}  (long-time "
              "mean of the gait)")
    print(f"<U> lab      {_vector(out['mean_lab_velocity'], scale, unit)}"
          + (f"  speed {out['mean_speed'] * scale:.4g} {unit}" if out["mean_speed"] else "")
          + (f"  (poses on {out['pose_topic']})" if out["pose_topic"] else ""))
    print(f"<U> body     {_vector(out['mean_body_velocity'], scale, unit)}"
          + (f"  (twists on {out['twist_topic']})" if out["twist_topic"] else ""))
    print(f"<W> body     {_vector(out['mean_body_angular_velocity'], 1.0, wunit)}")
    for topic, swimmer in out["swimmers"].items():
        name = topic.split("/")[1]
        print(f"{name:<12s} <U> lab {_vector(swimmer['mean_lab_velocity'], scale, unit)}  "
              f"(poses on {topic})")
    if out.get("accuracy"):
        print(f"accuracy     {out['accuracy']}")
    if args.plot:
        print(f"plot         {out['plot']}")
    return 0


def cmd_repair(args: argparse.Namespace) -> int:
    """``superhelix bag repair``: recover a damaged or truncated bag into a new file."""
    from .bag.reader import repair

    target, bag, found = repair(args.bag, args.output, args.in_place)
    for warning in bag.warnings:
        print(f"superhelix: warning: {warning}", file=sys.stderr)
    kept = len(found.messages)
    if found.complete:
        print(f"repaired {args.bag} -> {target}: {kept} messages (the file was whole)")
        return 0
    passes = ", ".join(f"{n} by {k}" for k, n in found.found.items()) or "none"
    lost = []
    if found.damaged_chunks:
        lost.append(f"{found.damaged_chunks} damaged chunks skipped")
    if found.orphans:
        lost.append(f"{found.orphans} messages on channels no surviving record defines")
    if found.extra:
        lost.append(f"{found.extra} copies of messages outside the file's index dropped")
    if found.expected is not None:
        lost.append(f"the file's summary lists {found.expected} messages: "
                    f"{max(0, found.expected - kept)} lost")
    else:
        why = ("the summary fails its CRC" if found.summary == "damaged" else
               "no summary survives")
        lost.append(f"{why}, so how many messages were lost cannot be known"
                    + ("" if not found.unchunked else
                       f" ({found.unchunked} bytes are in no intact chunk)"))
    print(f"repaired {args.bag} -> {target}: {kept} messages kept ({passes}; "
          f"{len(found.metadata)} metadata records)" + (f"; {'; '.join(lost)}" if lost else ""))
    return 0


def _fixed_values(items: list[str]) -> dict[str, float]:
    from .studies.grid import parse_axis

    fixed = {}
    for item in items:
        name, values = parse_axis(item, "--set")
        if len(values) != 1:
            raise SuperhelixError(f"--set {item!r} must give one value")
        fixed[name] = values[0]
    return fixed


def _chiralities(text: str) -> tuple[str, ...]:
    if text == "both":
        return tuple(c.label for c in Chirality)
    return tuple(Chirality.parse(c).label for c in text.split(","))


def _models(text: str) -> tuple[str, ...]:
    models = tuple(m.strip() for m in text.split(","))
    bad = [m for m in models if m not in ("sbt", "rft")]
    if bad:
        raise SuperhelixError(f"--model {text!r}: {', '.join(bad)} not known: allowed sbt, rft")
    return models


def _scheduler(args: argparse.Namespace) -> str:
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise SuperhelixError(f"--workers = {args.workers} is out of range: allowed 1 to "
                              f"{MAX_WORKERS}")
    address = args.scheduler
    if address not in (None, "serial", "local") and (
            address.partition("://")[0] not in DASK_SCHEMES or not address.partition("://")[2]):
        raise SuperhelixError(f"--scheduler {address!r}: allowed serial, local or a Dask "
                              f"scheduler address {'|'.join(DASK_SCHEMES)}://host:port")
    return address or ("serial" if args.workers == 1 else "local")


def cmd_sweep(args: argparse.Namespace) -> int:
    """``superhelix sweep``: a resumable grid of gaits into a CSV file."""
    from .studies import ResultStore, expand, parse_axis, run_sweep
    from .studies.evaluate import check_axes

    if args.species is not None:
        get_species(args.species)
    axes = [parse_axis(g) for g in args.grid]
    fixed = _fixed_values(args.set)
    given = {name for name, _ in axes} | set(fixed)
    missing = Gait.missing_fields(given | ({"a"} if "eps" in given else set()))
    if not args.species and missing:
        raise SuperhelixError("without --species the grid and --set must give every gait field "
                              f"but c: missing {', '.join(missing)} (or pass --species)")
    points = expand(axes, fixed, args.species, _chiralities(args.chirality),
                    _models(args.model))
    check_axes(points, [name for name, _ in axes] + list(fixed))
    scheduler = _scheduler(args)  # bad options are refused before any file is touched
    check_tolerance(args.tol)
    store = ResultStore(args.out)
    if store.skipped:
        print(f"superhelix: warning: skipped {store.skipped} torn or malformed lines of "
              f"{args.out}", file=sys.stderr)
    if store.duplicates:
        print(f"superhelix: warning: {store.duplicates} rows of {args.out} repeated a point: "
              "kept a result over a failure, then the tighter tolerance, then the later",
              file=sys.stderr)
    if args.retry_failed:
        store.forget_failed()
    bar = ProgressBar(len(points))
    try:
        rows = run_sweep(points, store, scheduler, args.workers, args.tol,
                         lambda done, total: bar.update(done, f"{done}/{total} points"))
    except SuperhelixError:
        bar.close()  # the error's line after the bar's
        raise
    except KeyboardInterrupt:
        bar.close()
        print(f"superhelix: interrupted: {len(store.done)} of {len(points)} points are in "
              f"{args.out}; run the same command again to finish", file=sys.stderr)
        return 130
    finally:
        store.close()  # the results file is free for the next sweep
    bar.close()
    failed = [r for r in rows if r["status"] == "error"]
    short = [r for r in rows if r["status"] == "unconverged"]
    estimates = [r["error_estimate"] for r in rows if r.get("error_estimate") is not None]
    accuracy = (f"; largest error estimate {max(estimates):.1e}, tolerance {args.tol:g}"
                if estimates else "")
    print(f"{len(rows)} points in {args.out} ({len(failed)} failed, {len(short)} not converged"
          f"{accuracy})")
    for row in short[:5]:
        print(f"  not converged: {row['chirality']} {row['model']} "
              + " ".join(f"{k}={row[k]:g}" for k in GAIT_FIELDS if row.get(k) is not None)
              + f": {row['error']}", file=sys.stderr)
    for row in failed[:5]:
        print(f"  failed: {row['chirality']} {row['model']} "
              + " ".join(f"{k}={row[k]:g}" for k in GAIT_FIELDS if row.get(k) is not None)
              + f": {row['error']}", file=sys.stderr)
    return 1 if failed or short else 0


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


#: Commands that are the ROS executables' own command lines (they parse their own arguments).
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``superhelix``."""
    parser = OneLineParser(prog="superhelix", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser(
        "simulate", help="mean swimming of one gait",
        description="Mean swimming of one gait: the mean lab velocity <U>, its size U~ (units "
        "of the minor wave speed c_m), the efficiency eta = xi_par L U~^2 / <P> (a fraction "
        "of the power spent), certified to --tol by refining modes, panels and time samples "
        "(docs/model.md §3-4). A species preset (--species) gets the 2-D -> 3-D minor "
        "wavelength correction; --R --K --r --c --N --a override it or, without --species, "
        "give a whole gait. Exit 1 when the result is not converged.")
    _add_gait_arguments(sim)
    loads = _add_load_arguments(sim, "with a load the motion is run for --periods and its "
                                     "mean reported")
    loads.add_argument("--periods", type=float, metavar="P",
                       help=f"periods to run under the load, {MIN_PERIODS:g} to {MAX_PERIODS} "
                            "(default 10)")
    sim.add_argument("--modes", type=int, help="Legendre modes, fixed (default: adaptive)")
    sim.add_argument("--panels", type=int, help="quadrature panels, fixed (default: adaptive)")
    sim.add_argument("--time-samples", type=int, metavar="N",
                     help="solves per period, fixed (default: adaptive from 4)")
    sim.add_argument("--convergence", action="store_true",
                     help="also print every resolution tried and its error components")
    table = sub.add_parser(
        "table", help="all species, both chiralities",
        description="The species table: every preset in both chiralities, certified, beside "
        "the paper's values (V meas: the measured sperm speed over the minor wave speed c_m; "
        "U~ pub, eta pub: the paper's, to its 2 digits, and dU pub, deta: our difference from "
        "them; U~ conv, dU conv: the converged reference of docs/model.md §6 and our "
        "difference; error: the certified error estimate).")
    for p in (sim, table):
        p.add_argument("--model", choices=("sbt", "rft"), default="sbt",
                       help="sbt: Johnson's slender body theory (default); rft: resistive "
                            "force theory")
        p.add_argument("--tol", type=float, default=TOLERANCE,
                       help=f"relative tolerance of U~ and eta, 1e-12 to 0.5 (default "
                       f"{TOLERANCE:g})")
        p.add_argument("--json", action="store_true", help="one JSON object on stdout")
        p.add_argument("--certificate", choices=CERTIFICATES, default=DEFAULT_CERTIFICATE,
                       help="residual: each resolution judged from its own solve (default); "
                            "levels: by solving coarser ones (the earlier certificate, for "
                            "comparison; docs/model.md §3.7)")
    res = sub.add_parser("resistance", help="6x6 resistance matrix of a rigid helix or of a "
                         "frozen gait",
                         description="The 6x6 resistance matrix R (rows: force and torque on "
                         "the fluid about the body origin; columns: U, W; mu = 1) of a rigid "
                         "helix (--turns --pitch-angle --eps) or of a gait frozen at the phase "
                         "--t (--species, or --R --K --r --N --a; with its head).")
    res.add_argument("--turns", type=float, help="rigid helix: turns (no default)")
    res.add_argument("--pitch-angle", type=float, help="rigid helix: degrees (no default)")
    res.add_argument("--eps", type=float, help="rigid helix: slenderness a_max / L (no "
                     "default)")
    _add_gait_arguments(res)
    res.add_argument("--t", type=float, help="gait: the phase (default 0)")
    res.add_argument("--modes", type=int, help="Legendre modes (default: the first guess of "
                     "docs/model.md §3; the change at 0.85x is printed as the estimate)")
    res.add_argument("--model", choices=("sbt", "rft"), default="sbt",
                     help="sbt (default) or rft")
    res.add_argument("--wall-distance", type=float, metavar="H",
                     help="gait: beside the no-slip plane x = -H, parallel to the body axis "
                          "(as interact places it; model lengths, 0 < H <= 1e7, sbt only; the "
                          "filament must stay 5 filament radii and the head half its equatorial "
                          "radius from the wall)")
    res.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ana = sub.add_parser(
        "analyze", help="durations, counts and mean velocities of a bag",
        description="Read a bag of the swimmer node (an MCAP file or a rosbag2 directory): "
        "topics, message counts, the span, the mean lab and body velocities with how "
        "accurately the recording determines them, and optionally a figure (trajectory, "
        "velocity, last flagellum).")
    ana.add_argument("bag", type=path_text, help="MCAP file or rosbag2 bag directory")
    ana.add_argument("--plot", type=path_text, metavar="PNG",
                     help="write trajectory/velocity/flagellum figure")
    ana.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ana.add_argument("--pose-topic", help="PoseStamped or Odometry topic (default: the first)")
    ana.add_argument("--twist-topic", help="TwistStamped or Odometry topic (default: the first)")
    ana.set_defaults(func=cmd_analyze)
    bag = sub.add_parser("bag", help="bag maintenance").add_subparsers(dest="bag_command",
                                                                         required=True)
    rep = bag.add_parser("repair", help="recover a damaged or truncated MCAP into a new file",
                         description="Recover every message a damaged or truncated MCAP file "
                         "still holds (a plain read, the summary's chunk index, a search for "
                         "intact chunks) into NAME.repaired.mcap with a summary and footer. "
                         "The input is never modified unless --in-place.")
    rep.add_argument("bag", type=path_text)
    rep.add_argument("-o", "--output", type=path_text,
                     help="write here (must not exist) instead of NAME.repaired.mcap")
    rep.add_argument("--in-place", action="store_true", help="replace the input, after the "
                     "repaired copy has been written and read back")
    rep.set_defaults(func=cmd_repair)
    inter = sub.add_parser(
        "interact", help="several swimmers and a wall coupled through the fluid",
        description="Swimmers side by side along x at --spacing (axes along z, in phase), "
        "optionally beside the no-slip plane x = -H (--wall-distance H), or any layout from "
        "--config FILE.yaml (docs/model.md §9); lengths in model units (1/k_m), the body "
        "length is printed.")
    _add_gait_arguments(inter)
    inter.add_argument("--count", type=int,
                       help="number of swimmers, 1 to 16 (default 2 with --spacing, else 1)")
    inter.add_argument("--spacing", type=float, metavar="D",
                       help="distance between neighbours along x (model lengths)")
    inter.add_argument("--wall-distance", type=float, metavar="H",
                       help="a no-slip wall at x = -H, parallel to the swimmers' axes")
    inter.add_argument("--config", type=path_text, metavar="FILE.yaml",
                       help="a general layout: swimmers (gait, position, orientation, phase) "
                            "and wall (superhelix_ros/layouts.py)")
    inter.add_argument("--periods", type=float, default=2.0, metavar="P",
                       help="beat periods to run (default 2)")
    inter.add_argument("--steps-per-period", type=int, default=8, metavar="N",
                       help="time steps per period, even, >= 4 (default 8)")
    inter.add_argument("--coupling", choices=("step", "stage"), default="step",
                       help="coupled solve once per step (default) or at every stage")
    inter.add_argument("--tol", type=float, default=TOLERANCE,
                       help=f"relative tolerance of each swimmer alone (default {TOLERANCE:g})")
    inter.add_argument("--position-tol", type=float, metavar="TOL",
                       help="error control: the steps per period doubled until the "
                            "steps-halved estimate of the end positions is within TOL of the "
                            "largest distance travelled, 1e-12 to 0.5 (default: one run)")
    inter.add_argument("--json", action="store_true", help="one JSON object on stdout")
    _add_load_arguments(inter, "the same load on every side-by-side swimmer (with --config: "
                               "each swimmer's load: in the file)")
    inter.set_defaults(func=cmd_interact)
    swp = sub.add_parser(
        "sweep", help="resumable grid of gaits into a CSV file",
        description="Every point of a grid of gaits, certified to --tol, one CSV row each "
        "(U~, <U_z>, eta, error_estimate, converged, status). A rerun with the same --out "
        "computes only the missing points. Exit 1 when a point failed or did not converge.")
    swp.add_argument("--grid", action="append", default=[], metavar="NAME=START:STOP:COUNT",
                     help="a gridded parameter (R K r c N a eps), or NAME=V1,V2,...; repeat "
                          "for more axes")
    swp.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                     help="a fixed parameter; repeat for more")
    swp.add_argument("--species", help="preset for the fields not gridded or set")
    swp.add_argument("--chirality", default="same",
                     help="same, opposite or both (default same)")
    swp.add_argument("--model", default="sbt", help="sbt, rft or sbt,rft (default sbt)")
    swp.add_argument("--out", type=path_text, default="sweep.csv",
                     help="results file, resumable (default sweep.csv)")
    swp.add_argument("--tol", type=float, default=TOLERANCE,
                     help=f"relative tolerance of U~ and eta per row, 1e-12 to 0.5 (default "
                     f"{TOLERANCE:g})")
    swp.add_argument("--retry-failed", action="store_true", help="recompute failed rows")
    fig = sub.add_parser(
        "figures", help="the paper's figures (PNG) and their data (CSV)",
        description="The paper's figures and a few more (docs/model.md §5-6, §8-9), each "
        "NAME.png with its data NAME.csv; the sweeps behind them are resumable.")
    fig.add_argument("--out", type=path_text, default="figures", help="directory (default figures)")
    fig.add_argument("--reduced", action="store_true", help="coarse grids (a quick check)")
    fig.add_argument("--only", nargs="+", metavar="NAME",
                     help="some figures only, e.g. species rr_maps (an unknown name is "
                          "refused with the list of all)")
    for p in (swp, fig):
        p.add_argument("--workers", type=int, help=f"local processes, 1 to {MAX_WORKERS} "
                                                    "(default: all cores; 1: serial)")
        p.add_argument("--scheduler", help="serial, local, or a Dask scheduler tcp://host:port")
    swp.set_defaults(func=cmd_sweep)
    fig.set_defaults(func=cmd_figures)
    for name, (exe, text) in DELEGATED.items():
        sub.add_parser(name, help=f"{text} (superhelix {name} --help; same as {exe})",
                       add_help=False)
    view = sub.add_parser(
        "view", help="serve the running swimmer live to Foxglove, without ROS",
        description="Run the swimmer (the node's runtime: a swimmer_node params file, "
        "default Culicoides melleus) or a swarm layout in real time and serve it over the "
        "Foxglove WebSocket protocol (foxglove-sdk: pip install 'superhelix_ros[view]'): the "
        "node's topic names in Foxglove's own schemas, so that config/superhelix.foxglove.json "
        "opens on them (docs/ros.md). Ctrl-C stops (exit 0).")
    view.add_argument("--params-file", metavar="YAML",
                      help="a swimmer_node parameters file (e.g. config/tenebrio_molitor.yaml)")
    view.add_argument("--layout", metavar="YAML",
                      help="serve a swarm: a layout file (swarm_node's layout)")
    view.add_argument("--real-time-factor", type=float, metavar="F",
                      help="simulated seconds per wall second (default: the file's, or 1)")
    view.add_argument("--host", default="127.0.0.1",
                      help="address to serve on (default 127.0.0.1; 0.0.0.0 for others)")
    view.add_argument("--port", type=int, default=8765,
                      help="port (default 8765, Foxglove's; 0 picks a free one)")
    view.add_argument("--duration", type=float, metavar="S",
                      help="stop after S wall seconds (default: until Ctrl-C)")
    view.set_defaults(func=cmd_view)
    params = sub.add_parser("parameters", help="a node's parameters as a Markdown table",
                            description="Every ROS parameter of a node (swimmer_node by "
                            "default): name, type, default, allowed range and meaning, as a "
                            "Markdown table (docs/ros.md).")
    params.add_argument("--node", default="swimmer", choices=("swimmer", "swarm", "steering"),
                        help="which node (default: swimmer)")
    params.set_defaults(func=cmd_parameters)
    sim.set_defaults(func=cmd_simulate)
    table.set_defaults(func=cmd_table)
    res.set_defaults(func=cmd_resistance)
    return parser


def _reader_gone(stream: Any) -> bool:
    """Whether ``stream`` is a pipe whose reader has closed it (poll reports an error on it);
    True where that cannot be asked (then stdout is the likeliest pipe)."""
    import select

    try:
        poller = select.poll()
        poller.register(stream.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (AttributeError, OSError, ValueError):
        return True


def _drop_stdout() -> None:
    """Point standard output at /dev/null, so that the exit's flush of what could not be
    written does not fail again (a traceback after the one line)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status: 2 on bad input, 1 for a result printed but not
    converged or not physical (simulate with or without a load, interact with its
    --position-tol, sweep, resistance) and when standard output went away (``| head``) or
    could not be written (a full device), 130 on Ctrl-C."""
    from .compute_policy import use_compute_policy

    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in DELEGATED:
        return delegate(argv[0], argv[1:])
    if sys.stdout is None:  # started with standard output closed (>&-): print would drop
        with contextlib.suppress(OSError, AttributeError):
            print("superhelix: error: standard output is closed: allowed a terminal, a file "
                  "or a pipe", file=sys.stderr)
        return 1
    try:
        args = build_parser().parse_args(argv)
        use_compute_policy()
        status = args.func(args)
        sys.stdout.flush()  # a reader gone away is met here, not in the interpreter's exit
        return status
    except BrokenPipeError as exc:
        if _reader_gone(sys.stdout):  # the reader of stdout went away (``| head``): quietly
            _drop_stdout()
            return 1
        # another pipe (a FIFO given as a file, stderr's reader): say so where one still can
        with contextlib.suppress(OSError):
            print(f"superhelix: error: a pipe was closed while writing ({exc.strerror})",
                  file=sys.stderr)
        return 1
    except SuperhelixError as exc:
        print(f"superhelix: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # stdout on a full device (> /dev/full), or a write that failed
        where = f"writing {exc.filename}" if exc.filename else "writing the output"
        _drop_stdout()
        with contextlib.suppress(OSError):
            print(f"superhelix: error: {where} failed: {exc.strerror or exc}", file=sys.stderr)
        return 1
    except (ArithmeticError, np.linalg.LinAlgError) as exc:  # a gait far outside the model
        print(f"superhelix: error: this input cannot be solved ({type(exc).__name__}: {exc}): "
              "allowed gaits within the ranges of docs/model.md §1", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("superhelix: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
