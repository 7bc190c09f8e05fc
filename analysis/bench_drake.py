"""Benchmark of Drake closed-loop runs: the toolkit's controllers against Drake's own C++ one.

    python analysis/bench_drake.py            # figures and ratios, readable
    python analysis/bench_drake.py --json     # the same as one JSON object

Measured in one run, on the paper's Table I acrobot (``AcrobotPlant``) from the paper's perturbed
hanging state (π, 0.1, −0.2, −0.3), runge_kutta3 at accuracy 1e-9, max step 10 ms: integrator
steps per wall second (*state-steps/s*: one trajectory, so one state per step) of

- the quotient law, unwrapped and wrapped (:class:`qtoolkit.control.quotient.QuotientControllerSpec`);
- the Spong re-implementation designed on Table I (:class:`qtoolkit.control.spong.SpongControllerSpec`);
- Drake's C++ ``AcrobotSpongController`` (:class:`qtoolkit.control.spong.DrakeSpongControllerSpec`);

each twice: the bare diagram (``Simulator.AdvanceTo``, no monitor, no logger: what the controller
system costs) and a full :func:`qtoolkit.sim.simulation.simulate_closed_loop` (loggers and the
per-step monitor that records the run's figures: what the toolkit's runs cost). The controllers
take different trajectories, hence different step counts: steps per second is the comparable
figure. Ratios are to Drake's C++ controller in the same run. Each figure is the best of
``--repeats`` timings (the machine is shared; the best is the least disturbed).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from qtoolkit.control.quotient import QuotientControllerSpec
from qtoolkit.control.spong import DrakeSpongControllerSpec, SpongControllerSpec
from qtoolkit.core.machine import cpu_model, load_average, speed_probe, vector_flags
from qtoolkit.core.params import AcrobotParams
from qtoolkit.paper.section4 import GAINS_AS_PRINTED, INITIAL_STATES_AS_PRINTED
from qtoolkit.robots.registry import plant_from_params
from qtoolkit.sim.diagram import build_closed_loop_diagram
from qtoolkit.sim.simulation import DEFAULT_ACCURACY, DEFAULT_INTEGRATOR, DEFAULT_MAX_STEP, simulate_closed_loop

#: The benchmark's start (the paper's second run) and horizon [s]: long enough for ~1e4 steps.
START = INITIAL_STATES_AS_PRINTED["swing-up from perturbed hanging"]
DURATION = 3.0


def _controllers(params: AcrobotParams) -> dict:
    return {
        "quotient_unwrapped": QuotientControllerSpec(params, GAINS_AS_PRINTED, angles="unwrapped"),
        "quotient_wrapped": QuotientControllerSpec(params, GAINS_AS_PRINTED, angles="wrapped"),
        "spong_reimplementation": SpongControllerSpec(params),
        "drake_cpp_spong": DrakeSpongControllerSpec(),
    }


def bare_run(plant, controller, *, duration: float) -> dict:
    """Integrator steps per wall second of the bare diagram (no monitor, no logger)."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

    built = build_closed_loop_diagram(plant=plant, controller=controller)
    context = built.create_context()
    built.set_paper_state(context, np.asarray(START, dtype=float))
    simulator = Simulator(built.diagram, context)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme=DEFAULT_INTEGRATOR, max_step_size=DEFAULT_MAX_STEP,
                                         accuracy=DEFAULT_ACCURACY, use_error_control=True), simulator)
    simulator.Initialize()
    started, started_cpu = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(duration)
    wall, cpu = time.perf_counter() - started, time.process_time() - started_cpu
    integrator = simulator.get_integrator()
    steps = int(integrator.get_num_steps_taken())
    return {"steps": steps, "derivative_evaluations": int(integrator.get_num_derivative_evaluations()),
            "wall_s": wall, "cpu_s": cpu, "state_steps_per_s": steps / wall, "state_steps_per_cpu_s": steps / cpu,
            "final_state": built.paper_state(context).tolist()}


def full_run(plant, controller, *, duration: float) -> dict:
    """Integrator steps per wall second of :func:`simulate_closed_loop` (its own timing of the integration)."""
    started_cpu = time.process_time()
    run = simulate_closed_loop(plant=plant, controller=controller, x0_paper=START, duration=duration)
    cpu = time.process_time() - started_cpu  # includes building the diagram (~1 ms)
    steps, wall = run.extras["integrator_steps"], run.extras["wall_time_s"]
    return {"steps": steps, "wall_s": wall, "cpu_s": cpu, "state_steps_per_s": steps / wall,
            "state_steps_per_cpu_s": steps / cpu, "status": run.status}


def _best(function, repeats: int) -> dict:
    timings = [function() for _ in range(repeats)]
    return max(timings, key=lambda figures: figures["state_steps_per_s"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--repeats", type=int, default=3, help="timings of each run, the best kept (default 3)")
    parser.add_argument("--duration", type=float, default=DURATION, help=f"simulated time [s] (default {DURATION:g})")
    args = parser.parse_args(argv)
    from importlib.metadata import version

    params = AcrobotParams.table1()
    plant = plant_from_params(params, name="table1")
    controllers = _controllers(params)
    load_before = load_average()
    for controller in controllers.values():  # warm-up: lambdify, LQR design, system construction
        bare_run(plant, controller, duration=0.05)
    results = {}
    for name, controller in controllers.items():
        results[name] = {
            "system": type(controller.make_system()).__name__,
            "bare": _best(lambda: bare_run(plant, controller, duration=args.duration), args.repeats),
            "simulate_closed_loop": _best(lambda: full_run(plant, controller, duration=args.duration), args.repeats),
        }
    load_after = load_average()
    for kind in ("bare", "simulate_closed_loop"):
        for clock in ("", "_cpu"):
            reference = results["drake_cpp_spong"][kind][f"state_steps_per{clock}_s"]
            for figures in results.values():
                figures[kind][f"ratio_to_drake_cpp{clock}"] = reference / figures[kind][f"state_steps_per{clock}_s"]
    output = {
        "runs": results, "start": list(START), "duration_s": args.duration, "integrator": DEFAULT_INTEGRATOR,
        "accuracy": DEFAULT_ACCURACY, "max_step_s": DEFAULT_MAX_STEP, "repeats": args.repeats,
        "machine": {"cpu": cpu_model(), "vector_flags": list(vector_flags()), "cores": os.cpu_count(),
                    "load_average_before": load_before, "load_average_after": load_after, "python": sys.version.split()[0],
                    "drake": version("drake"), "speed_probe_s": speed_probe()},
    }
    if args.json:
        print(json.dumps(output, indent=2))
        return 0
    machine = output["machine"]
    print(f"machine: {machine['cpu']}, {machine['cores']} cores, vector flags {' '.join(machine['vector_flags'])}; load average {load_before[0]:.2f} before, "
          f"{load_after[0]:.2f} after; Drake {machine['drake']}; speed probe {machine['speed_probe_s']:.3f} s "
          "(qtoolkit.core.machine.speed_probe)")
    print(f"Table I acrobot from {tuple(round(value, 3) for value in START)}, {args.duration:g} s, {DEFAULT_INTEGRATOR} "
          f"at {DEFAULT_ACCURACY:g}; integrator steps per wall second (best of {args.repeats}), "
          "and how many times faster Drake's C++ controller is:")
    for clock, label in (("", "per wall second"), ("_cpu", "per CPU second of this process (less disturbed by other load)")):
        print(f"  {label}:")
        print(f"    {'controller':24s} {'system':24s} {'bare diagram':>13s} {'ratio':>6s} {'simulate_closed_loop':>21s} "
              f"{'ratio':>6s}")
        for name, figures in results.items():
            bare, full = figures["bare"], figures["simulate_closed_loop"]
            print(f"    {name:24s} {figures['system'][:24]:24s} {bare[f'state_steps_per{clock}_s']:13.4g} "
                  f"{bare[f'ratio_to_drake_cpp{clock}']:6.2f} {full[f'state_steps_per{clock}_s']:21.4g} "
                  f"{full[f'ratio_to_drake_cpp{clock}']:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
