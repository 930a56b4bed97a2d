"""The fault matrix: the quick experiment through real node processes, once per fault, must
complete (exit 0) with results equal to the unfaulted run on the same seed, and say what
happened; its log must re-analyse to the same results.

Faults (issue 11): SIGKILL of a plant, of a load node and of the recorder, each mid-phase
(the other worker mid-episode) and between phases (the next phase starts with it);
SIGSTOP of a plant for 30 s then SIGCONT (the plant is used again once it beats again);
a live ``gridtune param set`` of a parameter that is no factor of the plan. SIGKILL of the
experiment itself, followed by a new experiment in the same domain, is in
test_experiment_kill.py. The unfaulted reference is the in-process run (power_sim's
batched integrator, another path than the nodes).
"""

from __future__ import annotations

import pytest
from fault_drills import (
    KILLS,
    Drill,
    comparable,
    kill_twice,
    param_set,
    reference,
    run_drill,
    stop,
)

from grid_tuning.cli import main
from grid_tuning.experiment.results_json import read_results_json

DRILLS = [
    Drill("no fault", "screening", None, None),
    *KILLS,
    # paced (1 s a run) so that the set lands while runs are going on
    Drill("live param set of a non-factor", "screening", 2,
          param_set("/worker_0/plant", "KA3", "5000"),
          overrides={"execution.step_period": "0.02"}),
]


@pytest.fixture(scope="module")
def unfaulted(tmp_path_factory):
    return reference(tmp_path_factory.mktemp("reference"))


def _check(result, unfaulted, tmp_path):
    assert result.code == 0, result.error
    assert comparable(result.results) == unfaulted
    recording = result.execution["recording"]
    assert recording["reproducible"], recording["statement"]
    assert main(["analyze", "mcap", str(result.out / "experiment.mcap"), "--out",
                 str(tmp_path / "again"), "--no-report"]) == 0
    assert comparable(read_results_json(tmp_path / "again" / "results.json")) == unfaulted


@pytest.mark.parametrize("drill", DRILLS, ids=[d.name for d in DRILLS])
def test_the_experiment_survives(drill, unfaulted, tmp_path, ros_domain_id):
    result = run_drill(drill, tmp_path / "out", ros_domain_id)
    _check(result, unfaulted, tmp_path)
    execution = result.execution
    if "SIGKILL" in drill.name:
        victim = "recorder" if "recorder" in drill.name else drill.name.split()[0]
        assert any(f"{victim} (pid" in fault and "killed by signal 9" in fault
                   and "restarted" in fault for fault in execution["faults"]), execution
    if "recorder" in drill.name:  # a new segment, and the log says what it holds
        segments = execution["recording"]["segments"]
        assert [s["file"] for s in segments][:2] == ["experiment.mcap", "experiment_1.mcap"]
        assert "experiment_1.mcap" in execution["recording"]["statement"]
    if drill.name == "no fault":  # (a starved machine may still repeat a silent worker's run)
        assert execution["faults"] == []
        assert all("fell silent" in r["reason"] for r in execution["repeated"])
    if "param set" in drill.name:  # the set took effect during the experiment (logged)
        assert _parameter_set_in_log(result.out, "/worker_0/plant", "KA3", 5000.0)


def _parameter_set_in_log(out, node: str, name: str, value: float) -> bool:
    from grid_tuning.recording import read_messages

    return any(event.node == node and any(p.name == name and p.value.double_value == value
                                          for p in event.changed_parameters)
               for _, _, _, event in read_messages(out / "experiment.mcap",
                                                   ["/parameter_events"]))


def test_a_plant_stopped_for_30_s_is_used_again(unfaulted, tmp_path, ros_domain_id):
    """SIGSTOP of /worker_0/plant for 30 s, then SIGCONT: its run is repeated on
    /worker_1 once its heartbeat stops (3 s), the experiment goes on, and after the 30 s
    the plant (never restarted: it did not die) runs episodes again. Paced (1.5 s a run) so
    that the plan outlasts the stop."""
    from grid_tuning.recording import iter_raw_messages

    drill = Drill("plant SIGSTOP 30 s", "screening", 2, stop("/worker_0/plant", 30.0),
                  overrides={"execution.step_period": "0.03"})
    result = run_drill(drill, tmp_path / "out", ros_domain_id)
    _check(result, unfaulted, tmp_path)
    repeated = result.execution["repeated"]
    assert any(r["worker"] == "/worker_0/plant" and "fell silent" in r["reason"]
               for r in repeated), repeated
    assert not result.execution["faults"]  # nothing died, nothing was restarted
    # objectives /worker_0 published after it was continued (publish times: wall clock)
    resumed = (result.injected_wall + 30.0) * 1e9
    after = [m for path in ("experiment.mcap",) for m in iter_raw_messages(
        result.out / path, ["/worker_0/run_objective"]) if m.publish_time_ns > resumed]
    assert len(after) >= 2, f"/worker_0 ran {len(after)} episode(s) after SIGCONT"
    accepted = [run for runs in result.results["runtime"]["runs"].values() for run in runs
                if run["worker"] == "/worker_0/plant" and run["attempt"] == 1]
    assert accepted


def test_a_hung_recorder_is_replaced(unfaulted, tmp_path, ros_domain_id):
    """SIGSTOP of the recorder, never continued: its heartbeat stops, and after HUNG_AFTER
    the experiment kills it and records on into the next segment, as for a dead one
    (before, nothing noticed until the end). Paced (1.5 s a run) so that the plan outlasts
    the silence; the log still re-analyses to the unfaulted results."""
    from grid_tuning.nodes.recording_keeper import HUNG_AFTER

    drill = Drill("recorder SIGSTOP", "screening", 2, stop("/recorder", 600.0),
                  overrides={"execution.step_period": "0.03"})
    result = run_drill(drill, tmp_path / "out", ros_domain_id)
    _check(result, unfaulted, tmp_path)
    faults = result.execution["faults"]
    hung = [f for f in faults if f.startswith("/recorder hung (no heartbeat for")]
    assert hung, faults
    assert float(hung[0].split("for ")[1].split(" s")[0]) >= HUNG_AFTER
    assert any("killed by signal 9" in f and "restarted, writing experiment_1.mcap" in f
               for f in faults), faults
    assert [s["file"] for s in result.execution["recording"]["segments"]][:2] == [
        "experiment.mcap", "experiment_1.mcap"]


def test_under_a_cpu_hog(unfaulted, tmp_path, ros_domain_id):
    """Two busy processes beside the experiment (one per core of the CI machine): the
    recorder and the nodes are starved, receive order is shuffled by retransmissions, and
    still the log re-analyses to the unfaulted results (a re-analysis that read by receive
    time and started a run afresh at step 0 lost steps: 'have 87 of 151 steps')."""
    import subprocess
    import sys

    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        result = run_drill(Drill("CPU hog", "screening", None, None), tmp_path / "out",
                           ros_domain_id)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    _check(result, unfaulted, tmp_path)


def test_a_log_that_cannot_be_completed_is_said_so_loudly(unfaulted, tmp_path, capsys,
                                                           ros_domain_id):
    """The recorder killed twice with one restart allowed: the experiment's results are
    still right (exit 0, equal to the unfaulted ones), but the log misses what followed
    the second kill, and the summary and the report say so, naming the runs, instead of
    claiming that the log reproduces results.json (they did, with 7 messages in it)."""
    drill = Drill("recorder SIGKILL twice, 1 restart", "screening", 2, kill_twice("/recorder"),
                  overrides={"execution.restarts": "1"})
    lines: list[str] = []
    result = run_drill(drill, tmp_path / "out", ros_domain_id, log=lines.append)
    assert result.code == 0, result.error
    assert comparable(result.results) == unfaulted
    recording = result.execution["recording"]
    assert not recording["reproducible"] and recording["missing_runs"]
    assert "does NOT hold" in recording["statement"]
    assert "will not reproduce results.json" in recording["statement"]
    assert any(line.startswith("WARNING: ") and "does NOT hold" in line for line in lines)
    report = (result.out / "report.md").read_text()
    assert "does NOT hold" in report and "reproduces results.json" not in report
    missing = ", ".join(str(i) for i in recording["missing_runs"])
    assert missing in recording["statement"]


def test_plants_that_die_at_every_start_end_the_experiment_at_once_saying_why(
        tmp_path, ros_domain_id, monkeypatch):
    """A broken install (every plant dies while it starts): once each worker has used its
    restarts, the experiment ends (exit 1) naming every death and its last output line,
    not after the discovery timeouts (30 s twice) with a hint to start nodes it started."""
    import sys

    import grid_tuning.ros.launch as launch

    started = launch.worker_processes

    def broken_plants(*args, **kwargs):
        nodes = started(*args, **kwargs)
        for node in nodes:
            if node.name.endswith("/plant"):
                node.argv = [sys.executable, "-c",
                             "print('ImportError: the plant is broken'); raise SystemExit(1)"]
        return nodes

    monkeypatch.setattr(launch, "worker_processes", broken_plants)
    drill = Drill("plants die at start", "screening", None, None,
                  overrides={"execution.restarts": "1"})
    result = run_drill(drill, tmp_path / "out", ros_domain_id)
    assert result.code == 1
    assert result.error.startswith("no worker is left: every one died and used its 1 restarts")
    for worker in ("/worker_0/plant", "/worker_1/plant"):
        assert f"node {worker} (pid " in result.error
    assert result.error.count("last output: ImportError: the plant is broken") == 2
