"""The plant's book-keeping of a chunk of runs (``RunBatch``), without ROS.

A chunk (the runs of one goal) is integrated in sub-batches of at most ``batch_size`` runs,
one after the other; each sub-batch is one :class:`power_sim.BatchStepper` fed in lock step
with the demand blocks of ``load_node`` (``LoadDemandBatch``: every run's rows for a block
of steps). A block is integrated only once it is here, and every block is integrated with
its own rows, so a sub-batch's results equal :func:`power_sim.simulate_batch` of the same
runs bit for bit, whatever the transport did; which runs share a sub-batch does not matter
either (the engine steps each scenario on its own).

:class:`SubBatch` holds one sub-batch: the blocks received, the next step, what was asked
for, the live parameter changes that hit it; :func:`plan_chunk` checks a goal and cuts it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from grid_tuning.nodes import common


@dataclass(frozen=True)
class BatchRun:
    """One run of a chunk: what its goal asked for."""

    run_id: int
    attempt: int
    seed: int
    parameters: dict[str, float]  # the full controller parameter set it starts with


def plan_chunk(goal, case, batch_size: int) -> list[list[BatchRun]]:
    """The goal's runs (RunBatch goal fields), validated, cut into sub-batches of at most
    ``batch_size``; a ValueError naming what is wrong."""
    n = len(goal.run_ids)
    if n == 0:
        raise ValueError("the goal has no runs")
    if len(goal.attempts) != n or len(goal.seeds) != n:
        raise ValueError(f"{n} run ids but {len(goal.attempts)} attempts and "
                         f"{len(goal.seeds)} seeds")
    if len(set(goal.run_ids)) != n:
        raise ValueError("a run id appears twice in the goal")
    names = list(goal.parameter_names)
    values = np.asarray(goal.parameter_values, dtype=float)
    if values.size != n * len(names):
        raise ValueError(f"{values.size} parameter values for {n} runs x {len(names)} "
                         "parameters")
    unknown = [name for name in names if name not in case.controller_parameters()]
    if unknown:
        raise ValueError(f"unknown parameter {', '.join(unknown)}; the plant's controller "
                         "parameters: " + ", ".join(case.controller_parameters()))
    runs = []
    for index, run_id in enumerate(goal.run_ids):
        given = dict(zip(names, values[index * len(names):(index + 1) * len(names)].tolist(),
                         strict=True))
        try:
            parameters = case.validate_parameters(given)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"run {run_id}: {exc}") from None
        runs.append(BatchRun(int(run_id), int(goal.attempts[index]), int(goal.seeds[index]),
                             {k: float(v) for k, v in parameters.items()}))
    size = max(1, int(batch_size))
    return [runs[i:i + size] for i in range(0, n, size)]


@dataclass
class SubBatch:
    """Runs integrated together, in lock step with their demand blocks."""

    batch_id: int
    runs: list[BatchRun]
    stepper: object | None  # power_sim.BatchStepper (None until set up)
    n_steps: int
    dt: float
    next_step: int = 1
    blocks: dict[int, tuple[np.ndarray, np.ndarray, int]] = field(default_factory=dict)
    requested_until: int = 1  # the steps asked for so far end before this one
    requested_at: float = -math.inf
    last_progress: float = field(default_factory=time.monotonic)
    changed_step: int = 0  # first step integrated with parameters other than the goal's
    changed: str = ""

    @classmethod
    def start(cls, batch_id: int, runs: list[BatchRun], case, n_steps: int, dt: float,
              before_set_up=None):
        """The sub-batch of ``runs`` with its stepper set up; ``before_set_up(sub)`` is
        called first (the plant asks for the demand there: the load node draws it while
        the stepper is set up, instead of after)."""
        import power_sim

        sub = cls(batch_id, runs, None, n_steps, dt)
        if before_set_up is not None:
            before_set_up(sub)
        sub.stepper = power_sim.BatchStepper(case, [r.parameters for r in runs], n_steps,
                                             dt=dt)
        return sub

    @property
    def run_ids(self) -> list[int]:
        return [r.run_id for r in self.runs]

    @property
    def keys(self) -> list[tuple[int, int]]:
        return [(r.run_id, r.attempt) for r in self.runs]

    @property
    def done(self) -> bool:
        return self.next_step > self.n_steps

    def add_demand(self, msg) -> bool:
        """Keep a LoadDemandBatch's block if it is this sub-batch's and still needed."""
        if (msg.batch_id != self.batch_id
                or list(zip(msg.run_ids, msg.attempts, strict=False)) != self.keys
                or msg.first_step < self.next_step or msg.steps == 0
                or msg.first_step + msg.steps - 1 > self.n_steps):
            return False
        shape = (msg.steps, len(self.runs), -1)
        p = np.asarray(msg.p, dtype=np.float64).reshape(shape).transpose(1, 0, 2)
        q = np.asarray(msg.q, dtype=np.float64).reshape(shape).transpose(1, 0, 2)
        self.blocks[msg.first_step] = (p, q, msg.steps)
        return True

    def ready(self) -> bool:
        return self.next_step in self.blocks

    def advance(self) -> tuple[int, int]:
        """Integrate the block that starts at the next step: its (first step, steps)."""
        p, q, steps = self.blocks.pop(self.next_step)
        first = self.next_step
        self.stepper.run(p, q)
        self.next_step += steps
        self.last_progress = time.monotonic()
        return first, steps

    def next_request(self, force: bool = False) -> tuple[int, int] | None:
        """(first step, count) to ask the load node for now, or None: the next
        :data:`common.DEMAND_BLOCK` steps when less than half a block is left asked for
        (or, with ``force``, from the next step missing)."""
        if force:
            first = self.next_step
            while first in self.blocks:
                first += self.blocks[first][2]
        elif (self.requested_until > self.n_steps
              or self.requested_until - self.next_step >= common.DEMAND_BLOCK // 2):
            return None
        else:
            first = self.requested_until
        if first > self.n_steps:
            return None
        count = min(common.DEMAND_BLOCK, self.n_steps - first + 1)
        self.requested_until = max(self.requested_until, first + count)
        self.requested_at = time.monotonic()
        return first, count

    def note_change(self, changes: dict[str, float]) -> None:
        """A live parameter set: every run of the sub-batch from the next step."""
        self.stepper.set_parameters(changes)
        if not self.changed_step:
            self.changed_step = self.next_step
            self.changed = ", ".join(f"{k} -> {v:g}" for k, v in changes.items())

    def parameters_in_force(self) -> list[dict[str, float]]:
        return [dict(p) for p in self.stepper.params]

    def outcomes(self, case, t_final: float, message_type):
        """(RunObjective messages of the runs that finished, [(run id, why) of those given
        up]) once every step is in."""
        # only the objectives: the states went out block by block (the full result
        # would build every bus's records again, on the plant's critical path)
        stepper = self.stepper
        objective, iae_v, iae_w = stepper.objectives()
        gone, errors, reduced = stepper.failed, stepper.errors, stepper.reduced_steps
        finished, failed = [], []
        for index, run in enumerate(self.runs):
            if gone[index]:
                failed.append((run.run_id, errors[index] or "no convergence"))
                continue
            finished.append(objective_fields(
                message_type, case, run_id=run.run_id, attempt=run.attempt, seed=run.seed,
                parameters=run.parameters, objective=objective[index], iae_v=iae_v[index],
                iae_w=iae_w[index], t_final=t_final, dt=self.dt, n_steps=self.n_steps,
                changed_step=self.changed_step, reduced_steps=reduced[index]))
        return finished, failed


def objective_fields(message_type, case, *, run_id, attempt, seed, parameters, objective,
                     iae_v, iae_w, t_final, dt, n_steps, changed_step, reduced_steps):
    """A RunObjective message (eq. (20) and its terms) of one run."""
    machine_buses = [int(b) for b in case.machine_buses]
    names = list(parameters)
    msg = message_type(
        run_id=run_id, attempt=attempt, seed=seed, parameter_names=names,
        parameter_values=[float(parameters[n]) for n in names], machine_bus_ids=machine_buses,
        iae_voltage=[float(x) for x in iae_v], iae_speed=[float(x) for x in iae_w],
        weight_voltage=np.ones(len(machine_buses)).tolist(),
        weight_speed=np.asarray(case.generator_mask, dtype=float).tolist(),
        objective=float(objective), t_final=t_final, dt=dt, steps=n_steps,
        reduced_steps=int(reduced_steps), parameters_changed_step=changed_step)
    msg.header.stamp = common.sim_stamp(n_steps * dt)
    return msg


def state_message(message_type, sub: SubBatch, case, first: int, count: int,
                  parameter_names: list[str]):
    """The PlantStateBatch of steps first .. first+count-1 of ``sub``."""
    out = sub.stepper.outputs(first, count)
    params = sub.parameters_in_force()
    msg = message_type(
        run_ids=sub.run_ids, attempts=[r.attempt for r in sub.runs], first_step=first,
        steps=count, dt=sub.dt, bus_ids=[int(b) for b in case.bus_ids],
        vm=common.float_array(out["vm"]), va=common.float_array(out["va"]),
        machine_bus_ids=[int(b) for b in case.machine_buses],
        vt=common.float_array(out["vt"]), omega=common.float_array(out["omega"]),
        efd=common.float_array(out["efd"]), pm=common.float_array(out["pm"]),
        parameter_names=list(parameter_names),
        parameter_values=[float(p[n]) for p in params for n in parameter_names])
    msg.header.stamp = common.sim_stamp((first + count - 1) * sub.dt)
    return msg
