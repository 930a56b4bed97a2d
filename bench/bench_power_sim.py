"""Benchmark of power_sim: one 30 s scenario, the paper's 128-run screening as one batch,
and the same 128 runs one at a time (``make bench`` or ``python bench/bench_power_sim.py``).

Scenarios: the 2^7 factorial of the paper's Table I (KA8, KA6, KA3, KA2, KA1 at 25/500,
R2, R1 at 0.02/0.1), seeds 0..127, lambda = 0.5 %, m_max = 0.2 %/s, dt = 0.2 s, 30 s.
Two columns: the compiled residual (power_sim/_rhs_kernel.c, the default) and, as the
baseline, the numpy reference path of the same code (POWER_SIM_KERNEL=numpy, run in a
child process).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from timing import best_of  # noqa: E402

import power_sim as ps  # noqa: E402


def screening_design() -> list[dict[str, float]]:
    names = ["KA8", "KA6", "KA3", "KA2", "KA1", "R2", "R1"]
    levels = {"KA": (25.0, 500.0), "R": (0.02, 0.1)}
    out = []
    for combo in itertools.product((0, 1), repeat=len(names)):
        out.append({n: levels["KA" if n.startswith("KA") else "R"][c]
                    for n, c in zip(names, combo, strict=True)})
    return out


def measure(batch_size: int, repeat: int) -> dict:
    """Every figure of the benchmark for the residual backend of this process."""
    case = ps.load_case("ieee14")
    dt, tf = 0.2, 30.0
    n = int(round(tf / dt))
    lm = ps.LoadModel(penetration=0.005, slope_max=0.002)
    design = (screening_design() * (batch_size // 128 + 1))[:batch_size]
    trajs = [lm.sample(case, s, n, dt) for s in range(batch_size)]
    ps.simulate(case, design[0], trajs[0], dt=dt, t_final=tf)  # warm-up (model, caches)

    t_one, one = best_of(lambda: ps.simulate(case, None, trajs[0], dt=dt, t_final=tf), repeat)

    def stepper_run():  # the plant node's use: one Stepper fed the trajectory row by row
        st = ps.Stepper(case, None, dt=dt)
        for k in range(1, n + 1):
            st.step(trajs[0].p[k], trajs[0].q[k])
        return st

    t_step, _ = best_of(stepper_run, repeat)
    t_batch, batch = best_of(
        lambda: ps.simulate_batch(case, design, trajs, dt=dt, t_final=tf), repeat)
    t0 = time.perf_counter()
    loop = [ps.simulate(case, p, tr, dt=dt, t_final=tf) for p, tr in zip(design, trajs,
                                                                         strict=True)]
    t_loop = time.perf_counter() - t0
    same = all(np.array_equal(batch[i].vt, loop[i].vt) and batch.objective[i] == loop[i].objective
               for i in range(batch_size))
    its = batch.iterations / n
    return {"backend": ps.kernel.BACKEND, "n_steps": n, "dt": dt, "t_final": tf,
            "batch": batch_size, "t_one": t_one, "t_step": t_step, "t_batch": t_batch,
            "t_loop": t_loop, "same": same, "its_mean": float(its.mean()),
            "its_max": float(its.max()), "objective_one": float(one.objective),
            "objectives": batch.objective.tolist()}


def reference(args) -> dict | None:
    """The same figures from the numpy reference path, in a child process (the backend is
    chosen at import: POWER_SIM_KERNEL=numpy)."""
    env = {**os.environ, "POWER_SIM_KERNEL": "numpy"}
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--json", "--batch",
                          str(args.batch), "--repeat", str(args.repeat)], env=env,
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        print(f"  (numpy reference run failed: {out.stderr.strip()[-300:]})")
        return None
    return json.loads(out.stdout)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--repeat", type=int, default=5, help="timing repeats (best is reported)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON only")
    ap.add_argument("--no-reference", action="store_true",
                    help="skip the numpy reference path's column")
    args = ap.parse_args(argv)
    fig = measure(args.batch, args.repeat)
    if args.json:
        print(json.dumps(fig))
        return 0 if fig["same"] else 1
    ref = None if (args.no_reference or fig["backend"] == "numpy") else reference(args)
    B, n, tf = fig["batch"], fig["n_steps"], fig["t_final"]
    print(f"power_sim benchmark: IEEE 14, dt = {fig['dt']} s, t_final = {tf} s, {n} steps, "
          f"{os.cpu_count()} CPUs, numpy {np.__version__}; best of {args.repeat}")
    cols = [fig] + ([ref] if ref else [])
    head = "".join(f"{c['backend'] + ' residual':>22s}" for c in cols)
    print(f"  {'':34s}{head}")

    def row(label, fmt):
        print(f"  {label:34s}" + "".join(f"{fmt(c):>22s}" for c in cols))

    row("one scenario", lambda c: f"{c['t_one'] * 1e3:.1f} ms")
    row("  simulated s per wall s", lambda c: f"{tf / c['t_one']:.0f}")
    row("one scenario, Stepper loop", lambda c: f"{c['t_step'] * 1e3:.1f} ms")
    row("  per step", lambda c: f"{c['t_step'] / n * 1e3:.3f} ms")
    row(f"batch of {B} (one call)", lambda c: f"{c['t_batch']:.3f} s")
    row("  scenarios per s", lambda c: f"{B / c['t_batch']:.1f}")
    row("  simulated s per wall s", lambda c: f"{B * tf / c['t_batch']:.0f}")
    row(f"{B} one at a time (loop)", lambda c: f"{c['t_loop']:.3f} s")
    row("  scenarios per s", lambda c: f"{B / c['t_loop']:.1f}")
    row("batch speed-up over loop", lambda c: f"{c['t_loop'] / c['t_batch']:.1f} x")
    row("batch == one-by-one", lambda c: "bitwise" if c["same"] else "NO")
    row("Newton iterations per step", lambda c: f"{c['its_mean']:.2f} (max {c['its_max']:.2f})")
    obj = np.array(fig["objectives"])
    print(f"  objective over the design: mean {obj.mean():.5f}, min {obj.min():.5f}, "
          f"max {obj.max():.5f} (pu s; seeds 0..{B - 1})")
    if ref:
        diff = np.max(np.abs(obj - np.array(ref["objectives"])) / obj)
        print(f"  c vs numpy: one scenario {ref['t_one'] / fig['t_one']:.2f}x faster; largest "
              f"relative objective difference over the design {diff:.1e}")
    print(f"  targets: one scenario < 20 ms ({'met' if fig['t_one'] < 0.02 else 'MISSED'}), "
          f"128-run batch < 1 s ({'met' if fig['t_batch'] < 1.0 else 'MISSED'})")
    return 0 if fig["same"] and (ref is None or ref["same"]) else 1


if __name__ == "__main__":
    sys.exit(main())
