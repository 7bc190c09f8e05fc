"""The batch kernel, written once for every controller family (a template, not imported as is).

:mod:`qtoolkit.studies.batch.codegen` assembles a module per family from generated constants and
functions (``controller_torque_lane``, ``plant_terms_lane``, the exact Taylor series, the
layout sizes ``LANES``, ``CONTROLLER_PARAMETER_COUNT``, ``PLANT_PARAMETER_COUNT``) followed by the
two parts of this file between their markers, and numba compiles and caches that module.

Layout. Runs are processed in blocks of ``LANES`` runs in lock-step. A block keeps everything in
one flat buffer ``B`` of rows of ``LANES`` doubles (row r, lane j at ``B[r * LANES + j]``); the
row offsets are compile-time constants, which lets LLVM prove that the loops over lanes touch
disjoint memory and vectorise them (numba's 2-D arrays with runtime strides defeated it).

Integration: classical fixed-step RK4. Control is either *continuous* (the law evaluated at
every RK4 stage, as a Drake diagram with a feedthrough controller does) or a *zero-order hold*
(the law evaluated once per step on the measured — noisy, delayed — state and held for the step,
as a digital controller running at the integration step, RealAIGym's simulator's convention).

Compiler flags: ``error_model="numpy"`` (a division by zero gives inf/NaN instead of raising, which
keeps loops branch-free — the NaN is then detected) and ``fastmath={"contract"}`` only (fused
multiply-add: fewer operations, and results that move at the last bit). None of the flags that
assume no NaN or infinity are set, so the non-finite checks keep their meaning.

Per step and lane, after the update: a non-finite state stops the lane with status
``STATUS_NON_FINITE``; ``max |x_i| > divergence_bound`` with ``STATUS_DIVERGED``; the wrapped
state's Euclidean norm is compared with ``ball`` (entry step kept while inside); a lane whose
wrapped norm falls below ``settle_ball`` (> 0) stops early, assumed to stay inside until the end.
At the end a lane is ``STATUS_CONVERGED`` when it has been inside the ball for at least
``hold_steps`` steps at the horizon — the criterion of :func:`qtoolkit.sim.metrics.summarize_run`.
"""

import math

import numpy as np
from numba import njit

#: The kernel's entry points, as the generated module provides them.
__all__ = ["closed_loop_rates_many", "simulate_runs"]

# Provided by the generated prelude (listed for readers and linters; never used from here).
LANES = CONTROLLER_PARAMETER_COUNT = PLANT_PARAMETER_COUNT = 0
CONTROLLER_DERIVED_COUNT = PLANT_DERIVED_COUNT = FUSED_DERIVED_COUNT = 0
WRAP_X1 = WRAP_X2 = True
_HALF_PI_HIGH = _HALF_PI_MIDDLE = _HALF_PI_LOW = _TWO_OVER_PI = _HALF_PI = 0.0
_sine_series = _cosine_series = _arctangent_series = None
controller_torque_lane = plant_terms_lane = closed_loop_lane = None
controller_torque_lane_precompute = plant_terms_lane_precompute = closed_loop_lane_precompute = None

# ---- helpers begins ----
_TWO_PI = 2.0 * math.pi


@njit(inline="always", error_model="numpy", fastmath={"contract"})
def _sincos(x):
    """(sin x, cos x), branch-free: Cody–Waite reduction by π/2, then the Taylor series.

    Accurate to a few ulp for |x| < 1.3e7 (the runs stop at the divergence bound long before).
    """
    quadrant = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - quadrant * _HALF_PI_HIGH) - quadrant * _HALF_PI_MIDDLE) - quadrant * _HALF_PI_LOW
    r2 = r * r
    sine = _sine_series(r, r2)
    cosine = _cosine_series(r2)
    # Quadrant q = 2·half + odd: swap for odd q, negate for half odd (arithmetic, not branches).
    half = math.floor(quadrant * 0.5)
    odd = quadrant - 2.0 * half
    sign = 1.0 - 2.0 * (half - 2.0 * math.floor(half * 0.5))
    return sign * (sine * (1.0 - odd) + cosine * odd), sign * (cosine * (1.0 - odd) - sine * odd)


@njit(inline="always", error_model="numpy", fastmath={"contract"})
def _atan(t):
    """arctan t, branch-free: |t| > 1 by π/2 − arctan(1/|t|), two half-angle steps, Taylor series."""
    a = abs(t)
    large = a > 1.0
    a = 1.0 / a if large else a
    a = a / (1.0 + math.sqrt(1.0 + a * a))
    a = a / (1.0 + math.sqrt(1.0 + a * a))
    r = 4.0 * _arctangent_series(a, a * a)
    r = _HALF_PI - r if large else r
    return math.copysign(r, t)


@njit(inline="always", error_model="numpy", fastmath={"contract"})
def _wrap_angle(angle):
    """(−π, π], the formula of :func:`qtoolkit.core.conventions.wrap_angle` operation for operation."""
    return math.pi - np.mod(math.pi - angle, _TWO_PI)


# ---- helpers ends ----

# ---- kernel begins ----
STATUS_NOT_CONVERGED = 0
STATUS_CONVERGED = 1
STATUS_DIVERGED = 2
STATUS_NON_FINITE = 3

_ROW_X = 0  # state at the start of the step (4 rows)
_ROW_STAGE = 4  # the state of the current RK4 stage (4)
_ROW_RATE = 8  # ẋ at the stage state (4)
_ROW_SUM = 12  # k1 + 2 k2 + 2 k3 + k4 so far (4)
_ROW_MEASURED = 16  # what a zero-order-hold controller sees (4)
_ROW_TORQUE = 20  # torque applied at the current stage
_ROW_STEP_TORQUE = 21  # torque applied at the start of the step (for peaks and ∫u²)
_ROW_COMMAND = 22  # the controller's output before delay, noise and saturation
_ROW_LIMIT = 23  # |u| bound (inf: none)
_ROW_ACTIVE = 24  # 1.0 while the lane integrates, 0.0 once stopped
_ROW_PLANT = 25
_ROW_CONTROLLER = _ROW_PLANT + PLANT_PARAMETER_COUNT
_ROW_PLANT_DERIVED = _ROW_CONTROLLER + CONTROLLER_PARAMETER_COUNT  # parameter-only subexpressions
_ROW_CONTROLLER_DERIVED = _ROW_PLANT_DERIVED + PLANT_DERIVED_COUNT
_ROW_FUSED_DERIVED = _ROW_CONTROLLER_DERIVED + CONTROLLER_DERIVED_COUNT
_ROW_COUNT = _ROW_FUSED_DERIVED + FUSED_DERIVED_COUNT
_PLANT_BASE = _ROW_PLANT * LANES
_CONTROLLER_BASE = _ROW_CONTROLLER * LANES
_PLANT_DERIVED_BASE = _ROW_PLANT_DERIVED * LANES
_CONTROLLER_DERIVED_BASE = _ROW_CONTROLLER_DERIVED * LANES
_FUSED_DERIVED_BASE = _ROW_FUSED_DERIVED * LANES

# Counter-based normal draws (SplitMix64's finaliser as a hash of key + counter·golden ratio,
# Steele, Lea & Flood 2014): a draw depends only on (run key, step, channel), so results do not
# depend on chunking, lane or thread. Every constant is a uint64 so numba never promotes to float.
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX_A = np.uint64(0xBF58476D1CE4E5B9)
_MIX_B = np.uint64(0x94D049BB133111EB)
_SHIFT_30 = np.uint64(30)
_SHIFT_27 = np.uint64(27)
_SHIFT_31 = np.uint64(31)
_SHIFT_11 = np.uint64(11)
_TWO_TO_MINUS_53 = 1.0 / 9007199254740992.0
_NOISE_CHANNELS = 5  # x1, x2, x3, x4 measurement, then torque


@njit(inline="always")
def _mix(z):
    z = (z ^ (z >> _SHIFT_30)) * _MIX_A
    z = (z ^ (z >> _SHIFT_27)) * _MIX_B
    return z ^ (z >> _SHIFT_31)


@njit(inline="always")
def _uniform(key, counter):
    """A double in (0, 1) from the run key and a non-negative counter."""
    bits = _mix(key + np.uint64(counter) * _GOLDEN)
    return (float(bits >> _SHIFT_11) + 0.5) * _TWO_TO_MINUS_53


@njit(inline="always")
def _normal(key, counter):
    """A standard normal draw (Box–Muller on two uniforms of counters 2c and 2c + 1)."""
    radius = math.sqrt(-2.0 * math.log(_uniform(key, 2 * counter)))
    return radius * math.cos(_TWO_PI * _uniform(key, 2 * counter + 1))


@njit(inline="always", error_model="numpy", fastmath={"contract"})
def _saturate(torque, limit):
    # Comparisons, not min/max: a NaN torque must stay NaN (and be detected), never become ±limit.
    return limit if torque > limit else (-limit if torque < -limit else torque)


@njit(error_model="numpy", fastmath={"contract"})
def _closed_loop_rates(B):
    """ẋ at the stage state with u = sat(law(stage state)) in every lane (vectorised, law and plant fused)."""
    for j in range(LANES):
        x1 = B[(_ROW_STAGE + 0) * LANES + j]
        x2 = B[(_ROW_STAGE + 1) * LANES + j]
        x3 = B[(_ROW_STAGE + 2) * LANES + j]
        x4 = B[(_ROW_STAGE + 3) * LANES + j]
        command, f3, f4, g3, g4 = closed_loop_lane(B, _CONTROLLER_BASE, _PLANT_BASE, _FUSED_DERIVED_BASE, j,
                                                   x1, x2, x3, x4)
        torque = _saturate(command, B[_ROW_LIMIT * LANES + j])
        B[(_ROW_RATE + 0) * LANES + j] = x3
        B[(_ROW_RATE + 1) * LANES + j] = x4
        B[(_ROW_RATE + 2) * LANES + j] = f3 + g3 * torque
        B[(_ROW_RATE + 3) * LANES + j] = f4 + g4 * torque
        B[_ROW_TORQUE * LANES + j] = torque


@njit(error_model="numpy", fastmath={"contract"})
def _rates(B):
    """ẋ at the stage state with the torque of the torque row (vectorised)."""
    for j in range(LANES):
        x1 = B[(_ROW_STAGE + 0) * LANES + j]
        x2 = B[(_ROW_STAGE + 1) * LANES + j]
        x3 = B[(_ROW_STAGE + 2) * LANES + j]
        x4 = B[(_ROW_STAGE + 3) * LANES + j]
        torque = B[_ROW_TORQUE * LANES + j]
        f3, f4, g3, g4 = plant_terms_lane(B, _PLANT_BASE, _PLANT_DERIVED_BASE, j, x1, x2, x3, x4)
        B[(_ROW_RATE + 0) * LANES + j] = x3
        B[(_ROW_RATE + 1) * LANES + j] = x4
        B[(_ROW_RATE + 2) * LANES + j] = f3 + g3 * torque
        B[(_ROW_RATE + 3) * LANES + j] = f4 + g4 * torque


@njit(error_model="numpy", fastmath={"contract"})
def _controller_commands(B):
    """The law at the measured state of every lane (vectorised)."""
    for j in range(LANES):
        x1 = B[(_ROW_MEASURED + 0) * LANES + j]
        x2 = B[(_ROW_MEASURED + 1) * LANES + j]
        x3 = B[(_ROW_MEASURED + 2) * LANES + j]
        x4 = B[(_ROW_MEASURED + 3) * LANES + j]
        B[_ROW_COMMAND * LANES + j] = controller_torque_lane(B, _CONTROLLER_BASE, _CONTROLLER_DERIVED_BASE, j, x1, x2, x3, x4)


@njit(error_model="numpy", fastmath={"contract"})
def _precompute(B, j):
    """The parameter-only subexpressions of lane j, once per run."""
    plant_terms_lane_precompute(B, _PLANT_BASE, _PLANT_DERIVED_BASE, j)
    controller_torque_lane_precompute(B, _CONTROLLER_BASE, _CONTROLLER_DERIVED_BASE, j)
    closed_loop_lane_precompute(B, _CONTROLLER_BASE, _PLANT_BASE, _FUSED_DERIVED_BASE, j)


@njit(error_model="numpy", fastmath={"contract"})
def _rk4_step(B, step, hold_control):
    """One classical RK4 step of every active lane: x ← x + h/6 (k1 + 2 k2 + 2 k3 + k4)."""
    for c in range(4):
        for j in range(LANES):
            B[(_ROW_STAGE + c) * LANES + j] = B[(_ROW_X + c) * LANES + j]
            B[(_ROW_SUM + c) * LANES + j] = 0.0
    for stage in range(4):
        if hold_control:
            _rates(B)
        else:
            _closed_loop_rates(B)
            if stage == 0:
                for j in range(LANES):
                    B[_ROW_STEP_TORQUE * LANES + j] = B[_ROW_TORQUE * LANES + j]
        weight = 2.0 if (stage == 1 or stage == 2) else 1.0
        advance = step if stage >= 2 else 0.5 * step
        for c in range(4):
            for j in range(LANES):
                rate = B[(_ROW_RATE + c) * LANES + j]
                B[(_ROW_SUM + c) * LANES + j] += weight * rate
                B[(_ROW_STAGE + c) * LANES + j] = B[(_ROW_X + c) * LANES + j] + advance * rate
    sixth = step / 6.0
    for c in range(4):
        for j in range(LANES):
            old = B[(_ROW_X + c) * LANES + j]
            new = old + sixth * B[(_ROW_SUM + c) * LANES + j]
            B[(_ROW_X + c) * LANES + j] = new if B[_ROW_ACTIVE * LANES + j] > 0.0 else old


@njit(error_model="numpy", fastmath={"contract"})
def _wrapped_norm(x1, x2, x3, x4):
    # WRAP_X1, WRAP_X2 are module constants (False for a length, in an expression family):
    # numba freezes globals at compilation, so the branch folds away.
    w1 = _wrap_angle(x1) if WRAP_X1 else x1
    w2 = _wrap_angle(x2) if WRAP_X2 else x2
    return math.sqrt(w1 * w1 + w2 * w2 + x3 * x3 + x4 * x4)


@njit(error_model="numpy", nogil=True)
def simulate_block(
    block, initial_states, plant_parameters, controller_parameters, torque_limits, measurement_std,
    torque_std, delay_steps, noise_keys, step, step_count, hold_control, ball, hold_steps, settle_ball,
    divergence_bound, status, final_states, steps_taken, entry_steps, peak_torque, peak_x3, peak_x4,
    torque_squared_integral,
):
    """Integrate runs block·LANES … block·LANES + LANES − 1 and write their outcomes."""
    run_count = initial_states.shape[0]
    first = block * LANES
    B = np.zeros(_ROW_COUNT * LANES)
    runs = np.empty(LANES, np.int64)
    longest_delay = 0
    for j in range(LANES):
        run = min(first + j, run_count - 1)
        runs[j] = run
        for c in range(4):
            B[(_ROW_X + c) * LANES + j] = initial_states[run, c]
        for c in range(PLANT_PARAMETER_COUNT):
            B[(_ROW_PLANT + c) * LANES + j] = plant_parameters[run, c]
        for c in range(CONTROLLER_PARAMETER_COUNT):
            B[(_ROW_CONTROLLER + c) * LANES + j] = controller_parameters[run, c]
        B[_ROW_LIMIT * LANES + j] = torque_limits[run]
        B[_ROW_ACTIVE * LANES + j] = 1.0 if first + j < run_count else 0.0
        longest_delay = max(longest_delay, delay_steps[run])
        _precompute(B, j)
    commands = np.zeros((longest_delay + 1, LANES))  # ring buffer of commanded torques
    lane_status = np.zeros(LANES, np.int64)
    lane_steps = np.zeros(LANES, np.int64)
    entry = np.full(LANES, -1, np.int64)
    lane_peak_torque = np.zeros(LANES)
    lane_peak_x3 = np.zeros(LANES)
    lane_peak_x4 = np.zeros(LANES)
    lane_integral = np.zeros(LANES)
    active = 0
    for j in range(LANES):
        if B[_ROW_ACTIVE * LANES + j] > 0.0:
            active += 1
            x3 = B[(_ROW_X + 2) * LANES + j]
            x4 = B[(_ROW_X + 3) * LANES + j]
            lane_peak_x3[j] = abs(x3)
            lane_peak_x4[j] = abs(x4)
            if _wrapped_norm(B[_ROW_X * LANES + j], B[(_ROW_X + 1) * LANES + j], x3, x4) <= ball:
                entry[j] = 0

    for k in range(step_count):
        if active == 0:
            break
        if hold_control:
            for j in range(LANES):
                key = noise_keys[runs[j]]
                for c in range(4):
                    value = B[(_ROW_X + c) * LANES + j]
                    deviation = measurement_std[runs[j], c]
                    if deviation > 0.0:
                        value += deviation * _normal(key, k * _NOISE_CHANNELS + c)
                    B[(_ROW_MEASURED + c) * LANES + j] = value
            _controller_commands(B)
            slots = longest_delay + 1
            for j in range(LANES):
                commands[k % slots, j] = B[_ROW_COMMAND * LANES + j]
                delay = delay_steps[runs[j]]
                # Before a full delay has elapsed the controller's first command is applied.
                torque = commands[(k - delay) % slots, j] if k >= delay else commands[0, j]
                deviation = torque_std[runs[j]]
                if deviation > 0.0:
                    torque += deviation * _normal(noise_keys[runs[j]], k * _NOISE_CHANNELS + 4)
                torque = _saturate(torque, B[_ROW_LIMIT * LANES + j])
                B[_ROW_TORQUE * LANES + j] = torque
                B[_ROW_STEP_TORQUE * LANES + j] = torque
        _rk4_step(B, step, hold_control)
        for j in range(LANES):
            if B[_ROW_ACTIVE * LANES + j] == 0.0:
                continue
            torque = B[_ROW_STEP_TORQUE * LANES + j]
            lane_peak_torque[j] = max(lane_peak_torque[j], abs(torque))
            lane_integral[j] += torque * torque * step
            lane_steps[j] = k + 1
            x1 = B[(_ROW_X + 0) * LANES + j]
            x2 = B[(_ROW_X + 1) * LANES + j]
            x3 = B[(_ROW_X + 2) * LANES + j]
            x4 = B[(_ROW_X + 3) * LANES + j]
            if not (math.isfinite(x1) and math.isfinite(x2) and math.isfinite(x3) and math.isfinite(x4)):
                lane_status[j] = STATUS_NON_FINITE
                B[_ROW_ACTIVE * LANES + j] = 0.0
                active -= 1
                continue
            if max(max(abs(x1), abs(x2)), max(abs(x3), abs(x4))) > divergence_bound:
                lane_status[j] = STATUS_DIVERGED
                B[_ROW_ACTIVE * LANES + j] = 0.0
                active -= 1
                continue
            lane_peak_x3[j] = max(lane_peak_x3[j], abs(x3))
            lane_peak_x4[j] = max(lane_peak_x4[j], abs(x4))
            # The wrapped norm is at least the speed; skip the two wraps while the arm is fast.
            speed_squared = x3 * x3 + x4 * x4
            norm = math.sqrt(speed_squared) if speed_squared > ball * ball else _wrapped_norm(x1, x2, x3, x4)
            if norm <= ball:
                if entry[j] < 0:
                    entry[j] = k + 1
            else:
                entry[j] = -1
            if settle_ball > 0.0 and norm <= settle_ball:
                B[_ROW_ACTIVE * LANES + j] = 0.0
                active -= 1

    for j in range(LANES):
        run = first + j
        if run >= run_count:
            continue
        verdict = lane_status[j]
        if verdict == STATUS_NOT_CONVERGED and entry[j] >= 0 and step_count - entry[j] >= hold_steps:
            verdict = STATUS_CONVERGED
        status[run] = verdict
        for c in range(4):
            final_states[run, c] = B[(_ROW_X + c) * LANES + j]
        steps_taken[run] = lane_steps[j]
        entry_steps[run] = entry[j]
        peak_torque[run] = lane_peak_torque[j]
        peak_x3[run] = lane_peak_x3[j]
        peak_x4[run] = lane_peak_x4[j]
        torque_squared_integral[run] = lane_integral[j]


@njit(error_model="numpy", cache=True, nogil=True)
def simulate_runs(
    initial_states, plant_parameters, controller_parameters, torque_limits, measurement_std, torque_std,
    delay_steps, noise_keys, step, step_count, hold_control, ball, hold_steps, settle_ball, divergence_bound,
    status, final_states, steps_taken, entry_steps, peak_torque, peak_x3, peak_x4, torque_squared_integral,
):
    """Every run of the arrays, block after block, on the calling thread without the GIL.

    Parallelism comes from the caller: several threads each call this on a slice of the runs
    (:func:`qtoolkit.studies.batch.simulator.simulate`), or Dask worker threads each on a chunk. A thread
    pool of nogil calls scales with the cores and, unlike ``prange``, needs no parfor compilation.
    """
    blocks = (initial_states.shape[0] + LANES - 1) // LANES
    for block in range(blocks):
        simulate_block(
            block, initial_states, plant_parameters, controller_parameters, torque_limits, measurement_std,
            torque_std, delay_steps, noise_keys, step, step_count, hold_control, ball, hold_steps, settle_ball,
            divergence_bound, status, final_states, steps_taken, entry_steps, peak_torque, peak_x3, peak_x4,
            torque_squared_integral,
        )


@njit(error_model="numpy", cache=True)
def closed_loop_rates_many(states, plant_parameters, controller_parameters, torque_limits):
    """(ẋ, u) at many states through the kernel's own continuous-control lane code."""
    count = states.shape[0]
    rates = np.empty((count, 4))
    torques = np.empty(count)
    B = np.zeros(_ROW_COUNT * LANES)
    for first in range(0, count, LANES):
        for j in range(LANES):
            run = min(first + j, count - 1)
            for c in range(4):
                B[(_ROW_STAGE + c) * LANES + j] = states[run, c]
            for c in range(PLANT_PARAMETER_COUNT):
                B[(_ROW_PLANT + c) * LANES + j] = plant_parameters[run, c]
            for c in range(CONTROLLER_PARAMETER_COUNT):
                B[(_ROW_CONTROLLER + c) * LANES + j] = controller_parameters[run, c]
            B[_ROW_LIMIT * LANES + j] = torque_limits[run]
            _precompute(B, j)
        _closed_loop_rates(B)
        for j in range(LANES):
            if first + j < count:
                for c in range(4):
                    rates[first + j, c] = B[(_ROW_RATE + c) * LANES + j]
                torques[first + j] = B[_ROW_TORQUE * LANES + j]
    return rates, torques


# ---- kernel ends ----
