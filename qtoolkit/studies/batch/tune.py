r"""Gain tuning: the trade-off between peak torque, peak velocity and time to upright, and saturation.

The gain search (:func:`run_gain_search`) samples k1…k4 log-uniformly over stated ranges (seeded;
the paper's k = (10, 1, 1, 1) is always sample 0), keeps the sets whose closed loop linearised
at the upright is asymptotically stable, simulates each from the hanging state (π, 0, 0, 0) in
one batch (the gains are a batch dimension) and keeps those that swing up. Among them the Pareto
front of (peak |u|, peak max(|x3|, |x4|), time to upright) — all three minimised — is the
trade-off; a few sets are chosen from it (the extreme of each objective and a balanced one) and,
with the set of largest domain of attraction among sampled feasible sets, compared with the
paper's gains on the (x1, x2) map at rest.

Linearised eigenvalues: the Jacobian of F(x) = f(x) + g(x) u(x) at x = 0 by complex-step
differentiation (J e_j = Im F(i h e_j)/h with h = 1e-30: no subtraction, exact to rounding) of the
symbolic law (:func:`qtoolkit.method.backward.raw_law`, which numpy evaluates on complex numbers) and
plant (:func:`qtoolkit.model.derivation.derive_physical`), vectorised over the gain sets. Four
eigenvalues near −1 form a nearly defective cluster, so they are known only to ~√ε; stability
needs only their sign, which is far from in doubt for the sets kept.

The saturation study (:func:`run_saturation_study`) runs the paper's three initial states
(:data:`qtoolkit.paper.section4.INITIAL_STATES_AS_PRINTED`) against a list of torque limits for
the quotient law (both treatments) and the Spong controller. The limit is the actuator's: it
clips whatever the controller asks (Spong's own ±20 N·m bound stays part of its design).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.doa import (
    PAPER_GAINS,
    ControllerChoice,
    StateSlice,
    default_settings,
    doa_map,
)
from qtoolkit.studies.batch.simulator import (
    IntegrationSettings,
    make_problem,
    plant_parameter_row,
    quotient_controller_parameters,
)
from qtoolkit.core.verdicts import ClaimCheck
from qtoolkit.studies.batch.study import Progress, announce, bars_enabled, check_grid_size, check_range
from qtoolkit.core.conventions import PAPER_HANGING
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams

#: Default sampling ranges of k1…k4 (log-uniform), around the paper's (10, 1, 1, 1).
DEFAULT_GAIN_RANGES: tuple[tuple[float, float], ...] = ((0.5, 50.0), (0.1, 10.0), (0.1, 10.0), (0.1, 10.0))
OBJECTIVES = ("peak_torque", "peak_velocity", "time_to_upright")
OBJECTIVE_LABELS = {"peak_torque": "peak |u| [N·m]", "peak_velocity": "peak max(|x3|, |x4|) [rad/s]",
                    "time_to_upright": "time to upright [s]"}
#: Torque limits of the saturation study [N·m] (inf: none).
DEFAULT_TORQUE_LIMITS = (5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5, np.inf)
COMPLEX_STEP = 1e-30


@lru_cache(maxsize=None)
def _complex_fields():
    import sympy as sp

    from qtoolkit.core import notation

    from qtoolkit.model import derivation
    from qtoolkit.method.backward import raw_law

    symbolic = derivation.derive_physical()
    plant = sp.lambdify((*notation.STATE, notation.u, *derivation.PHYSICAL_PARAMETERS),
                        list(symbolic.f + symbolic.g * notation.u), modules="numpy", cse=True)
    return raw_law("unwrapped"), plant


def upright_jacobian(
    params: AcrobotParams, gains: NDArray[np.float64], *, plant: AcrobotParams | None = None
) -> NDArray[np.float64]:
    """∂F/∂x at the upright for gain sets (m, 4), shape (m, 4, 4), by complex-step differentiation.

    The law is designed on ``params``; the plant is ``plant`` (default the same model). The exact
    route of :func:`qtoolkit.checks.eigenvalues.analytic_jacobian` (rational arithmetic) costs ~0.5 s per gain
    set on this machine; this one ~1 ms, and a test checks that both give the same matrix.
    """
    from qtoolkit.model import derivation

    gains = np.asarray(gains, dtype=float).reshape(-1, 4)
    law, plant_field = _complex_fields()
    count = len(gains)
    constants = params.lumped_constants()
    physical = [getattr(plant or params, str(symbol)) for symbol in derivation.PHYSICAL_PARAMETERS]
    jacobian = np.zeros((count, 4, 4))
    for column in range(4):
        state = [np.zeros(count, complex) for _ in range(4)]
        state[column] = state[column] + 1j * COMPLEX_STEP
        torque = law(*state, *gains.T, *constants, params.g)
        rates = plant_field(*state, torque, *physical)
        for row in range(4):
            jacobian[:, row, column] = np.broadcast_to(np.imag(rates[row]), (count,)) / COMPLEX_STEP
    return jacobian


def upright_eigenvalues(
    params: AcrobotParams, gains: NDArray[np.float64], *, plant: AcrobotParams | None = None
) -> NDArray[np.complex128]:
    """Eigenvalues of :func:`upright_jacobian`, shape (m, 4).

    Both angle treatments have the same linearisation (the ζ branches agree near x2 = 0).
    """
    return np.linalg.eigvals(upright_jacobian(params, gains, plant=plant))


def sample_gains(count: int, *, seed: int, ranges=DEFAULT_GAIN_RANGES) -> NDArray[np.float64]:
    """``count`` gain sets: the paper's first, then log-uniform draws over ``ranges`` (seeded)."""
    count = check_grid_size("number of gain samples", count)
    if len(ranges) != 4:
        raise InputError("gain ranges must be four (low, high) pairs")
    bounds = [check_range(f"range of k{index + 1}", *pair) for index, pair in enumerate(ranges)]
    if any(low <= 0 for low, _ in bounds):
        raise InputError("gain ranges must be positive (the gains are sampled log-uniformly)")
    rng = np.random.default_rng(seed)
    low = np.log([pair[0] for pair in bounds])
    high = np.log([pair[1] for pair in bounds])
    draws = np.exp(rng.uniform(low, high, size=(count - 1, 4)))
    return np.vstack([np.asarray(PAPER_GAINS)[None, :], draws])


def pareto_front(objectives: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Non-dominated rows of (n, m) objectives, all minimised (no other row ≤ everywhere, < somewhere)."""
    objectives = np.asarray(objectives, dtype=float)
    front = np.ones(len(objectives), bool)
    for index, row in enumerate(objectives):
        dominated = np.all(objectives <= row, axis=1) & np.any(objectives < row, axis=1)
        front[index] = not dominated.any()
    return front


@dataclass(frozen=True)
class ChosenGains:
    """A gain set chosen from the search and why, with its domain-of-attraction fraction."""

    name: str
    gains: tuple[float, float, float, float]
    reason: str
    peak_torque: float
    peak_velocity: float
    time_to_upright: float
    doa_fraction: float = float("nan")

    def as_dict(self) -> dict:
        return {"name": self.name, "gains": list(self.gains), "reason": self.reason, "peak_torque": self.peak_torque,
                "peak_velocity": self.peak_velocity, "time_to_upright": self.time_to_upright,
                "doa_fraction": self.doa_fraction}


@dataclass(frozen=True)
class GainSearch:
    """Every sampled gain set with its eigenvalues, outcome and objectives.

    Attributes
    ----------
    gains : (n, 4)
    eigenvalues : (n, 4) complex
    stable : (n,) — all linearised eigenvalues with negative real part
    swung_up : (n,) — stable and converged from the hanging state (unstable sets are not simulated)
    peak_torque, peak_velocity, time_to_upright : (n,) (NaN where not simulated / not converged)
    pareto : (n,) — on the front of the feasible (stable and swung-up) sets
    chosen : the chosen sets (the paper's first), with DoA fractions
    """

    angles: str
    gains: NDArray[np.float64]
    eigenvalues: NDArray[np.complex128]
    stable: NDArray[np.bool_]
    swung_up: NDArray[np.bool_]
    peak_torque: NDArray[np.float64]
    peak_velocity: NDArray[np.float64]
    time_to_upright: NDArray[np.float64]
    pareto: NDArray[np.bool_]
    chosen: tuple[ChosenGains, ...]
    doa_grid: int
    ranges: tuple[tuple[float, float], ...]
    seed: int
    criterion: str

    @property
    def feasible(self) -> NDArray[np.bool_]:
        return self.stable & self.swung_up

    def objectives(self) -> NDArray[np.float64]:
        return np.column_stack([self.peak_torque, self.peak_velocity, self.time_to_upright])

    def pareto_rows(self) -> list[tuple[str, ...]]:
        """The front, sorted by peak torque: gains and the three objectives."""
        indices = np.flatnonzero(self.pareto)
        indices = indices[np.argsort(self.peak_torque[indices])]
        return [
            (", ".join(f"{k:.3g}" for k in self.gains[i]), f"{self.peak_torque[i]:.4g}", f"{self.peak_velocity[i]:.4g}",
             f"{self.time_to_upright[i]:.3f}", "paper" if i == 0 else "")
            for i in indices
        ]

    PARETO_HEADER = ("k1, k2, k3, k4", "peak |u| [N·m]", "peak velocity [rad/s]", "time to upright [s]", "")

    def chosen_rows(self) -> list[tuple[str, ...]]:
        return [
            (c.name, ", ".join(f"{k:.3g}" for k in c.gains), f"{c.peak_torque:.4g}", f"{c.peak_velocity:.4g}",
             f"{c.time_to_upright:.3f}", f"{c.doa_fraction:.4f}", c.reason)
            for c in self.chosen
        ]

    CHOSEN_HEADER = ("set", "k1, k2, k3, k4", "peak |u| [N·m]", "peak velocity [rad/s]", "time to upright [s]",
                     "DoA fraction", "why")

    def summary_rows(self) -> list[tuple[str, str]]:
        return [
            ("gain sets sampled", f"{len(self.gains)} (seed {self.seed}; k_i log-uniform over "
                                  + ", ".join(f"[{a:g}, {b:g}]" for a, b in self.ranges) + ")"),
            ("linearised-stable", f"{int(self.stable.sum())}"),
            ("stable and swing up from (π, 0, 0, 0)", f"{int(self.feasible.sum())}"),
            ("on the Pareto front", f"{int(self.pareto.sum())}"),
            ("treatment", self.angles),
            ("criterion", self.criterion),
        ]

    def figure(self):
        """Peak torque vs peak velocity, coloured by time to upright; the front and the chosen sets marked."""
        from matplotlib.figure import Figure

        figure = Figure(figsize=(6.6, 4.8))
        axes = figure.subplots()
        feasible = self.feasible
        if not feasible.any():
            axes.text(0.5, 0.5, f"none of the {len(self.gains)} gain sets swings up from (π, 0, 0, 0)",
                      ha="center", va="center", transform=axes.transAxes)
            axes.set_xlabel(OBJECTIVE_LABELS["peak_torque"])
            axes.set_ylabel(OBJECTIVE_LABELS["peak_velocity"])
            return figure
        scatter = axes.scatter(self.peak_torque[feasible], self.peak_velocity[feasible], c=self.time_to_upright[feasible],
                               s=14, cmap="viridis", label="stable, swings up")
        axes.scatter(self.peak_torque[self.pareto], self.peak_velocity[self.pareto], s=46, facecolors="none",
                     edgecolors="#c62828", linewidths=1.0, label="Pareto front (3 objectives)")
        for chosen in self.chosen:
            axes.plot(chosen.peak_torque, chosen.peak_velocity, marker="*" if chosen.name == "paper" else "D",
                      color="black", markersize=9 if chosen.name == "paper" else 5)
            axes.annotate(chosen.name, (chosen.peak_torque, chosen.peak_velocity), textcoords="offset points",
                          xytext=(5, 4), fontsize=7)
        axes.set_xscale("log")
        axes.set_yscale("log")
        axes.set_xlabel(OBJECTIVE_LABELS["peak_torque"])
        axes.set_ylabel(OBJECTIVE_LABELS["peak_velocity"])
        axes.set_title(f"gain search from (π, 0, 0, 0), {self.angles} treatment", fontsize=9)
        colourbar = figure.colorbar(scatter, ax=axes)
        colourbar.set_label(OBJECTIVE_LABELS["time_to_upright"])
        axes.legend(fontsize=7, loc="upper left")
        axes.grid(True, which="both", linewidth=0.3)
        figure.tight_layout()
        return figure

    def doa_figure(self):
        """Domain-of-attraction fraction of each chosen set."""
        from matplotlib.figure import Figure

        figure = Figure(figsize=(6.0, 3.2))
        axes = figure.subplots()
        names = [c.name for c in self.chosen]
        values = [100 * c.doa_fraction for c in self.chosen]
        colours = ["#616161" if name == "paper" else "#1f4e9c" for name in names]
        axes.bar(names, values, color=colours)
        for index, value in enumerate(values):
            axes.text(index, value, f"{value:.1f}", ha="center", va="bottom", fontsize=7)
        axes.set_ylabel(f"swings up [% of (x1, x2) box, {self.doa_grid}²]")
        axes.set_ylim(0, 105)
        axes.tick_params(axis="x", labelsize=7, rotation=15)
        axes.set_title(f"domain of attraction at rest, {self.angles} treatment", fontsize=9)
        figure.tight_layout()
        return figure

    def arrays(self) -> dict[str, NDArray]:
        return {
            "gains": self.gains, "eigenvalues": self.eigenvalues, "stable": self.stable, "swung_up": self.swung_up,
            "peak_torque": self.peak_torque, "peak_velocity": self.peak_velocity,
            "time_to_upright": self.time_to_upright, "pareto": self.pareto,
            "chosen_gains": np.array([c.gains for c in self.chosen]),
            "chosen_doa_fraction": np.array([c.doa_fraction for c in self.chosen]),
        }

    def as_dict(self) -> dict:
        return {
            "angles": self.angles,
            "samples": int(len(self.gains)),
            "stable": int(self.stable.sum()),
            "feasible": int(self.feasible.sum()),
            "pareto": [
                {"gains": self.gains[i].tolist(), "peak_torque": float(self.peak_torque[i]),
                 "peak_velocity": float(self.peak_velocity[i]), "time_to_upright": float(self.time_to_upright[i])}
                for i in np.flatnonzero(self.pareto)
            ],
            "chosen": [c.as_dict() for c in self.chosen],
            "criterion": self.criterion,
        }


def _choose(pareto: NDArray[np.bool_], objectives: NDArray[np.float64]) -> list[tuple[str, int, str]]:
    """(name, index, reason) of the chosen sets: the paper, each objective's best, a balanced one."""
    chosen = [("paper", 0, "the paper's gains (Sec. IV)")]
    front = np.flatnonzero(pareto)
    if len(front) == 0:
        return chosen
    for column, (name, label) in enumerate((("low torque", "lowest peak |u|"), ("low velocity", "lowest peak velocity"),
                                            ("fast", "shortest time to upright"))):
        best = front[np.argmin(objectives[front, column])]
        chosen.append((name, int(best), f"{label} on the front"))
    # Balanced: the smallest sum of log-objectives normalised to [0, 1] over the front.
    logs = np.log(objectives[front])
    span = np.ptp(logs, axis=0)
    normalised = (logs - logs.min(axis=0)) / np.where(span > 0, span, 1.0)
    best = front[np.argmin(normalised.sum(axis=1))]
    chosen.append(("balanced", int(best), "smallest sum of normalised log-objectives on the front"))
    unique, seen = [], set()
    for name, index, reason in chosen:
        if index in seen and name != "paper":
            continue
        seen.add(index)
        unique.append((name, index, reason))
    return unique


def run_gain_search(
    *,
    samples: int,
    seed: int,
    angles: str = "unwrapped",
    ranges=DEFAULT_GAIN_RANGES,
    params: AcrobotParams | None = None,
    settings: IntegrationSettings | None = None,
    doa_grid: int = 30,
    doa_candidates: int = 16,
    doa_screen_grid: int = 12,
    runner: Runner | None = None,
    progress: Progress = False,
) -> GainSearch:
    """Sample gains, filter by linear stability, simulate from hanging, find the front, compare DoAs.

    ``doa_candidates`` other feasible sets (a seeded random order) are screened on a
    ``doa_screen_grid``² map; the widest joins the chosen sets, all of which are then measured on a
    ``doa_grid``² map.
    """
    params = params or AcrobotParams.table1()
    settings = settings or default_settings()
    check_grid_size("DoA grid", doa_grid)
    check_grid_size("DoA screening grid", doa_screen_grid)
    check_grid_size("DoA candidates", doa_candidates)
    gains = sample_gains(samples, seed=seed, ranges=ranges)
    own_runner = runner is None
    runner = runner or Runner(progress=bars_enabled(progress))
    try:
        announce(progress, f"gain search: eigenvalues of {len(gains)} gain sets")
        eigenvalues = upright_eigenvalues(params, gains)
        stable = np.all(eigenvalues.real < 0, axis=1)
        count = len(gains)
        peak_torque = np.full(count, np.nan)
        peak_velocity = np.full(count, np.nan)
        time_to_upright = np.full(count, np.nan)
        swung_up = np.zeros(count, bool)
        indices = np.flatnonzero(stable)
        if len(indices):
            announce(progress, f"gain search: {len(indices)} stable sets from the hanging state")
            problem = make_problem(
                family=f"quotient_{angles}", initial_states=PAPER_HANGING, plant_parameters=plant_parameter_row(params),
                controller_parameters=quotient_controller_parameters(params, gains[indices]), settings=settings,
            )
            result = runner.run(problem, description="gain sets")
            swung_up[indices] = result.converged
            converged = result.converged
            peak_torque[indices] = np.where(converged, result.peak_torque, np.nan)
            peak_velocity[indices] = np.where(converged, result.peak_velocity, np.nan)
            time_to_upright[indices] = result.time_to_upright
        feasible = stable & swung_up
        objectives = np.column_stack([peak_torque, peak_velocity, time_to_upright])
        pareto = np.zeros(count, bool)
        if feasible.any():
            pareto[np.flatnonzero(feasible)] = pareto_front(objectives[feasible])
        picks = _choose(pareto, objectives)
        # DoA screening: other feasible sets (seeded order) on a coarse map; the widest joins the picks.
        picked = {index for _, index, _ in picks}
        others = [int(i) for i in np.random.default_rng(seed + 1).permutation(np.flatnonzero(feasible)) if i not in picked]
        screened = {}
        for index in others[:doa_candidates]:
            controller = ControllerChoice.quotient(angles, gains[index])
            screened[index] = doa_map(controller=controller, state_slice=StateSlice.angles(doa_screen_grid),
                                      params=params, settings=settings, runner=runner, find_equilibria=False,
                                      description=f"DoA screen {index}").fraction
        if screened:
            widest = max(screened, key=lambda index: (screened[index], -index))
            picks.append(("wide DoA", widest,
                          f"largest DoA on a {doa_screen_grid}² screen of {len(screened)} other feasible sets"))
        chosen = []
        for name, index, reason in picks:
            announce(progress, f"gain search: DoA of the {name!r} set on a {doa_grid}×{doa_grid} map")
            controller = ControllerChoice.quotient(angles, gains[index])
            fraction = doa_map(controller=controller, state_slice=StateSlice.angles(doa_grid), params=params,
                               settings=settings, runner=runner, find_equilibria=False,
                               description=f"DoA {name}").fraction
            chosen.append(ChosenGains(
                name=name, gains=tuple(float(k) for k in gains[index]), reason=reason,
                peak_torque=float(peak_torque[index]), peak_velocity=float(peak_velocity[index]),
                time_to_upright=float(time_to_upright[index]), doa_fraction=fraction,
            ))
    finally:
        if own_runner:
            runner.close()
    return GainSearch(
        angles=angles, gains=gains, eigenvalues=eigenvalues, stable=stable, swung_up=swung_up,
        peak_torque=peak_torque, peak_velocity=peak_velocity, time_to_upright=time_to_upright, pareto=pareto,
        chosen=tuple(chosen), doa_grid=doa_grid, ranges=tuple(tuple(pair) for pair in ranges), seed=seed,
        criterion=settings.criterion(),
    )


@dataclass(frozen=True)
class SaturationStudy:
    """Success of each controller from each initial state against the torque limit.

    ``success[c, s, l]`` for controller c, initial state s, limit l.
    """

    controllers: tuple[ControllerChoice, ...]
    initial_states: tuple[tuple[str, tuple[float, ...]], ...]
    limits: NDArray[np.float64]
    success: NDArray[np.bool_]
    time_to_upright: NDArray[np.float64]
    criterion: str

    def smallest_limit(self) -> NDArray[np.float64]:
        """Per (controller, state): the smallest limit from which every larger one succeeds (NaN: none)."""
        out = np.full(self.success.shape[:2], np.nan)
        order = np.argsort(self.limits)
        for c in range(self.success.shape[0]):
            for s in range(self.success.shape[1]):
                ok = self.success[c, s, order]
                if ok[-1]:
                    last_failure = np.flatnonzero(~ok)
                    out[c, s] = self.limits[order][last_failure[-1] + 1] if len(last_failure) else self.limits[order][0]
        return out

    def rows(self) -> list[tuple[str, ...]]:
        """One row per (controller, initial state): ✓/✗ per limit, then the smallest sufficient limit."""
        smallest = self.smallest_limit()
        rows = []
        for c, controller in enumerate(self.controllers):
            for s, (name, _) in enumerate(self.initial_states):
                marks = ["yes" if value else "no" for value in self.success[c, s]]
                limit = smallest[c, s]
                rows.append((controller.label, name, *marks, "none" if np.isnan(limit) else _limit_text(limit)))
        return rows

    def header(self) -> tuple[str, ...]:
        return ("controller", "initial state", *(_limit_text(limit) for limit in self.limits), "smallest sufficient")

    COMPACT_HEADER = ("controller", "initial state", "torque limits [N·m] that swing up", "smallest sufficient")

    def compact_rows(self) -> list[tuple[str, ...]]:
        """One row per (controller, state) with the limits that succeed listed (for narrow pages)."""
        smallest = self.smallest_limit()
        order = np.argsort(self.limits)
        rows = []
        for c, controller in enumerate(self.controllers):
            for s, (name, _) in enumerate(self.initial_states):
                good = [_limit_text(limit) for limit, ok in zip(self.limits[order], self.success[c, s, order]) if ok]
                limit = smallest[c, s]
                rows.append((controller.label, name, ", ".join(good) if good else "none",
                             "none" if np.isnan(limit) else _limit_text(limit)))
        return rows

    def summary_rows(self) -> list[tuple[str, ...]]:
        return self.rows()

    def figure(self):
        """Success (filled) or failure (open) per limit, one line per controller and initial state."""
        from matplotlib.figure import Figure

        figure = Figure(figsize=(7.0, 3.8))
        axes = figure.subplots()
        bounded = self.limits[np.isfinite(self.limits)]
        finite = np.where(np.isfinite(self.limits), self.limits, bounded.max() * 4 if len(bounded) else 1.0)
        labels = []
        row = 0
        for c, controller in enumerate(self.controllers):
            for s, (name, _) in enumerate(self.initial_states):
                ok = self.success[c, s]
                axes.scatter(finite[ok], np.full(ok.sum(), row), marker="o", color="#2e7d32", s=22)
                axes.scatter(finite[~ok], np.full((~ok).sum(), row), marker="o", facecolors="none",
                             edgecolors="#c62828", s=22)
                labels.append(f"{controller.label.split(' (')[0]} {controller.angles or ''} — {name}")
                row += 1
        axes.set_yticks(range(row))
        axes.set_yticklabels(labels, fontsize=6)
        axes.set_xscale("log")
        axes.set_xlabel("torque limit [N·m] (rightmost column: no limit)")
        axes.set_title("swing-up under a torque limit (filled: succeeds, open: fails)", fontsize=9)
        axes.grid(True, axis="x", which="both", linewidth=0.3)
        figure.tight_layout()
        return figure

    def arrays(self) -> dict[str, NDArray]:
        return {"limits": self.limits, "success": self.success, "time_to_upright": self.time_to_upright,
                "initial_states": np.array([state for _, state in self.initial_states])}

    def as_dict(self) -> dict:
        smallest = self.smallest_limit()
        return {
            "limits": [None if not np.isfinite(v) else float(v) for v in self.limits],
            "criterion": self.criterion,
            "rows": [
                {"controller": controller.label, "initial_state": name,
                 "success": self.success[c, s].tolist(),
                 "smallest_sufficient_limit": None if np.isnan(smallest[c, s]) else
                 (None if not np.isfinite(smallest[c, s]) else float(smallest[c, s]))}
                for c, controller in enumerate(self.controllers) for s, (name, _) in enumerate(self.initial_states)
            ],
        }


def _limit_text(limit: float) -> str:
    return "none" if not np.isfinite(limit) else f"{limit:g}"


def run_saturation_study(
    *,
    limits=DEFAULT_TORQUE_LIMITS,
    controllers: tuple[ControllerChoice, ...] | None = None,
    params: AcrobotParams | None = None,
    settings: IntegrationSettings | None = None,
    runner: Runner | None = None,
    progress: Progress = False,
) -> SaturationStudy:
    """The paper's three initial states × ``limits`` for each controller (one batch per controller)."""
    from qtoolkit.paper.section4 import INITIAL_STATES_AS_PRINTED

    params = params or AcrobotParams.table1()
    settings = settings or default_settings()
    limits = np.asarray(limits, dtype=float).reshape(-1)
    if len(limits) == 0 or np.any(np.isnan(limits)) or np.any(limits <= 0):
        raise InputError("torque limits must be a non-empty list of positive numbers (inf for none)")
    controllers = controllers or (ControllerChoice.quotient("unwrapped"), ControllerChoice.quotient("wrapped"),
                                  ControllerChoice.spong())
    states = tuple((name, tuple(state)) for name, state in INITIAL_STATES_AS_PRINTED.items())
    own_runner = runner is None
    runner = runner or Runner(progress=bars_enabled(progress))
    success = np.zeros((len(controllers), len(states), len(limits)), bool)
    time_to_upright = np.full(success.shape, np.nan)
    try:
        initial = np.repeat(np.array([state for _, state in states]), len(limits), axis=0)
        per_run_limits = np.tile(limits, len(states))
        for c, controller in enumerate(controllers):
            announce(progress, f"saturation: {controller.label}, {len(initial)} runs")
            problem = make_problem(
                family=controller.family, initial_states=initial, plant_parameters=plant_parameter_row(params),
                controller_parameters=controller.controller_parameters(params), torque_limits=per_run_limits,
                settings=settings,
            )
            result = runner.run(problem, description=f"saturation {controller.family}")
            success[c] = result.converged.reshape(len(states), len(limits))
            time_to_upright[c] = result.time_to_upright.reshape(len(states), len(limits))
    finally:
        if own_runner:
            runner.close()
    return SaturationStudy(controllers=tuple(controllers), initial_states=states, limits=limits, success=success,
                           time_to_upright=time_to_upright, criterion=settings.criterion())


@dataclass(frozen=True)
class TuneStudy:
    """The report's gain-tuning study: the search, the chosen sets, the saturation table, claims."""

    search: GainSearch
    saturation: SaturationStudy
    claims: tuple[ClaimCheck, ...] = field(default=())

    def summary_rows(self) -> list[tuple[str, ...]]:
        return self.search.summary_rows()

    def figures(self) -> dict[str, object]:
        return {"pareto": self.search.figure(), "doa_of_chosen_gains": self.search.doa_figure(),
                "saturation": self.saturation.figure()}

    def as_dict(self) -> dict:
        return {"search": self.search.as_dict(), "saturation": self.saturation.as_dict(),
                "claims": [claim.as_dict() for claim in self.claims]}


def _gains_text(gains) -> str:
    return "(" + ", ".join(f"{k:.3g}" for k in gains) + ")"


def tune_claims(search: GainSearch, saturation: SaturationStudy) -> tuple[ClaimCheck, ...]:
    """Verdicts on Sec. V's gain claim, Sec. IV's observations 2 and 3, and the saturation finding."""
    from scipy.stats import spearmanr

    claims = []
    paper = next(c for c in search.chosen if c.name == "paper")
    others = [c for c in search.chosen if c.name != "paper"]
    if others:
        widest = max(others, key=lambda c: c.doa_fraction)
        larger = widest.doa_fraction > paper.doa_fraction
        claims.append(ClaimCheck(
            id="doa_enlarged_by_gains",
            statement="the domain of attraction can be enlarged by appropriate choice of these gains (Sec. V); "
                      "toolkit reading: some gain set swings up from more of the (x1, x2) box at rest than "
                      "k = (10, 1, 1, 1)",
            verdict="holds" if larger else "fails",
            reason=f"{search.angles} treatment, {search.doa_grid}² map: k = (10, 1, 1, 1) swings up "
                   f"{100 * paper.doa_fraction:.1f} %; the best of the {len(others)} other chosen sets, "
                   f"'{widest.name}' k = {_gains_text(widest.gains)}, {100 * widest.doa_fraction:.1f} %"
                   + ("" if larger else f" — no tested set enlarges it ({int(search.feasible.sum())} feasible of "
                      f"{len(search.gains)} sampled; a search result, not a proof)"),
        ))
    feasible = search.feasible
    if np.isfinite(paper.peak_velocity) and feasible.sum() >= 3:
        paper_gains = np.asarray(PAPER_GAINS)
        smaller = feasible & np.all(search.gains <= paper_gains + 1e-12, axis=1)
        smaller[0] = False
        best_any = np.flatnonzero(feasible)[np.nanargmin(search.peak_velocity[feasible])]
        correlations = [spearmanr(search.gains[feasible, i], search.peak_velocity[feasible]).statistic for i in range(4)]
        trend = ", ".join(f"k{i + 1} {value:+.2f}" for i, value in enumerate(correlations))
        parts = [f"k = (10, 1, 1, 1) peaks at {paper.peak_velocity:.3g} rad/s; the lowest peak among "
                 f"{int(feasible.sum())} feasible sets is {search.peak_velocity[best_any]:.3g} rad/s at k = "
                 f"{_gains_text(search.gains[best_any])}; rank correlation of the peak velocity with the gains: {trend}"]
        if smaller.any():
            best_small = np.flatnonzero(smaller)[np.nanargmin(search.peak_velocity[smaller])]
            parts.append(f"with every gain ≤ the paper's ({int(smaller.sum())} sets) the lowest peak is "
                         f"{search.peak_velocity[best_small]:.3g} rad/s")
            uniformly_smaller_helps = search.peak_velocity[best_small] < paper.peak_velocity
        else:
            parts.append("no feasible set has every gain ≤ the paper's")
            uniformly_smaller_helps = False
        lower_with_some_smaller = (search.peak_velocity[best_any] < paper.peak_velocity
                                   and np.any(search.gains[best_any] < paper_gains))
        verdict = "holds" if uniformly_smaller_helps else ("holds with qualification" if lower_with_some_smaller
                                                           else "fails")
        claims.append(ClaimCheck(
            id="smaller_gains_lower_velocities",
            statement="the angular velocities x3, x4 reach very large values, which calls for smaller controller "
                      "gains (Sec. IV, observation 2)",
            verdict=verdict, reason="; ".join(parts),
        ))
    smallest = saturation.smallest_limit()
    parts = []
    for c, controller in enumerate(saturation.controllers):
        values = [("none" if np.isnan(v) else _limit_text(v)) for v in smallest[c]]
        parts.append(f"{controller.label}: " + ", ".join(f"{name} → {value}" for (name, _), value
                                                         in zip(saturation.initial_states, values)))
    claims.append(ClaimCheck(
        id="saturation_large_torques",
        statement="sharp changes in angular velocities require large torques (Sec. IV, observation 3); input "
                  "saturation is left for future work (Sec. V)",
        verdict="holds with qualification",
        reason=(f"unsaturated, k = (10, 1, 1, 1) peaks at {paper.peak_torque:.3g} N·m from hanging, yet clipped "
                "the swing-up still succeeds; smallest torque limit from which every larger limit succeeds: "
                if np.isfinite(paper.peak_torque) else "smallest sufficient torque limits: ") + "; ".join(parts),
    ))
    return tuple(claims)


def run_tune_for_report(*, quick: bool, seed: int, progress: Progress) -> tuple[TuneStudy, dict[str, object]]:
    """Gain search (quick: 24 samples, 8² maps; full: 300 samples, every feasible set screened on 10², 30² maps)
    and the saturation study."""
    search = run_gain_search(samples=24 if quick else 300, seed=seed, doa_grid=8 if quick else 30,
                             doa_candidates=4 if quick else 300, doa_screen_grid=6 if quick else 10, progress=progress)
    limits = (20.0, 1e3, np.inf) if quick else DEFAULT_TORQUE_LIMITS
    saturation = run_saturation_study(limits=limits, progress=progress)
    study = TuneStudy(search=search, saturation=saturation, claims=tune_claims(search, saturation))
    return study, study.figures()
