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
from numba import njit, types
from numba.extending import intrinsic

#: The kernel's entry points, as the generated module provides them.
__all__ = ["closed_loop_rates_many", "simulate_runs"]

# Provided by the generated prelude (listed for readers and linters; never used from here).
LANES = CONTROLLER_PARAMETER_COUNT = PLANT_PARAMETER_COUNT = 0
CONTROLLER_DERIVED_COUNT = PLANT_DERIVED_COUNT = FUSED_DERIVED_COUNT = 0
WRAP_X1 = WRAP_X2 = True
_HALF_PI_HIGH = _HALF_PI_MIDDLE = _HALF_PI_LOW = _TWO_OVER_PI = _HALF_PI = 0.0
_ATAN_BOUND_1 = _ATAN_BOUND_2 = _ATAN_BOUND_3 = _ATAN_BOUND_4 = 0.0
_ATAN_SIN_1 = _ATAN_SIN_2 = _ATAN_SIN_3 = _ATAN_COS_1 = _ATAN_COS_2 = _ATAN_COS_3 = 0.0
_ATAN_OFFSET_1 = _ATAN_OFFSET_2 = _ATAN_OFFSET_3 = _ATAN_OFFSET_4 = 0.0
_FASTMATH = set()
_sine_series = _cosine_series = _arctangent_series = None
controller_torque_lane = plant_terms_lane = closed_loop_lane = None
controller_torque_lane_precompute = plant_terms_lane_precompute = closed_loop_lane_precompute = None

# ---- helpers begins ----
_TWO_PI = 2.0 * math.pi


@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)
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


@intrinsic
def _fma(typing_context, a, b, c):
    """a·b + c rounded once (LLVM's fma intrinsic): exactness the wrap relies on, whatever
    the fastmath flags let the optimiser contract elsewhere."""
    signature = types.float64(types.float64, types.float64, types.float64)

    def lower(context, builder, _signature, arguments):
        return builder.fma(*arguments)

    return signature, lower


@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)
def _atan(t):
    """arctan t, branch-free, one division: arctan |t| = kπ/8 + arctan((|t| cos kπ/8 − sin kπ/8) /
    (cos kπ/8 + |t| sin kπ/8)), the octant k = 0…4 chosen so that the reduced argument is within
    ±tan(π/16), then the Taylor series. k = 4 is arctan |t| = π/2 + arctan(−1/|t|), written so
    that |t| = inf gives π/2 (not inf·0). A NaN compares false everywhere: k = 0, NaN out.
    """
    a = abs(t)
    sine = _ATAN_SIN_3 if a > _ATAN_BOUND_3 else (_ATAN_SIN_2 if a > _ATAN_BOUND_2 else (
        _ATAN_SIN_1 if a > _ATAN_BOUND_1 else 0.0))
    cosine = _ATAN_COS_3 if a > _ATAN_BOUND_3 else (_ATAN_COS_2 if a > _ATAN_BOUND_2 else (
        _ATAN_COS_1 if a > _ATAN_BOUND_1 else 1.0))
    offset = _ATAN_OFFSET_4 if a > _ATAN_BOUND_4 else (_ATAN_OFFSET_3 if a > _ATAN_BOUND_3 else (
        _ATAN_OFFSET_2 if a > _ATAN_BOUND_2 else (_ATAN_OFFSET_1 if a > _ATAN_BOUND_1 else 0.0)))
    beyond = a > _ATAN_BOUND_4
    numerator = -1.0 if beyond else a * cosine - sine
    denominator = a if beyond else cosine + a * sine
    x = numerator / denominator
    return math.copysign(offset + _arctangent_series(x, x * x), t)


@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)
def _wrap_angle(angle):
    """(−π, π], bit for bit :func:`qtoolkit.core.conventions.wrap_angle`'s π − mod(π − x, 2π), branch-free.

    mod(a, 2π) = a − n·2π with n = ⌊a/2π⌋ is exactly representable, so one fused multiply-add
    gives it exactly, as numpy's fmod-based mod does (for a < 0 numpy adds 2π to fmod's result,
    rounding once; the fma rounds a − n·2π once, the same value). When a/2π rounds across an
    integer, n is one off and the result leaves [0, 2π]: the two selects put it back.
    """
    a = math.pi - angle
    turns = np.floor(a / _TWO_PI)  # a float (math.floor would convert to an integer and back)
    remainder = _fma(-turns, _TWO_PI, a)
    remainder = remainder + _TWO_PI if remainder < 0.0 else remainder
    # Strictly greater: a remainder that rounds to 2π exactly is numpy's result too (mod(−ε, 2π)).
    remainder = remainder - _TWO_PI if remainder > _TWO_PI else remainder
    return math.pi - remainder


# ---- helpers ends ----

# ---- kernel begins ----
STATUS_NOT_CONVERGED = 0
STATUS_CONVERGED = 1
STATUS_DIVERGED = 2
STATUS_NON_FINITE = 3

_ROW_X = 0  # state at the start of the step (4 rows)
_ROW_STAGE = 4  # a stage state, for closed_loop_rates_many (4)
_ROW_RATE = 8  # ẋ at that state (4)
_ROW_MEASURED = 12  # what a zero-order-hold controller sees (4)
_ROW_TORQUE = 16  # torque applied at the last stage (held: over the whole step)
_ROW_STEP_TORQUE = 17  # torque applied at the start of the step (for peaks and ∫u²)
_ROW_COMMAND = 18  # the controller's output before delay, noise and saturation
_ROW_LIMIT = 19  # |u| bound (inf: none)
_ROW_ACTIVE = 20  # 1.0 while the lane integrates, 0.0 once stopped
# The lane's outcome so far (whole numbers as doubles, exact below 2⁵³).
_ROW_STATUS = 21  # STATUS_NOT_CONVERGED until a failure stops the lane
_ROW_STEPS = 22  # steps integrated
_ROW_ENTRY = 23  # step since which the lane is inside the ball (−1: outside)
_ROW_PEAK_TORQUE = 24  # max |u| at the step starts
_ROW_PEAK_X3 = 25  # max |x3|, |x4| over the steps
_ROW_PEAK_X4 = 26
_ROW_INTEGRAL = 27  # Σ u² h
_ROW_PLANT = 28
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


@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)
def _saturate(torque, limit):
    # Comparisons, not min/max: a NaN torque must stay NaN (and be detected), never become ±limit.
    return limit if torque > limit else (-limit if torque < -limit else torque)


@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)
def _closed_loop_stage(B, j, x1, x2, x3, x4):
    """(u, ẋ3, ẋ4) of lane j at a stage state, u = sat(law(state)): law and plant fused."""
    command, f3, f4, g3, g4 = closed_loop_lane(B, _CONTROLLER_BASE, _PLANT_BASE, _FUSED_DERIVED_BASE, j,
                                               x1, x2, x3, x4)
    torque = _saturate(command, B[_ROW_LIMIT * LANES + j])
    return torque, f3 + g3 * torque, f4 + g4 * torque


@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)
def _held_stage(B, j, torque, x1, x2, x3, x4):
    """(ẋ3, ẋ4) of lane j at a stage state under the held torque."""
    f3, f4, g3, g4 = plant_terms_lane(B, _PLANT_BASE, _PLANT_DERIVED_BASE, j, x1, x2, x3, x4)
    return f3 + g3 * torque, f4 + g4 * torque


@njit(error_model="numpy", fastmath=_FASTMATH)
def _closed_loop_rates(B):
    """ẋ at the stage state with u = sat(law(stage state)) in every lane (vectorised, law and plant fused)."""
    for j in range(LANES):
        x1 = B[(_ROW_STAGE + 0) * LANES + j]
        x2 = B[(_ROW_STAGE + 1) * LANES + j]
        x3 = B[(_ROW_STAGE + 2) * LANES + j]
        x4 = B[(_ROW_STAGE + 3) * LANES + j]
        torque, rate3, rate4 = _closed_loop_stage(B, j, x1, x2, x3, x4)
        B[(_ROW_RATE + 0) * LANES + j] = x3
        B[(_ROW_RATE + 1) * LANES + j] = x4
        B[(_ROW_RATE + 2) * LANES + j] = rate3
        B[(_ROW_RATE + 3) * LANES + j] = rate4
        B[_ROW_TORQUE * LANES + j] = torque


@njit(error_model="numpy", fastmath=_FASTMATH)
def _controller_commands(B):
    """The law at the measured state of every lane (vectorised)."""
    for j in range(LANES):
        x1 = B[(_ROW_MEASURED + 0) * LANES + j]
        x2 = B[(_ROW_MEASURED + 1) * LANES + j]
        x3 = B[(_ROW_MEASURED + 2) * LANES + j]
        x4 = B[(_ROW_MEASURED + 3) * LANES + j]
        B[_ROW_COMMAND * LANES + j] = controller_torque_lane(B, _CONTROLLER_BASE, _CONTROLLER_DERIVED_BASE, j, x1, x2, x3, x4)


@njit(error_model="numpy", fastmath=_FASTMATH)
def _precompute(B, j):
    """The parameter-only subexpressions of lane j, once per run."""
    plant_terms_lane_precompute(B, _PLANT_BASE, _PLANT_DERIVED_BASE, j)
    controller_torque_lane_precompute(B, _CONTROLLER_BASE, _CONTROLLER_DERIVED_BASE, j)
    closed_loop_lane_precompute(B, _CONTROLLER_BASE, _PLANT_BASE, _FUSED_DERIVED_BASE, j)


@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)
def _rk4_combine(x, k1, k2, k3, k4, sixth):
    # ((k1 + 2 k2) + 2 k3) + k4: the order in which the step's sum has always been accumulated.
    return x + sixth * (((k1 + 2.0 * k2) + 2.0 * k3) + k4)


@njit(error_model="numpy", fastmath=_FASTMATH)
def _rk4_step_continuous(B, step):
    """One classical RK4 step of every active lane, x ← x + h/6 (k1 + 2 k2 + 2 k3 + k4), the law at every stage.

    The whole step is one loop over the lanes: the stage states and rates stay in registers and only
    the new state and the torques are written back (a loop per stage through ``B`` compiled to
    mostly scalar code).
    """
    half = 0.5 * step
    sixth = step / 6.0
    for j in range(LANES):
        x1 = B[(_ROW_X + 0) * LANES + j]
        x2 = B[(_ROW_X + 1) * LANES + j]
        x3 = B[(_ROW_X + 2) * LANES + j]
        x4 = B[(_ROW_X + 3) * LANES + j]
        # Stage rates: k1 = (x3, x4, a3, a4), k2 = (s3, s4, b3, b4), k3 = (t3, t4, c3, c4), k4 = (v3, v4, d3, d4).
        u1, a3, a4 = _closed_loop_stage(B, j, x1, x2, x3, x4)
        s1, s2, s3, s4 = x1 + half * x3, x2 + half * x4, x3 + half * a3, x4 + half * a4
        _, b3, b4 = _closed_loop_stage(B, j, s1, s2, s3, s4)
        t1, t2, t3, t4 = x1 + half * s3, x2 + half * s4, x3 + half * b3, x4 + half * b4
        _, c3, c4 = _closed_loop_stage(B, j, t1, t2, t3, t4)
        v1, v2, v3, v4 = x1 + step * t3, x2 + step * t4, x3 + step * c3, x4 + step * c4
        u4, d3, d4 = _closed_loop_stage(B, j, v1, v2, v3, v4)
        keep = B[_ROW_ACTIVE * LANES + j] > 0.0
        B[(_ROW_X + 0) * LANES + j] = _rk4_combine(x1, x3, s3, t3, v3, sixth) if keep else x1
        B[(_ROW_X + 1) * LANES + j] = _rk4_combine(x2, x4, s4, t4, v4, sixth) if keep else x2
        B[(_ROW_X + 2) * LANES + j] = _rk4_combine(x3, a3, b3, c3, d3, sixth) if keep else x3
        B[(_ROW_X + 3) * LANES + j] = _rk4_combine(x4, a4, b4, c4, d4, sixth) if keep else x4
        B[_ROW_STEP_TORQUE * LANES + j] = u1
        B[_ROW_TORQUE * LANES + j] = u4


@njit(error_model="numpy", fastmath=_FASTMATH)
def _rk4_step_held(B, step):
    """One classical RK4 step of every active lane under the torque of the torque row (zero-order hold)."""
    half = 0.5 * step
    sixth = step / 6.0
    for j in range(LANES):
        torque = B[_ROW_TORQUE * LANES + j]
        x1 = B[(_ROW_X + 0) * LANES + j]
        x2 = B[(_ROW_X + 1) * LANES + j]
        x3 = B[(_ROW_X + 2) * LANES + j]
        x4 = B[(_ROW_X + 3) * LANES + j]
        a3, a4 = _held_stage(B, j, torque, x1, x2, x3, x4)
        s1, s2, s3, s4 = x1 + half * x3, x2 + half * x4, x3 + half * a3, x4 + half * a4
        b3, b4 = _held_stage(B, j, torque, s1, s2, s3, s4)
        t1, t2, t3, t4 = x1 + half * s3, x2 + half * s4, x3 + half * b3, x4 + half * b4
        c3, c4 = _held_stage(B, j, torque, t1, t2, t3, t4)
        v1, v2, v3, v4 = x1 + step * t3, x2 + step * t4, x3 + step * c3, x4 + step * c4
        d3, d4 = _held_stage(B, j, torque, v1, v2, v3, v4)
        keep = B[_ROW_ACTIVE * LANES + j] > 0.0
        B[(_ROW_X + 0) * LANES + j] = _rk4_combine(x1, x3, s3, t3, v3, sixth) if keep else x1
        B[(_ROW_X + 1) * LANES + j] = _rk4_combine(x2, x4, s4, t4, v4, sixth) if keep else x2
        B[(_ROW_X + 2) * LANES + j] = _rk4_combine(x3, a3, b3, c3, d3, sixth) if keep else x3
        B[(_ROW_X + 3) * LANES + j] = _rk4_combine(x4, a4, b4, c4, d4, sixth) if keep else x4


@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)
def _wrapped_norm(x1, x2, x3, x4):
    # WRAP_X1, WRAP_X2 are module constants (False for a length, in an expression family):
    # numba freezes globals at compilation, so the branch folds away.
    w1 = _wrap_angle(x1) if WRAP_X1 else x1
    w2 = _wrap_angle(x2) if WRAP_X2 else x2
    return math.sqrt(w1 * w1 + w2 * w2 + x3 * x3 + x4 * x4)


@njit(error_model="numpy", fastmath=_FASTMATH)
def _judge_step(B, steps_done, step, ball, settle_ball, divergence_bound):
    """After a step: each active lane's peaks, ∫u², status, ball entry and early stop, branch-free
    (selects, so the loop over lanes vectorises like the step itself).

    A non-finite state stops the lane as non-finite, a bound exceeded as diverged (neither then
    updates peaks or entry); a wrapped norm ≤ ``settle_ball`` (> 0) stops it as settled.
    """
    for j in range(LANES):
        live = B[_ROW_ACTIVE * LANES + j] > 0.0
        torque = B[_ROW_STEP_TORQUE * LANES + j]
        x1 = B[(_ROW_X + 0) * LANES + j]
        x2 = B[(_ROW_X + 1) * LANES + j]
        x3 = B[(_ROW_X + 2) * LANES + j]
        x4 = B[(_ROW_X + 3) * LANES + j]
        peak_torque = B[_ROW_PEAK_TORQUE * LANES + j]
        integral = B[_ROW_INTEGRAL * LANES + j]
        B[_ROW_PEAK_TORQUE * LANES + j] = max(peak_torque, abs(torque)) if live else peak_torque
        B[_ROW_INTEGRAL * LANES + j] = integral + torque * torque * step if live else integral
        B[_ROW_STEPS * LANES + j] = steps_done if live else B[_ROW_STEPS * LANES + j]
        finite = math.isfinite(x1) & math.isfinite(x2) & math.isfinite(x3) & math.isfinite(x4)
        bounded = max(max(abs(x1), abs(x2)), max(abs(x3), abs(x4))) <= divergence_bound
        failed = live & (not (finite & bounded))
        verdict = B[_ROW_STATUS * LANES + j]
        B[_ROW_STATUS * LANES + j] = (float(STATUS_DIVERGED) if finite else float(STATUS_NON_FINITE)) if failed \
            else verdict
        tracked = live & finite & bounded
        peak_x3 = B[_ROW_PEAK_X3 * LANES + j]
        peak_x4 = B[_ROW_PEAK_X4 * LANES + j]
        B[_ROW_PEAK_X3 * LANES + j] = max(peak_x3, abs(x3)) if tracked else peak_x3
        B[_ROW_PEAK_X4 * LANES + j] = max(peak_x4, abs(x4)) if tracked else peak_x4
        norm = _wrapped_norm(x1, x2, x3, x4)
        entry = B[_ROW_ENTRY * LANES + j]
        entered = (entry if entry >= 0.0 else steps_done) if norm <= ball else -1.0
        B[_ROW_ENTRY * LANES + j] = entered if tracked else entry
        settled = tracked & (settle_ball > 0.0) & (norm <= settle_ball)
        B[_ROW_ACTIVE * LANES + j] = 1.0 if tracked & (not settled) else 0.0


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
        B[_ROW_STATUS * LANES + j] = float(STATUS_NOT_CONVERGED)
        B[_ROW_ENTRY * LANES + j] = -1.0
        longest_delay = max(longest_delay, delay_steps[run])
        _precompute(B, j)
    commands = np.zeros((longest_delay + 1, LANES))  # ring buffer of commanded torques
    active = 0
    for j in range(LANES):
        if B[_ROW_ACTIVE * LANES + j] > 0.0:
            active += 1
            x3 = B[(_ROW_X + 2) * LANES + j]
            x4 = B[(_ROW_X + 3) * LANES + j]
            B[_ROW_PEAK_X3 * LANES + j] = abs(x3)
            B[_ROW_PEAK_X4 * LANES + j] = abs(x4)
            if _wrapped_norm(B[_ROW_X * LANES + j], B[(_ROW_X + 1) * LANES + j], x3, x4) <= ball:
                B[_ROW_ENTRY * LANES + j] = 0.0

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
            _rk4_step_held(B, step)
        else:
            _rk4_step_continuous(B, step)
        _judge_step(B, float(k + 1), step, ball, settle_ball, divergence_bound)
        active = 0
        for j in range(LANES):
            active += 1 if B[_ROW_ACTIVE * LANES + j] > 0.0 else 0

    for j in range(LANES):
        run = first + j
        if run >= run_count:
            continue
        verdict = int(B[_ROW_STATUS * LANES + j])
        entry = int(B[_ROW_ENTRY * LANES + j])
        if verdict == STATUS_NOT_CONVERGED and entry >= 0 and step_count - entry >= hold_steps:
            verdict = STATUS_CONVERGED
        status[run] = verdict
        for c in range(4):
            final_states[run, c] = B[(_ROW_X + c) * LANES + j]
        steps_taken[run] = int(B[_ROW_STEPS * LANES + j])
        entry_steps[run] = entry
        peak_torque[run] = B[_ROW_PEAK_TORQUE * LANES + j]
        peak_x3[run] = B[_ROW_PEAK_X3 * LANES + j]
        peak_x4[run] = B[_ROW_PEAK_X4 * LANES + j]
        torque_squared_integral[run] = B[_ROW_INTEGRAL * LANES + j]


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
