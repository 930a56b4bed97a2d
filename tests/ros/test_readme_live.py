"""The README's "Live retuning" section, run command by command as a user would in one shell
(background jobs with ``&``, stopped with ``kill -INT %N``), over real DDS processes."""

from __future__ import annotations

import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_processes import interrupt
from foxglove_client import FoxgloveClient

README = Path(__file__).resolve().parents[2] / "README.md"


def readme_commands() -> list[str]:
    text = README.read_text()
    section = text.split("## Live retuning", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    return [line.strip() for line in block.splitlines() if line.strip()]


def watch_through_the_bridge() -> None:
    """A Foxglove client on the README's bridge gets live states and the live topics."""
    client = FoxgloveClient("ws://127.0.0.1:8765")
    try:
        assert client.wait_for(lambda: "/plant_state" in client.channels)
        client.subscribe("/plant_state")
        assert client.wait_for(lambda: len(client.messages) > 5)
        assert {"/window_objective", "/evop_progress"} <= set(client.channels)
    finally:
        client.close()


def test_the_live_retuning_section_runs_as_written(ros_domain_id, tmp_path):
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", 8765))
        except OSError:
            pytest.skip("port 8765 (the bridge's default in the README) is in use here")
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain_id), VIRTUAL_ENV=sys.prefix,
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    jobs: list[subprocess.Popen] = []
    outputs: dict[str, subprocess.CompletedProcess] = {}
    try:
        for line in readme_commands():
            words = shlex.split(line)
            if words[0] in ("source", "export"):
                continue  # the environment is set above, as these lines set it
            if words[0] == "kill":
                for job in words[2:]:
                    process = jobs[int(job[1:]) - 1]
                    process.send_signal(signal.SIGINT)
                    process.wait(timeout=60)
                continue
            if words[-1] == "&":  # its output goes to a file, as to a terminal: a full
                log = tmp_path / f"job{len(jobs) + 1}.log"  # pipe would stop the process
                with open(log, "w") as sink:
                    jobs.append(subprocess.Popen(words[:-1], cwd=tmp_path, env=env,
                                                 stdout=sink, stderr=subprocess.STDOUT,
                                                 start_new_session=True))
                if words[1:3] == ["episode", "--t-final"]:
                    deadline = time.monotonic() + 30
                    while "episode: step" not in log.read_text():
                        assert time.monotonic() < deadline, log.read_text()
                        time.sleep(0.1)
                else:
                    time.sleep(1.0)
                continue
            done = subprocess.run(words, cwd=tmp_path, env=env, capture_output=True,
                                  text=True, timeout=300)
            assert done.returncode == 0, (line, done.stdout[-2000:], done.stderr[-2000:])
            outputs[" ".join(words[:2])] = done
            if words[1] == "tune-live":
                watch_through_the_bridge()
    finally:
        for process in jobs:
            interrupt(process)
        for log in sorted(tmp_path.glob("job*.log")):  # shown by pytest if the test failed
            print(f"== {log.name}", *log.read_text().splitlines()[-15:], sep="\n")
    assert "f = " in outputs["gridtune episode"].stdout
    cycles = re.search(r"--max-cycles (\d+)", " ".join(readme_commands())).group(1)
    assert f"stopped: {cycles} cycles done" in outputs["gridtune tune-live"].stdout
    assert "the same as the live run" in outputs["gridtune analyze"].stdout
    assert "bit-identical" in outputs["gridtune resimulate"].stdout
    assert (tmp_path / "runs" / "live" / "report.html").exists()
