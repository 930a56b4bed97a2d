"""Public simulation API: :func:`simulate`, :func:`simulate_batch` (and :class:`Stepper`,
step by step, in :mod:`power_sim.stepper`).

All drive the same engine (:mod:`power_sim.integrator`: compiled or numpy); a
:class:`Stepper` fed the rows of a trajectory one by one performs exactly the arithmetic of
:func:`simulate` on that trajectory, so the results are bitwise equal.

Grid and demand: step k advances from t_{k-1} to t_k = k*dt using the demand of row k of the
trajectory at the new point; row 0 must be (and, from :class:`~power_sim.loads.LoadModel`,
is) the base load the equilibrium is computed for. Disturbances (:class:`LoadStep`,
:class:`Fault`) act at grid points as events: the step into t_k sees the old demand or
network, the algebraic variables are then re-solved with the new one, the results hold the
post-event (right-limit) values at t_k, and the next step starts from there.

Parameters (``KA<bus>``, ``R<bus>``; see :meth:`power_sim.case.Case.controller_parameters`):
at :meth:`Stepper.reset` (and at the start of :func:`simulate`) the set points are computed
for the given gains so the system starts at the exact equilibrium: ``VREF = Vt0 + KE Efd0 /
KA`` and ``Pm0 = Pe0``. :meth:`Stepper.set_parameters` changes gains and droops *live*: the
new values enter the equations from the next step on (the step from the current time
t_n uses the new values at both ends of the trapezoidal rule); the states continue, and the
set points VREF and Pm0 keep their values (so a new KA moves the equilibrium voltage
slightly, as on a real AVR whose reference is not re-adjusted), or with
``setpoints="reschedule"`` VREF takes the value a reset with the new gains computes, so the
scheduled voltage is held and a change at the scheduled point is bumpless.

Step options (keywords of :func:`simulate`, :func:`simulate_batch` and :class:`Stepper`):
``tol``, ``max_iter`` (Newton), ``max_depth`` (step reduction down to dt / 2^max_depth),
``event_substeps``, ``event_window`` and ``substep_limits`` (substeps after a fault event
and at exciter limits); see :mod:`power_sim.integrator`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .case import Case, load_case
from .errors import ConvergenceError
from .events import Fault, LoadStep, grid_events
from .integrator import (
    DEFAULT_EVENT_SUBSTEPS,
    DEFAULT_EVENT_WINDOW,
    DEFAULT_MAX_DEPTH,
    DEFAULT_MAX_ITER,
    DEFAULT_TOL,
    StepOptions,
    make_engine,
)
from .loads import LoadTrajectory
from .model import DaeModel, Equilibrium
from .objective import run_objective
from .results import BatchResult, SimulationResult, StepState


def _get_case(case) -> Case:
    return case if isinstance(case, Case) else load_case(case)


def _model_for(case: Case) -> tuple[DaeModel, Equilibrium]:
    cached = getattr(case, "_dae_cache", None)
    if cached is None or cached[0] != case.model_key:  # the file and its model options
        model = DaeModel(case)
        cached = (case.model_key, model, model.equilibrium())
        case._dae_cache = cached  # type: ignore[attr-defined]
    return cached[1], cached[2]


def _check_dt(dt) -> float:
    try:
        h = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt = {dt!r} is not a number") from None
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"dt = {dt!r} must be > 0")
    return h


def _n_steps(t_final, h) -> int:
    try:
        tf = float(t_final)
    except (TypeError, ValueError):
        raise ValueError(f"t_final = {t_final!r} is not a number") from None
    if not (math.isfinite(tf) and tf >= 0):
        raise ValueError(f"t_final = {t_final!r} must be >= 0")
    n = int(round(tf / h))
    if abs(n * h - tf) > 1e-9 * max(1.0, tf):
        raise ValueError(f"t_final = {tf!r} is not a multiple of dt = {h!r}")
    return n


def _demand(case: Case, trajectories, B: int, n: int, h: float, t_final):
    """The demand rows (B, n+1, n_load) of the trajectories, checked against the run."""
    if isinstance(trajectories, LoadTrajectory):
        trajectories = [trajectories] * B
    trajectories = list(trajectories)
    if len(trajectories) != B:
        raise ValueError(f"{len(trajectories)} trajectories for {B} parameter sets")
    lb = case.load_bus_ids
    for i, tr in enumerate(trajectories):
        if tr.p.shape[0] < n + 1:
            raise ValueError(f"trajectory {i} has {tr.p.shape[0]} rows, {n + 1} needed "
                             f"(t_final = {t_final}, dt = {h})")
        if not np.array_equal(np.asarray(tr.bus_ids), lb):
            raise ValueError(f"trajectory {i} columns {list(tr.bus_ids)} are not the load buses "
                             f"{list(lb)} of case {case.name!r}")
        if tr.t[0] != 0.0:
            raise ValueError(f"trajectory {i} starts at t = {tr.t[0]!r}, expected 0")
        if tr.t.size > 1 and abs(tr.dt - h) > 1e-9 * h:
            raise ValueError(f"trajectory {i} has dt = {tr.dt!r}, simulation dt = {h!r}")
    P = np.stack([tr.p[: n + 1] for tr in trajectories])
    Q = np.stack([tr.q[: n + 1] for tr in trajectories])
    return trajectories, P, Q


def simulate_batch(case, params_list: Sequence[dict | None], trajectories, dt: float = 0.2,
                   t_final: float = 30.0, disturbances=(), *, tol: float = DEFAULT_TOL,
                   max_iter: int = DEFAULT_MAX_ITER, max_depth: int = DEFAULT_MAX_DEPTH,
                   event_substeps: int = DEFAULT_EVENT_SUBSTEPS,
                   event_window: float = DEFAULT_EVENT_WINDOW, substep_limits: bool = True,
                   w1=None, w2=None, on_error: str = "raise") -> BatchResult:
    """Simulate B scenarios (each its parameter dict and trajectory) in one vectorised run.

    ``trajectories``: a list of B :class:`LoadTrajectory` (or one, shared by all). The
    ``disturbances`` apply to every scenario. Results equal one-by-one :func:`simulate`.
    A step whose Newton iteration fails is redone in substeps (``result.reduced_steps``
    counts them per scenario). ``on_error="raise"`` (default): a scenario that fails even
    in the smallest substeps raises :class:`ConvergenceError`. ``on_error="nan"``: that
    scenario is given up, explicitly: ``result.failed[i]`` is True, ``result.errors[i]``
    says where and why, its traces are NaN from the failed step on and its objective is
    NaN; the others run on unaffected.
    """
    case = _get_case(case)
    h = _check_dt(dt)
    n = _n_steps(t_final, h)
    options = StepOptions(tol=tol, max_iter=max_iter, max_depth=max_depth,
                          event_substeps=event_substeps, event_window=event_window,
                          substep_limits=substep_limits)
    params_full = [case.validate_parameters(p) for p in params_list]
    B = len(params_full)
    if B == 0:
        raise ValueError("params_list is empty")
    trajectories, P, Q = _demand(case, trajectories, B, n, h, t_final)
    lb = case.load_bus_ids
    ev, net = grid_events(case, disturbances, h, n)
    fac = np.ones((n + 1, lb.size))  # factor valid for t >= t_k (right limit)
    for k in sorted(ev):
        for col, f in ev[k]:
            fac[k:, col] *= f
    model, eq = _model_for(case)
    networks = {k: (model.with_shunts(sh) if sh else model) for k, sh in net.items()}
    sp = model.scenario_params(eq, params_full)
    eng = make_engine(model, eq, sp, h, np.broadcast_to(case.base_load_p, (B, lb.size)),
                      np.broadcast_to(case.base_load_q, (B, lb.size)), options, on_error)
    zs = np.empty((B, n + 1, model.n))  # the points; the outputs are computed at the end

    def event(k):
        if k in networks:
            eng.set_model(networks[k])
        p, q = P[:, k] * fac[k], Q[:, k] * fac[k]
        changed = not (np.array_equal(p, eng.P) and np.array_equal(q, eng.Q))
        if k in networks or (changed if k == 0 else k in ev):
            eng.set_demand(p, q)
        zs[:, k] = eng.z

    event(0)
    # the demand arriving at t_k from the left (before an event at t_k) is row k x fac[k-1]
    left = np.concatenate([fac[:1], fac[:-1]])
    k = 0
    for stop in sorted({j for j in (*ev, *networks) if 0 < j <= n} | ({n} if n else set())):
        eng.run(P[:, k + 1:stop + 1] * left[k + 1:stop + 1], Q[:, k + 1:stop + 1]
                * left[k + 1:stop + 1], zs, k + 1)
        k = stop
        if k in ev or k in networks:
            event(k)
    return batch_result(case, model, eng, zs, h, params_full, [tr.seed for tr in trajectories],
                        w1=w1, w2=w2)


def lost_points(eng, n: int) -> np.ndarray:
    """(B, n+1) True where a given-up scenario (on_error="nan") has no point: from the
    step it failed at on."""
    return np.arange(n + 1)[None, :] >= np.where(eng.failed, eng.fail_step, n + 1)[:, None]


def scenario_objectives(case: Case, t: np.ndarray, vt: np.ndarray, omega: np.ndarray, *,
                        w1=None, w2=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f, iae_v, iae_w) of each scenario from its traces vt, omega (B, n+1, M): one
    :func:`run_objective` per scenario, so that a scenario's objective is the same
    arithmetic in any batch (and in :func:`simulate`)."""
    B, M = vt.shape[0], vt.shape[-1]
    f, iv, iw = np.empty(B), np.empty((B, M)), np.empty((B, M))
    for b in range(B):
        f[b], iv[b], iw[b] = run_objective(case, t, vt[b], omega[b], w1=w1, w2=w2)
    return f, iv, iw


def batch_result(case: Case, model: DaeModel, eng, zs: np.ndarray, h: float,
                 params_full: list[dict], seeds: list, *, w1=None, w2=None) -> BatchResult:
    """The :class:`BatchResult` of an engine's points ``zs`` (B, n+1, n_var) on the grid of
    step ``h``: outputs, NaN from a given-up scenario's failure on, and each scenario's
    objective (one code path for :func:`simulate_batch` and :class:`BatchStepper`, so their
    results are bitwise equal)."""
    B, n = zs.shape[0], zs.shape[1] - 1
    sl = model.sl
    vm_r, va_r = (a.reshape(B, n + 1, model.N) for a in model.outputs(zs.reshape(-1, model.n)))
    rec = {"vt": vm_r[:, :, model.mpos]}
    for key, name in (("omega", "omega"), ("delta", "delta"), ("efd", "Efd"), ("vr", "VR")):
        rec[key] = np.ascontiguousarray(zs[:, :, sl[name]])
    rec["pm"] = model.pm_machines(zs.reshape(-1, model.n), eng.sp.subset(
        np.repeat(np.arange(B), n + 1))).reshape(B, n + 1, model.M)
    failed = eng.failed.copy()
    if failed.any():  # given up (on_error="nan"): NaN from the failed step on
        gone = lost_points(eng, n)
        vm_r[gone] = np.nan
        va_r[gone] = np.nan
        for arr in rec.values():
            arr[gone] = np.nan
    t = np.arange(n + 1) * h
    f, iv, iw = scenario_objectives(case, t, rec["vt"], rec["omega"], w1=w1, w2=w2)
    return BatchResult(
        t=t, vm=vm_r, va=va_r, objective=f, iae_v=iv, iae_w=iw, params=params_full,
        seeds=list(seeds), machine_buses=case.machine_buses,
        bus_ids=case.bus_ids.copy(), iterations=eng.iterations.copy(), failed=failed,
        errors=list(eng.errors), reduced_steps=eng.reduced_steps.copy(),
        substeps=eng.substeps.copy(), **rec)


def simulate(case, params: dict | None, trajectory: LoadTrajectory, dt: float = 0.2,
             t_final: float = 30.0, disturbances=(), *, tol: float = DEFAULT_TOL,
             max_iter: int = DEFAULT_MAX_ITER, max_depth: int = DEFAULT_MAX_DEPTH,
             event_substeps: int = DEFAULT_EVENT_SUBSTEPS,
             event_window: float = DEFAULT_EVENT_WINDOW, substep_limits: bool = True, w1=None,
             w2=None) -> SimulationResult:
    """Simulate one scenario; see :func:`simulate_batch` (this is a batch of one).

    Non-convergence (even in the smallest substeps) raises :class:`ConvergenceError`
    naming the time and the residual.
    """
    return simulate_batch(case, [params], [trajectory], dt=dt, t_final=t_final,
                          disturbances=disturbances, tol=tol, max_iter=max_iter,
                          max_depth=max_depth, event_substeps=event_substeps,
                          event_window=event_window, substep_limits=substep_limits, w1=w1,
                          w2=w2)[0]


from .batch_stepper import BatchStepper  # noqa: E402  (they use the helpers above)
from .stepper import Stepper  # noqa: E402

__all__ = ["Fault", "LoadStep", "StepState", "SimulationResult", "BatchResult", "simulate",
           "simulate_batch", "Stepper", "BatchStepper", "ConvergenceError"]
