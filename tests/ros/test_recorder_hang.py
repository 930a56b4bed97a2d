"""When the recorder counts as hung (nodes/recording_keeper.RecordingKeeper.hung): its
process lives and its heartbeat, once heard, has been silent for HUNG_AFTER while the
experiment was listening. Silence while nobody listened (the tuner busy between phases, its
executor not turning, the beats waiting unread) must not count, or a slow analysis between
two phases would kill a healthy recorder. The real fault (SIGSTOP of the recorder during an
experiment) is in tests/experiment/test_fault_matrix.py."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from std_msgs.msg import Header

from grid_tuning.nodes import recording_keeper
from grid_tuning.nodes.recording_keeper import HUNG_AFTER, RecordingKeeper


class _Clock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def keeper(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(recording_keeper.time, "monotonic", clock)
    beats = []
    node = SimpleNamespace(create_subscription=lambda _t, _topic, callback, _q:
                           beats.append(callback))
    process = SimpleNamespace(name="/recorder", expected_exit=False,
                              process=SimpleNamespace(poll=lambda: None))
    made = RecordingKeeper(None, process, "experiment.mcap", restarts=2, session=None,
                           node=node, topics=[])
    made.clock, made.beat = clock, lambda name="/recorder": beats[0](Header(frame_id=name))
    return made


def _watch(keeper, seconds: float, step: float = 0.1):
    """hung() as the dispatcher's loop calls it, every ``step`` s for ``seconds``."""
    found = None
    for _ in range(round(seconds / step)):
        keeper.clock.now += step
        found = keeper.hung() or found
    return found


def test_silent_while_watched_is_hung(keeper):
    keeper.beat()
    assert _watch(keeper, HUNG_AFTER - 0.5) is None
    assert "/recorder hung (no heartbeat for" in _watch(keeper, 1.0)


def test_beats_keep_it_alive_and_others_do_not(keeper):
    keeper.beat()
    for _ in range(30):
        assert _watch(keeper, 1.0) is None
        keeper.beat()
    keeper.beat("/worker_0/plant")  # another node's beat says nothing about the recorder
    assert _watch(keeper, HUNG_AFTER + 0.5) is not None


def test_silence_while_nobody_listened_does_not_count(keeper):
    keeper.beat()
    _watch(keeper, 1.0)
    keeper.clock.now += 3 * HUNG_AFTER  # the tuner between phases, not listening
    assert _watch(keeper, HUNG_AFTER - 0.5) is None
    assert _watch(keeper, 1.0) is not None  # silent since it listens again: hung


def test_never_heard_or_dead_is_not_hung(keeper):
    assert _watch(keeper, 2 * HUNG_AFTER) is None  # not heard yet (starting)
    keeper.beat()
    keeper.process.process = SimpleNamespace(poll=lambda: -9)  # died: handled as a death
    assert _watch(keeper, 2 * HUNG_AFTER) is None
