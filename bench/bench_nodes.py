"""Benchmark: the 128-run screening through the ROS 2 nodes vs in-process power_sim.

Prints, in one run and side by side:
- in-process: power_sim.simulate_batch on the 128 scenarios (the baseline);
- the nodes, one run per goal (run_episode, the path before chunks), 1 and 2 workers;
- the nodes, chunks of runs (run_batch: a free worker gets its share of what is left, the
  plant integrates sub-batches of batch_size runs in lock step with one message per block
  of steps_per_message steps), 1 and 2 workers, and 1 worker with other block lengths;
- across network namespaces (root; grid_tuning.nodes.netns_lab): the tuner in one, each
  worker in another, discovery and data over a veth bridge, UDP only; 1 and 2 workers;
  and 2 workers with 20 ms delay and 1 % loss on every frame, by tc netem where the kernel
  has it and by the lab's user-space link (grid_tuning.nodes.link_emulator), which also
  runs without delay to show its own cost;
each path ``--repeat`` times (median and range), and checks that every objective equals
the in-process one bit for bit. Workers are plant+load processes over localhost DDS, the
tuner is this process. Targets (issue 14): chunks with 1 worker within 1.5x of in-process;
2 workers faster than 1.

    .venv/bin/python bench/bench_nodes.py [--runs 128] [--t-final 30] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from timing import best_of


def screening_specs(runs: int):
    from doe_tuner.designs import full_factorial_2k
    from grid_tuning.experiment.config import load_config
    from grid_tuning.experiment.pipeline import run_seed
    from grid_tuning.experiment.runs import RunSpec

    config = load_config()
    design = full_factorial_2k({n: (f.low, f.high) for n, f in config.factors.items()})
    rows = design.natural[list(config.factors)].to_dict("records")[:runs]
    return [RunSpec(run_id=i + 1, seed=run_seed(config.seed, "screening", i),
                    parameters={**config.normal_parameters, **row})
            for i, row in enumerate(rows)]


def in_process(specs, t_final: float, dt: float, repeat: int = 3):
    """The baseline: sampling and one simulate_batch call, best of ``repeat``."""
    import power_sim

    case = power_sim.load_case("ieee14")
    model = power_sim.LoadModel()
    n = int(round(t_final / dt))
    def sample_and_simulate():
        trajectories = [model.sample(case, s.seed, n, dt) for s in specs]
        return power_sim.simulate_batch(case, [s.parameters for s in specs], trajectories,
                                        dt=dt, t_final=t_final)

    wall, batch = best_of(sample_and_simulate, repeat)
    return wall, np.asarray(batch.objective)


def distributed(specs, workers: int, t_final: float, dt: float, chunk_runs: int = 0,
                plant_args=()):
    from domain_coordinator import domain_id
    from rclpy.parameter import Parameter

    from grid_tuning.nodes.tuner_node import TunerNode
    from grid_tuning.ros.launch import ProcessGroup, worker_processes
    from grid_tuning.ros.session import ros_session

    args = ["-p", f"dt:={dt}", "-p", f"t_final:={t_final}", *plant_args]
    with domain_id() as domain:
        group = ProcessGroup(worker_processes(workers, args),
                             env={"ROS_DOMAIN_ID": str(domain)})
        started = time.perf_counter()
        with group, ros_session("bench_tuner", domain_id=domain) as session:
            tuner = TunerNode(context=session.context, parameter_overrides=[
                Parameter("chunk_runs", value=chunk_runs)])
            session.executor.add_node(tuner)
            dispatcher = tuner.make_dispatcher(session.executor)
            try:
                dispatcher.wait_for_workers(workers)
                ready = time.perf_counter()
                outcomes = dispatcher.run("screening", specs)
                done = time.perf_counter()
            finally:
                # before the session's context ends: Fast DDS hung (a timer's unregistering
                # waiting for the participant's event thread) when the action clients were
                # left to be destroyed at interpreter exit
                dispatcher.destroy()
                tuner.destroy_node()
    return ready - started, done - ready, np.array([o.objective for o in outcomes])


def paths(runs: int):
    """(name, workers, chunk_runs, plant arguments) of every node path measured."""
    chunks = [("ROS 2 nodes, one run per goal, 1 worker", 1, 0, ()),
              ("ROS 2 nodes, one run per goal, 2 workers", 2, 0, ()),
              ("ROS 2 nodes, chunks, 1 worker", 1, runs, ()),
              ("ROS 2 nodes, chunks, 2 workers", 2, runs, ())]
    for block in (1, 150):
        chunks.append((f"  chunks, 1 worker, {block} step{'s' if block > 1 else ''}/message",
                       1, runs, ("-p", f"steps_per_message:={block}")))
    chunks.append(("  chunks, 1 worker, batch_size 128", 1, runs, ("-p", "batch_size:=128")))
    return chunks


#: (workers, link, delay [ms], loss [%]) of the rows across namespaces.
LAB_ROWS = ((1, "bridge", 0, 0), (2, "bridge", 0, 0), (2, "bridge", 20, 1),
            (2, "emulated", 0, 0), (2, "emulated", 20, 1))


def across_namespaces(specs, workers: int, t_final: float, link: str, delay_ms: float,
                      loss_percent: float):
    """(start-up, wall, equal to in-process, bytes received by the tuner, frames the link
    dropped) with the tuner and the workers in their own network namespaces (the runs of
    ``specs`` must be the default plan's screening, which the lab's tuner runs)."""
    from domain_coordinator import domain_id

    from grid_tuning.nodes import netns_lab
    from grid_tuning.ros.launch import ProcessGroup

    hosts = ["tuner", *(f"w{i}" for i in range(workers))]
    with domain_id() as domain, netns_lab.NetnsLab(hosts, link, delay_ms, loss_percent) as lab:
        nodes = [n for i in range(workers) for n in netns_lab.worker_nodes(lab, f"w{i}", i)]
        with ProcessGroup(nodes, env=lab.env(domain)):
            before = lab.bytes("tuner")[0]
            result = netns_lab.run_tuner(lab, domain, "--runs", str(len(specs)), "--workers",
                                         str(workers), "--default-plan", "--t-final",
                                         str(t_final))
            received = lab.bytes("tuner")[0] - before
    # the lab's tuner sets the plan's model readings and load model on the workers: the
    # reference is the in-process run of the same readings
    expected = netns_lab.in_process_objectives(result["runs"], result["t_final"],
                                               result["dt"], quick=False)
    equal = [r["objective"] for r in result["runs"]] == expected
    return (result["discovery"], result["wall"], equal, received,
            lab.link_counts.get("dropped"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=128)
    parser.add_argument("--t-final", type=float, default=30.0)
    parser.add_argument("--dt", type=float, default=0.2)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--chunks-only", action="store_true",
                        help="only the in-process baseline and the chunked paths over localhost "
                             "(not one run per goal, not across namespaces)")
    args = parser.parse_args()
    specs = screening_specs(args.runs)
    base, reference = in_process(specs, args.t_final, args.dt)
    rows = [("in-process power_sim batch (baseline, best of 3)", [0.0], [base], True)]
    for name, workers, chunk_runs, plant_args in paths(args.runs):
        if args.chunks_only and not chunk_runs:
            continue
        startups, walls, equal = [], [], True
        for _ in range(args.repeat):
            startup, wall, objectives = distributed(specs, workers, args.t_final, args.dt,
                                                    chunk_runs, plant_args)
            startups.append(startup)
            walls.append(wall)
            equal = equal and bool(np.array_equal(objectives, reference))
        rows.append((name, startups, walls, equal))
    from grid_tuning.nodes import netns_lab

    crossed, dropped = {}, {}
    for workers, link, delay, loss in LAB_ROWS if not args.chunks_only else ():
        name = (f"across namespaces, {'user-space link' if link == 'emulated' else 'chunks'}, "
                f"{workers} worker{'s' if workers > 1 else ''}"
                + (f", {delay} ms + {loss} % loss" if delay or loss else "")
                + (" (tc netem)" if link == "bridge" and (delay or loss) else ""))
        reason = netns_lab.link_unavailable(link, delay, loss)
        if reason:
            print(f"{name}: skipped ({reason})")
            continue
        startups, walls, equal = [], [], True
        for _ in range(args.repeat):
            startup, wall, same, received, lost = across_namespaces(
                specs, workers, args.t_final, link, delay, loss)
            startups.append(startup)
            walls.append(wall)
            equal = equal and same
            crossed[name] = received
            if lost is not None:
                dropped.setdefault(name, []).append(lost)
        rows.append((name, startups, walls, equal))
    print(f"\n{len(specs)} screening runs of {args.t_final:g} s at dt = {args.dt:g} s "
          f"(seeds from seeds.base of config/experiment.toml); median of {args.repeat} "
          "(range) for the node paths")
    print(f"{'path':<50} {'start-up [s]':>12} {'runs [s]':>18} {'per run [ms]':>13} "
          f"{'x baseline':>10} {'bitwise equal':>14}")
    medians = {}
    for name, startups, walls, equal in rows:
        wall = statistics.median(walls)
        medians[name] = wall
        spread = f"({min(walls):.2f}-{max(walls):.2f})" if len(walls) > 1 else ""
        print(f"{name:<50} {statistics.median(startups):12.2f} {wall:6.2f} {spread:>11} "
              f"{1000 * wall / len(specs):13.1f} {wall / base:10.2f} {str(equal):>14}")
    for name, received in crossed.items():
        print(f"{name}: the tuner's interface received {received / 1e3:.0f} kB "
              f"({received / len(specs):.0f} B per run)"
              + (f"; the link dropped {', '.join(map(str, dropped[name]))} frames"
                 if name in dropped else ""))
    one, two = (medians["ROS 2 nodes, chunks, 1 worker"],
                medians["ROS 2 nodes, chunks, 2 workers"])
    print(f"\ntargets: chunks with 1 worker within 1.5x of in-process: {one / base:.2f}x; "
          f"2 workers faster than 1: {two < one} ({one / two:.2f}x speed-up)")
    before = [medians.get(f"ROS 2 nodes, one run per goal, {n}") for n in ("1 worker",
                                                                            "2 workers")]
    if None not in before:
        print(f"one run per goal, before: {before[0] / base:.1f}x and {before[1] / base:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
