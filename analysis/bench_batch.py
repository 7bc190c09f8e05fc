"""Benchmark of the batch closed-loop simulator against numpy, scipy and Drake, on this machine.

    python analysis/bench_batch.py            # figures and ratios, readable
    python analysis/bench_batch.py --json     # the same as one JSON object

Measured in one run: closed-loop RK4 state-steps per second of the batch simulator (continuous
control, both cores, early stops off) for the quotient law in both angle treatments and for the
Spong controller; of a plain numpy-vectorised RK4 of the same law (the controller's
``torque_paper`` + ``AcrobotModel.xdot``, 4096 states at once), whose ratio to the kernel is the
figure that carries between machines (both scale with the processor); of scipy ``solve_ivp``
per trajectory (``qtoolkit.sim.reference``, DOP853, rtol = atol = 1e-10) and of the Drake
diagram per trajectory (``qtoolkit.sim.simulation``, runge_kutta3, accuracy 1e-9). The two
adaptive integrators take their own steps, so their figure is *RK4-equivalent*: simulated
seconds per wall second divided by the batch step (how fast they cover the same simulated time).
Last, the wall time of a 100 × 100 domain-of-attraction map over 30 s at the justified step,
early stops on. Compilation is excluded (a warm-up call first; the compiled code is cached);
each kernel figure is the best of ``--repeats`` timings (the least disturbed by other load).
The machine (``lscpu``'s model, its vector units, the kernel's lane width and fastmath flags)
and the load average are printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from qtoolkit.control.registry import ControllerChoice, make_controller
from qtoolkit.core.machine import cpu_model, load_average, speed_probe, vector_flags
from qtoolkit.core.numerics import rk4_steps
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.sampling import sample_paper_states
from qtoolkit.paper.section4 import GAINS_AS_PRINTED
from qtoolkit.studies.batch.doa import StateSlice, doa_map
from qtoolkit.core.processes import available_cores
from qtoolkit.studies.batch import codegen
from qtoolkit.studies.batch.simulator import IntegrationSettings, choice_problem, simulate
from qtoolkit.studies.batch.study import DEFAULT_STEP, default_settings


#: Seeds of the benchmark's initial states (batch runs, single trajectories): fixed, so that every
#: run of the benchmark times the same work.
BATCH_SEED = 1
TRAJECTORY_SEED = 2


def _initial_states(count: int, seed: int) -> np.ndarray:
    """Angles uniform over the circle, at rest."""
    return sample_paper_states(count, seed=seed, rate_scale=0.0, rates="uniform")[0]


def bench_batch(params: AcrobotParams, *, runs: int, duration: float, controller: ControllerChoice,
                repeats: int) -> dict:
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=duration, settle_ball=0.0, hold=0.0)
    problem = choice_problem(controller, design=params, initial_states=_initial_states(runs, BATCH_SEED),
                             settings=settings)
    simulate(problem.subset(0, 8))  # compile or load from the cache
    walls = []
    for _ in range(repeats):
        started = time.perf_counter()
        result = simulate(problem)
        walls.append(time.perf_counter() - started)
    wall = min(walls)
    return {"state_steps": result.state_steps, "wall_s": wall, "state_steps_per_s": result.state_steps / wall}


def bench_numpy(params: AcrobotParams, *, runs: int, steps: int, controller: ControllerChoice, repeats: int) -> dict:
    """The same law and model, RK4 in plain numpy over all runs at once (no kernel); the best of
    ``repeats`` timings from the same start, as for the kernel."""
    from qtoolkit.model.dynamics import AcrobotModel

    law = make_controller(controller, params)
    model = AcrobotModel(params)
    start = _initial_states(runs, BATCH_SEED)
    h = DEFAULT_STEP

    def rates(state):
        return model.xdot(state, law.torque_paper(state))

    rates(start[:4])
    walls = []
    for _ in range(repeats):
        started = time.perf_counter()
        rk4_steps(rates, start, step=h, steps=steps)
        walls.append(time.perf_counter() - started)
    wall = min(walls)
    return {"state_steps": runs * steps, "wall_s": wall, "state_steps_per_s": runs * steps / wall}


def bench_trajectories(kind: str, params: AcrobotParams, *, count: int, duration: float) -> dict:
    from qtoolkit.control.quotient import QuotientControllerSpec

    controller = QuotientControllerSpec(params, GAINS_AS_PRINTED, angles="unwrapped")
    states = _initial_states(count, TRAJECTORY_SEED)
    if kind == "scipy":
        from qtoolkit.sim.reference import integrate_reference

        def one(x0):
            return integrate_reference(params=params, controller=controller, x0_paper=x0, duration=duration)
    else:
        from qtoolkit.robots.registry import plant_from_params
        from qtoolkit.sim.simulation import simulate_closed_loop

        plant = plant_from_params(params, name="table1")

        def one(x0):
            return simulate_closed_loop(plant=plant, controller=controller, x0_paper=x0, duration=duration)

    one(states[0])  # warm-up (lambdify, diagram classes)
    started = time.perf_counter()
    simulated = 0.0
    for x0 in states:
        run = one(x0)
        simulated += float(run.t[-1] - run.t[0])
    wall = time.perf_counter() - started
    return {"trajectories": count, "simulated_s": simulated, "wall_s": wall,
            "state_steps_per_s": simulated / DEFAULT_STEP / wall}


def bench_doa(params: AcrobotParams) -> dict:
    controller = ControllerChoice.quotient("unwrapped", GAINS_AS_PRINTED)
    settings = default_settings()
    doa_map(controller=controller, state_slice=StateSlice.angles(2), params=params, settings=settings, halving_cells=0)
    started = time.perf_counter()
    # The map alone (its step check, 3 × up to 900 more runs, is measured by the report, not here).
    result = doa_map(controller=controller, state_slice=StateSlice.angles(100), params=params, settings=settings,
                     halving_cells=0)
    wall = time.perf_counter() - started
    return {"wall_s": wall, "simulation_wall_s": result.wall_seconds, "fraction": result.fraction,
            "state_steps": result.result.state_steps, "equilibria": len(result.equilibria)}


#: The kernel variants measured, each against numpy's evaluation of the same law.
CONTROLLERS = {
    "quotient_unwrapped": ControllerChoice.quotient("unwrapped", GAINS_AS_PRINTED),
    "quotient_wrapped": ControllerChoice.quotient("wrapped", GAINS_AS_PRINTED),
    "spong": ControllerChoice.spong(),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--runs", type=int, default=4096, help="runs of the batch measurement (default 4096)")
    parser.add_argument("--repeats", type=int, default=3, help="timings of each kernel figure, the best kept (default 3)")
    args = parser.parse_args(argv)
    if args.runs < 8 or args.repeats < 1:
        parser.error("--runs must be at least 8 and --repeats at least 1")
    import numba

    params = AcrobotParams.table1()
    load_before = load_average()
    kernels = {}
    for name, controller in CONTROLLERS.items():
        batch = bench_batch(params, runs=args.runs, duration=3.0, controller=controller, repeats=args.repeats)
        numpy_figures = bench_numpy(params, runs=args.runs, steps=20, controller=controller, repeats=args.repeats)
        kernels[name] = {"batch_state_steps_per_s": batch["state_steps_per_s"],
                         "numpy_state_steps_per_s": numpy_figures["state_steps_per_s"],
                         "ratio_to_numpy": batch["state_steps_per_s"] / numpy_figures["state_steps_per_s"]}
    scipy_figures = bench_trajectories("scipy", params, count=3, duration=3.0)
    drake_figures = bench_trajectories("drake", params, count=3, duration=3.0)
    doa = bench_doa(params)
    load_after = load_average()
    main_kernel = kernels["quotient_unwrapped"]
    figures = {
        "kernels": kernels,
        "batch_state_steps_per_s": main_kernel["batch_state_steps_per_s"],
        "numpy_state_steps_per_s": main_kernel["numpy_state_steps_per_s"],
        "scipy_state_steps_per_s": scipy_figures["state_steps_per_s"],
        "drake_state_steps_per_s": drake_figures["state_steps_per_s"],
        "doa_100x100_wall_s": doa["wall_s"],
        "doa_100x100_simulation_wall_s": doa["simulation_wall_s"],
        "doa_100x100_fraction": doa["fraction"],
        "doa_100x100_state_steps": doa["state_steps"],
        "step_s": DEFAULT_STEP,
        "kernel": {"lanes": codegen.host_lanes(), "fastmath": list(codegen.KERNEL_FASTMATH),
                   "llvm_vector_features": list(codegen.host_vector_features())},
        "machine": {"lscpu_model": cpu_model(), "vector_flags": list(vector_flags()), "cores": os.cpu_count(),
                    "threads": available_cores(), "load_average_before": load_before, "load_average_after": load_after,
                    "python": sys.version.split()[0], "numba": numba.__version__, "speed_probe_s": speed_probe()},
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    machine, kernel = figures["machine"], figures["kernel"]
    print(f"machine: {machine['lscpu_model']}, {machine['cores']} cores, {machine['threads']} kernel threads; vector "
          f"units {' '.join(machine['vector_flags']) or 'none named'}; load average {load_before[0]:.2f} before, "
          f"{load_after[0]:.2f} after; speed probe {machine['speed_probe_s']:.3f} s (qtoolkit.core.machine.speed_probe)")
    print(f"kernel: {kernel['lanes']} lanes, fastmath {', '.join(kernel['fastmath'])}; RK4 step {DEFAULT_STEP:g} s, "
          f"best of {args.repeats}")
    print("state-steps per second, and the kernel's ratio to numpy's RK4 of the same law:")
    for name, values in kernels.items():
        print(f"  {name:20s} kernel {values['batch_state_steps_per_s']:10.4g}   numpy "
              f"{values['numpy_state_steps_per_s']:10.4g}   ratio {values['ratio_to_numpy']:6.1f}")
    base = figures["batch_state_steps_per_s"]
    for key, label in (("scipy_state_steps_per_s", "scipy solve_ivp per trajectory (RK4-equivalent)"),
                       ("drake_state_steps_per_s", "Drake diagram per trajectory (RK4-equivalent)")):
        print(f"  {label:52s} {figures[key]:12.4g}   kernel (unwrapped) / this {base / figures[key]:10.1f}")
    print(f"100 × 100 DoA map over 30 s: {doa['wall_s']:.1f} s wall ({doa['simulation_wall_s']:.1f} s simulating, "
          f"{doa['state_steps']:.3g} state-steps, {100 * doa['fraction']:.1f} % swing up)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
