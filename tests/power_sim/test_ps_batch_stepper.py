"""BatchStepper: simulate_batch cut into blocks as the demand arrives (the plant's RunBatch)
gives the same numbers bit for bit, whatever the blocks; a scenario that fails is given up
alone."""

from __future__ import annotations

import numpy as np
import pytest

import power_sim as ps


def _runs(case, n=5, steps=150):
    params = [{"KA1": 50.0 + 70 * i, "R2": 0.03 + 0.01 * i, "KA2": 25.0 + 10 * i}
              for i in range(n)]
    trajs = [ps.LoadModel().sample(case, 100 + i, steps, 0.2) for i in range(n)]
    return params, trajs


@pytest.mark.parametrize("blocks", [[150], [1] * 150, [7, 50, 1, 92]])
def test_blocks_equal_simulate_batch_bitwise(case, blocks):
    params, trajs = _runs(case)
    ref = ps.simulate_batch(case, params, trajs, dt=0.2, t_final=30.0)
    P = np.stack([t.p for t in trajs])
    Q = np.stack([t.q for t in trajs])
    st = ps.BatchStepper(case, params, 150, dt=0.2)
    st.start(P[:, 0], Q[:, 0])
    step = 1
    states = {name: [] for name in ("vm", "va", "vt", "omega", "efd", "pm")}
    for size in blocks:
        st.run(P[:, step:step + size], Q[:, step:step + size])
        out = st.outputs(step, size)  # (steps, runs, ...), as the plant publishes them
        for name in states:
            states[name].append(out[name])
        step += size
    res = st.result(seeds=[t.seed for t in trajs])
    np.testing.assert_array_equal(res.objective, ref.objective)
    for name in ("vt", "omega", "efd", "pm", "vm", "va", "iae_v", "iae_w"):
        np.testing.assert_array_equal(getattr(res, name), getattr(ref, name), name)
    for name, parts in states.items():  # the published states are the result's, transposed
        np.testing.assert_array_equal(np.concatenate(parts).transpose(1, 0, 2),
                                      getattr(ref, name)[:, 1:], name)
    assert res.seeds == [t.seed for t in trajs]
    assert list(res.reduced_steps) == list(ref.reduced_steps)
    objective, iae_v, iae_w = st.objectives()  # the plant's lean path: the same bits
    np.testing.assert_array_equal(objective, ref.objective)
    np.testing.assert_array_equal(iae_v, ref.iae_v)
    np.testing.assert_array_equal(iae_w, ref.iae_w)


def test_one_scenario_failing_is_given_up_alone(case):
    params, trajs = _runs(case, n=3, steps=50)
    trajs[1].p[20:] *= 30.0  # no operating point from t = 4 s on
    trajs[1].q[20:] *= 30.0
    st = ps.BatchStepper(case, params, 50)
    P = np.stack([t.p for t in trajs])
    Q = np.stack([t.q for t in trajs])
    st.run(P[:, 1:26], Q[:, 1:26])
    st.run(P[:, 26:], Q[:, 26:])
    assert list(st.failed) == [False, True, False] and "t = 4" in st.errors[1]
    res = st.result()
    assert np.isnan(res.objective[1])
    objective, iae_v, _ = st.objectives()  # NaN where result has it, the others' bits
    np.testing.assert_array_equal(objective, res.objective)
    np.testing.assert_array_equal(iae_v, res.iae_v)
    for i in (0, 2):
        assert res.objective[i] == ps.simulate(case, params[i], trajs[i], t_final=10.0).objective


def test_live_change_applies_from_the_next_block_like_the_stepper(case):
    params, trajs = _runs(case, n=2, steps=20)
    st = ps.BatchStepper(case, params, 20)
    P = np.stack([t.p for t in trajs])
    Q = np.stack([t.q for t in trajs])
    st.run(P[:, 1:11], Q[:, 1:11])
    st.set_parameters({"KA1": 300.0})
    st.run(P[:, 11:], Q[:, 11:])
    for i in range(2):
        one = ps.Stepper(case, params[i], dt=0.2)
        for k in range(1, 21):
            if k == 11:
                one.set_parameters({"KA1": 300.0})
            state = one.step(trajs[i].p[k], trajs[i].q[k])
        np.testing.assert_array_equal(st.outputs(20, 1)["vt"][0, i], state.vt)
    assert [p["KA1"] for p in st.params] == [300.0, 300.0]


def test_bad_input_is_refused_naming_it(case):
    with pytest.raises(ValueError, match="params_list is empty"):
        ps.BatchStepper(case, [], 10)
    st = ps.BatchStepper(case, [{}], 10)
    with pytest.raises(ValueError, match="beyond the horizon"):
        st.run(np.zeros((1, 11, 11)), np.zeros((1, 11, 11)))
    with pytest.raises(ValueError, match="not integrated yet"):
        st.result()
    with pytest.raises(ValueError, match="not integrated yet"):
        st.objectives()
