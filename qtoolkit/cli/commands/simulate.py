"""``qtoolkit simulate``: one closed-loop run in a Drake diagram, cross-validated with solve_ivp.

Exit codes: 0 when the run finished (converged or not: not converging is a result), 1 when it
diverged or the integrator failed (the summary and any ``--out`` file hold what was computed up
to then), 2 on bad input.

The readable output gives the run's outcome class (:mod:`qtoolkit.sim.outcomes`) with its offset
and holding torque, or whether a run still moving is approaching the upright; when it is, one
warning line on stderr says the horizon was too short and which ``--duration`` would show the
arrival. ``--plot FILE.png|FILE.pdf`` draws the run (:func:`qtoolkit.studies.paper_runs.figures.run_figure`).

Everything that can be refused is refused before the law is compiled: an initial state beyond
the divergence bound, gains past :data:`qtoolkit.control.registry.MAX_GAIN`, a horizon past
:data:`qtoolkit.sim.simulation.MAX_DURATION`, a step so small that the run alone would need more
than ``--max-steps-per-second`` steps, and output files that cannot be written (a ``--plot`` that
is not .png or .pdf, two options naming the same file). A closed loop too
stiff for the integrator stops at that step allowance (exit 1, partial output kept).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from qtoolkit.cli.commands._arguments import float_list, positive_float

__all__ = ["HELP", "NAME", "ORDER", "add_arguments", "run"]

NAME = "simulate"
HELP = "simulate the quotient (or Spong) controller on an acrobot from a paper-coordinate initial state"
ORDER = 50


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``qtoolkit simulate``."""
    from qtoolkit.control.registry import MAX_GAIN, PLANT_DESIGNED_CONTROLLERS
    from qtoolkit.method.backward import ANGLE_TREATMENTS
    from qtoolkit.paper.section4 import GAINS_AS_PRINTED, SIMULATION_DURATION
    from qtoolkit.robots.registry import PLANT_NAMES
    from qtoolkit.sim.simulation import (
        DEFAULT_ACCURACY, DEFAULT_INTEGRATOR, DEFAULT_LOG_PERIOD, DEFAULT_MAX_STEP, DIVERGENCE_BOUND, MAX_DURATION,
        MAX_STEPS_PER_SECOND,
    )

    parser.add_argument("--x0", type=float_list(4, name="--x0"), required=True, metavar="X1,X2,X3,X4",
                        help="initial state in the paper's coordinates (x1 from the upward vertical; "
                        "hanging is 3.14159,0,0,0) [rad, rad, rad/s, rad/s]; each component within "
                        f"±{DIVERGENCE_BOUND:g}, the bound at which a run stops as diverged")
    parser.add_argument("--controller", choices=PLANT_DESIGNED_CONTROLLERS, default="quotient",
                        help="quotient (default) or spong (the energy swing-up re-implemented on the plant's parameters)")
    plant = parser.add_mutually_exclusive_group()
    plant.add_argument("--plant", choices=PLANT_NAMES, default="table1",
                       help="pydrake.examples.AcrobotPlant with Table I (default), Drake's default "
                       "parameters (damping 0.1 N·m·s/rad), or Drake's without damping")
    plant.add_argument("--urdf", type=Path, metavar="PATH", help="a MultibodyPlant parsed from this URDF instead")
    parser.add_argument("--angles", choices=ANGLE_TREATMENTS, default=None,
                        help="angle treatment of the quotient law: unwrapped (continuous ζ, no wrapping; "
                        "the default) or wrapped (angles wrapped to (−π, π], principal-branch ζ)")
    parser.add_argument("--gains", type=float_list(4, name="--gains"), default=None, metavar="K1,K2,K3,K4",
                        help=f"quotient gains k1..k4, each positive and at most {MAX_GAIN:g} "
                        f"(default the paper's {','.join(f'{k:g}' for k in GAINS_AS_PRINTED)})")
    parser.add_argument("--torque-limit", type=positive_float, default=None, metavar="U",
                        help="saturate the torque to ±U N·m (default: no limit)")
    parser.add_argument("--duration", type=positive_float, default=SIMULATION_DURATION, metavar="T",
                        help=f"simulated time [s] (default {SIMULATION_DURATION:g}, at most {MAX_DURATION:g})")
    parser.add_argument("--integrator", default=DEFAULT_INTEGRATOR, metavar="NAME",
                        help=f"Drake integration scheme (default {DEFAULT_INTEGRATOR}, error-controlled)")
    parser.add_argument("--accuracy", type=positive_float, default=DEFAULT_ACCURACY, metavar="A",
                        help="target accuracy of an error-controlled integrator (default 1e-9)")
    parser.add_argument("--max-step", type=positive_float, default=DEFAULT_MAX_STEP, metavar="H",
                        help=f"maximum (or fixed) step [s] (default {DEFAULT_MAX_STEP:g}); a step so small that "
                        f"the run (logged every {DEFAULT_LOG_PERIOD:g} s) would need more than R steps per simulated "
                        f"second (--max-steps-per-second; {1 / MAX_STEPS_PER_SECOND:g} s by default) is refused")
    parser.add_argument("--max-steps-per-second", type=positive_float, default=MAX_STEPS_PER_SECOND, metavar="R",
                        help=f"integrator steps allowed per simulated second, the first second counted whole "
                        f"(default {MAX_STEPS_PER_SECOND:g}); a run that needs more is stopped as too stiff (exit 1)")
    parser.add_argument("--out", type=Path, metavar="FILE", help="write t, x, u to FILE.npz or FILE.csv (atomically)")
    parser.add_argument("--html", type=Path, metavar="FILE", help="write a self-contained Meshcat animation")
    parser.add_argument("--plot", type=Path, metavar="FILE",
                        help="draw the run to FILE.png or FILE.pdf (angles mod 2π with the upright band, rates, "
                        "torque over the first seconds and on a log axis, the outcome in the title)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    """Run the simulation; see the module docstring for exit codes."""
    import json
    import sys

    from qtoolkit.control.registry import choice_from_name, make_controller
    from qtoolkit.core.errors import ComputationFailed, InputError
    from qtoolkit.robots.registry import named_plant, plant_from_urdf
    from qtoolkit.sim.reference import cross_validate, reference_for
    from qtoolkit.core.files import check_output_file
    from qtoolkit.sim.run_files import check_run_file, write_run
    from qtoolkit.sim.simulation import check_initial_state, check_integrator, check_run_size, simulate_closed_loop
    from qtoolkit.studies.paper_runs.figures import check_plot_file

    # Everything that can be checked is checked before the (slow) law is compiled.
    check_integrator(args.integrator)
    if args.out is not None:
        check_output_file(check_run_file(args.out), "output file")
    if args.html is not None:
        check_output_file(args.html, "HTML")
    if args.plot is not None:
        check_output_file(check_plot_file(args.plot), "plot")
    outputs = [(option, path) for option, path in (("--out", args.out), ("--html", args.html), ("--plot", args.plot))
               if path is not None]
    for index, (option, path) in enumerate(outputs):
        for other, other_path in outputs[index + 1:]:
            if path.resolve() == other_path.resolve():
                raise InputError(f"{option} and {other} name the same file: {path}")
    check_initial_state(args.x0, name="--x0")
    check_run_size(duration=args.duration, max_step=args.max_step, max_steps_per_second=args.max_steps_per_second)
    plant = plant_from_urdf(args.urdf) if args.urdf is not None else named_plant(args.plant)
    choice = choice_from_name(args.controller, gains=args.gains, angles=args.angles)
    controller = make_controller(choice, plant.params)
    run_ = simulate_closed_loop(
        plant=plant, controller=controller, x0_paper=args.x0, duration=args.duration,
        integrator=args.integrator, accuracy=args.accuracy, max_step=args.max_step, torque_limit=args.torque_limit,
        max_steps_per_second=args.max_steps_per_second,
    )
    validation = cross_validate(run_, reference_for(run_, plant=plant, controller=controller))
    summary = validation.drake
    result = {
        **summary.as_dict(),
        "integrator": run_.integrator,
        "cross_validation": validation.as_dict(),
        "status": run_.status,
        "message": run_.message,
        "controller": controller.name,
        "plant": plant.name,
        "x0": list(args.x0),
        "duration": args.duration,
        "simulated_until": float(run_.t[-1]),
        "torque_limit": args.torque_limit,
        **getattr(controller, "extras", {}),
    }
    written = []
    if args.out is not None:
        written.append(write_run(run_, args.out, metadata={"x0": list(args.x0), **getattr(controller, "extras", {})}))
    if args.html is not None:
        from qtoolkit.sim.animation import write_run_html

        written.append(write_run_html(run_, plant.params, args.html))
    if args.plot is not None:
        from qtoolkit.studies.paper_runs.figures import plot_run

        written.append(plot_run(run_, summary, args.plot, title=_plot_title(result)))
    if args.json:
        print(json.dumps(result, indent=2, allow_nan=False))
    else:
        print(_readable(result, summary))
    for path in written:
        print(f"wrote {path}", file=sys.stderr)
    warning = _horizon_warning(summary, args.duration)
    if warning:
        print(f"warning: {warning}", file=sys.stderr)
    if run_.status != "ok":
        hint = "; --max-steps-per-second raises the allowance" if run_.extras.get("too_stiff") else ""
        raise ComputationFailed(run_.message + hint)
    return 0


def _readable(result: dict, summary) -> str:
    from qtoolkit.sim.metrics import UPRIGHT_BALL

    def vector(values) -> str:
        return "(" + ", ".join(f"{value:.6g}" for value in values) + ")"

    settings = f"{result['controller']}" + (f", angles {result['angles']}, gains {result['gains']}" if "angles" in result else "")
    lines = [
        f"controller: {settings}",
        f"plant: {result['plant']}; torque limit: "
        + (f"±{result['torque_limit']:g} N·m" if result["torque_limit"] else "none"),
        f"integrator: {result['integrator']}",
        f"x0 = {vector(result['x0'])} (paper coordinates), simulated {result['simulated_until']:g} of {result['duration']:g} s"
        + ("" if result["status"] == "ok" else f" — {result['status']}: {result['message']}"),
        f"final state {vector(result['final_state'])} (unwrapped), {vector(result['final_state_wrapped'])} (angles mod 2π)",
        f"converged: {'yes' if result['converged'] else 'no'} ({summary.criterion})",
        _outcome_line(summary.outcome),
        f"time to upright (enter and stay in the {UPRIGHT_BALL:g} ball): "
        + (f"{result['time_to_upright']:.3f} s" if result["time_to_upright"] is not None else "—"),
        f"peak |x3| = {result['peak_abs_x3']:.4g} rad/s, peak |x4| = {result['peak_abs_x4']:.4g} rad/s, "
        f"peak |u| = {result['peak_abs_u']:.4g} N·m, ∫u² dt = {result['integral_u_squared']:.4g} N²·m²·s",
        f"wrap crossings (x1 or x2 through an odd multiple of π): {result['wrap_crossings']}",
        f"cross-validation with solve_ivp: {result['cross_validation']['explanation']}",
    ]
    return "\n".join(lines)


def _outcome_line(outcome) -> str:
    """The outcome class, with its offset and holding torque or its approach clause."""
    described = outcome.describe()
    return f"outcome: {outcome.name}" + ("" if described == outcome.name else f" — {described}")


def _plot_title(result: dict) -> str:
    gains = ", ".join(f"{k:g}" for k in result.get("gains") or ())
    settings = f"{result['controller']}" + (f" ({result['angles']}, k = {gains})" if "angles" in result else "")
    limit = f", |u| ≤ {result['torque_limit']:g} N·m" if result["torque_limit"] else ""
    return (f"{settings} on {result['plant']}{limit}, x0 = ({', '.join(f'{v:.4g}' for v in result['x0'])}), "
            f"{result['simulated_until']:g} s")


def _horizon_warning(summary, duration: float) -> str:
    """One line when the run ended still approaching the upright: the horizon was too short, and
    the --duration that would show the arrival (from the outcome's estimate)."""
    from qtoolkit.sim.metrics import UPRIGHT_HOLD
    from qtoolkit.sim.simulation import MAX_DURATION

    approach = summary.outcome.approach
    if summary.outcome.name != "no_equilibrium" or approach is None or not approach.decaying:
        return ""
    text = f"the run is still approaching the upright at its end: --duration {duration:g} is too short"
    needed = approach.duration_to_show_arrival(hold=UPRIGHT_HOLD)
    if not math.isfinite(needed):
        return text + f" (its linearisation enters the {approach.ball:g} ball more than {MAX_DURATION:g} s later)"
    estimate = (f"estimated entry into the {approach.ball:g} ball at t ≈ {approach.estimated_entry_time:.3g} s, "
                f"then the {UPRIGHT_HOLD:g}-s hold")
    if needed > MAX_DURATION:
        return text + f"; the arrival needs more than the longest run, {MAX_DURATION:g} s ({estimate})"
    return text + f"; --duration {needed:g} would show the arrival ({estimate})"
