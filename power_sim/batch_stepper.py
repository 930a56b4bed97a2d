"""B runs of one horizon integrated block by block as their demand arrives: the plant node's
batch (``RunBatch``). :class:`BatchStepper` is :func:`power_sim.simulate_batch` cut where the
demand arrives: the same engine, the same calls on the same rows, the same result code, so
its results equal ``simulate_batch`` (and ``simulate``) bit for bit however the steps are
blocked.

A scenario that fails even in the smallest substeps is given up (``on_error="nan"``), the
others run on: :attr:`BatchStepper.failed` and :attr:`BatchStepper.errors` say which and why.
"""

from __future__ import annotations

import numpy as np

from .integrator import (
    DEFAULT_EVENT_SUBSTEPS,
    DEFAULT_EVENT_WINDOW,
    DEFAULT_MAX_DEPTH,
    DEFAULT_MAX_ITER,
    DEFAULT_TOL,
    StepOptions,
    make_engine,
)
from .results import BatchResult
from .simulation import (
    _check_dt,
    _get_case,
    _model_for,
    batch_result,
    lost_points,
    scenario_objectives,
)


class BatchStepper:
    """``BatchStepper(case, params_list, n_steps, dt=0.2)``: B scenarios at the equilibrium
    of the base load for their parameters. :meth:`run` integrates the next block of steps
    for all of them with the demand rows (B, S, n_load) of those steps; :meth:`outputs` gives
    the states of a range of steps; :meth:`result` the :class:`BatchResult` once the horizon
    is reached. :meth:`set_parameters` changes parameters of every scenario from the next
    block (set points kept, as :meth:`Stepper.set_parameters` with ``setpoints="keep"``)."""

    def __init__(self, case, params_list, n_steps: int, dt: float = 0.2, *,
                 tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER,
                 max_depth: int = DEFAULT_MAX_DEPTH,
                 event_substeps: int = DEFAULT_EVENT_SUBSTEPS,
                 event_window: float = DEFAULT_EVENT_WINDOW, substep_limits: bool = True):
        self.case = _get_case(case)
        self.dt = _check_dt(dt)
        if int(n_steps) < 1:
            raise ValueError(f"n_steps = {n_steps!r} must be >= 1")
        self.n_steps = int(n_steps)
        self.params = [self.case.validate_parameters(p) for p in params_list]
        if not self.params:
            raise ValueError("params_list is empty")
        self.B = len(self.params)
        self.model, self.eq = _model_for(self.case)
        options = StepOptions(tol=tol, max_iter=max_iter, max_depth=max_depth,
                              event_substeps=event_substeps, event_window=event_window,
                              substep_limits=substep_limits)
        nl = self.case.load_bus_ids.size
        self._eng = make_engine(self.model, self.eq,
                                self.model.scenario_params(self.eq, self.params), self.dt,
                                np.broadcast_to(self.case.base_load_p, (self.B, nl)),
                                np.broadcast_to(self.case.base_load_q, (self.B, nl)),
                                options, "nan")
        self._zs = np.empty((self.B, self.n_steps + 1, self.model.n))
        self._zs[:, 0] = self._eng.z
        self.next_step = 1  # the next step to integrate

    def start(self, p0, q0) -> None:
        """The demand of step 0 (B, n_load): an event if it is not the base load, as in
        :func:`simulate_batch` (a :class:`LoadModel`'s row 0 is the base load)."""
        p0, q0 = self._rows(p0, 1)[:, 0], self._rows(q0, 1)[:, 0]
        if not (np.array_equal(p0, self._eng.P) and np.array_equal(q0, self._eng.Q)):
            self._eng.set_demand(p0, q0)
        self._zs[:, 0] = self._eng.z

    def _rows(self, rows, steps: int) -> np.ndarray:
        nl = self.model.NL
        a = np.asarray(rows, dtype=float)
        if a.size != self.B * steps * nl:
            raise ValueError(f"demand of {a.size} values for {self.B} runs x {steps} steps x "
                             f"{nl} load buses")
        a = a.reshape(self.B, steps, nl)
        if not np.isfinite(a).all():
            raise ValueError("demand rows contain non-finite values")
        return a

    def run(self, p, q) -> None:
        """Integrate the next S steps with the demand (B, S, n_load) at their new points."""
        p = np.asarray(p, dtype=float)
        steps = p.shape[1] if p.ndim == 3 else p.size // (self.B * self.model.NL)
        if self.next_step + steps - 1 > self.n_steps:
            raise ValueError(f"steps {self.next_step}..{self.next_step + steps - 1} beyond the "
                             f"horizon of {self.n_steps} steps")
        self._eng.run(self._rows(p, steps), self._rows(q, steps), self._zs, self.next_step)
        self.next_step += steps

    def set_parameters(self, changes: dict) -> None:
        """``changes`` (name -> value) for every scenario from the next step integrated."""
        merged = [self.case.validate_parameters({**p, **{k: float(v) for k, v in
                                                         changes.items()}})
                  for p in self.params]
        new = self.model.scenario_params(self.eq, merged)
        eng = self._eng
        new.VREF, new.Pm0, new.Pmc = eng.sp.VREF.copy(), eng.sp.Pm0.copy(), eng.sp.Pmc.copy()
        self.params = merged
        eng.set_params(new)

    @property
    def failed(self) -> np.ndarray:
        return self._eng.failed.copy()

    @property
    def errors(self) -> list[str | None]:
        return list(self._eng.errors)

    @property
    def reduced_steps(self) -> np.ndarray:
        return self._eng.reduced_steps.copy()

    def outputs(self, first: int, count: int) -> dict[str, np.ndarray]:
        """States of steps first .. first+count-1, each array (count, B, ...): vm, va
        (buses), vt, omega, efd, pm (machines)."""
        m = self.model
        z = np.ascontiguousarray(self._zs[:, first:first + count].transpose(1, 0, 2))
        flat = z.reshape(-1, m.n)
        vm, va = m.outputs(flat)
        sp = self._eng.sp.subset(np.tile(np.arange(self.B), count))
        shape = (count, self.B)
        return {"vm": vm.reshape(*shape, m.N), "va": va.reshape(*shape, m.N),
                "vt": vm[:, m.mpos].reshape(*shape, m.M),
                "omega": z[:, :, m.sl["omega"]], "efd": z[:, :, m.sl["Efd"]],
                "pm": m.pm_machines(flat, sp).reshape(*shape, m.M)}

    def _check_complete(self) -> None:
        if self.next_step <= self.n_steps:
            raise ValueError(f"step {self.next_step} of {self.n_steps} not integrated yet")

    def result(self, seeds=None) -> BatchResult:
        """The runs' :class:`BatchResult` (objectives of eq. (20)) once every step is in."""
        self._check_complete()
        return batch_result(self.case, self.model, self._eng, self._zs, self.dt, self.params,
                            list(seeds) if seeds is not None else [None] * self.B)

    def objectives(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f, iae_v, iae_w) of every run once every step is in: :meth:`result`'s
        objective, iae_v and iae_w bit for bit (the same traces through the same
        :func:`scenario_objectives`), without the other records :meth:`result` builds
        (all buses' voltages and angles, Efd, Pm ... of every step), which the plant, having
        published the states block by block, does not need: a third of result's cost."""
        self._check_complete()
        m = self.model
        zs = self._zs
        vt = m.terminal_voltages(zs)
        omega = np.ascontiguousarray(zs[:, :, m.sl["omega"]])
        if self._eng.failed.any():
            gone = lost_points(self._eng, self.n_steps)
            vt[gone] = np.nan
            omega[gone] = np.nan
        return scenario_objectives(self.case, np.arange(self.n_steps + 1) * self.dt, vt, omega)
