"""The task's functions give the same values on numpy arrays and on torch tensors (``tactile.shared.xp``):
the code both physics backends run per step."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tactile.shared import quat
from tactile.shared.xp import Draws, astype, flatnonzero, ns, put_rows, to_host, zeros_as
from tactile.sim import task as T
from tactile.sim.sensors import to_site_frame


def both(*arrays: np.ndarray) -> tuple[list[np.ndarray], list[torch.Tensor]]:
    return list(arrays), [torch.as_tensor(a) for a in arrays]


def test_the_namespace_follows_the_arrays() -> None:
    a = np.zeros(3)
    t = torch.zeros(3)
    assert ns(a) is np and ns(t) is torch and ns(a, t) is torch
    assert to_host(t).__class__ is np.ndarray and to_host(a) is a
    assert astype(t, "float32").dtype == torch.float32 and astype(a, "float32").dtype == np.float32
    assert zeros_as(t, (2, 2), "bool").dtype == torch.bool and zeros_as(a, (2,), "int64").dtype == np.int64
    assert flatnonzero(torch.tensor([False, True, True])).tolist() == [1, 2]
    put_rows(t, np.array([2]), np.array([5.0]))
    put_rows(a, np.array([2]), np.array([5.0]))
    assert to_host(t).tolist() == a.tolist() == [0.0, 0.0, 5.0]


def test_quaternion_products_and_angles_agree() -> None:
    rng = np.random.default_rng(0)
    (qa, qb), (ta, tb) = both(quat.uniform(rng, 64), quat.uniform(rng, 64))
    np.testing.assert_allclose(to_host(quat.mul(ta, tb)), quat.mul(qa, qb), atol=1e-12)
    np.testing.assert_allclose(to_host(quat.relative(ta, tb)), quat.relative(qa, qb), atol=1e-12)
    np.testing.assert_allclose(to_host(quat.angle_between(ta, tb)), quat.angle_between(qa, qb), atol=1e-9)
    # identical orientations (the asin argument's clamp)
    assert float(to_host(quat.angle_between(ta[:1], ta[:1]))[0]) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("form", ["linear", "inverse", "progress"])
@pytest.mark.parametrize("dist_form", ["linear", "progress"])
def test_rewards_successes_and_drops_agree(form: str, dist_form: str) -> None:
    cfg = T.TaskConfig.from_overrides({"rot_reward_form": form, "dist_reward_form": dist_form, "position_tolerance": 0.02})
    rng = np.random.default_rng(1)
    n = 256
    obj_pos = rng.normal(0, 0.05, (n, 3))
    goal_pos = rng.normal(0, 0.05, (n, 3))
    q_obj, q_goal = quat.uniform(rng, n), quat.uniform(rng, n)
    prev = rng.uniform(0, 3, n)
    actions = rng.uniform(-1, 1, (n, 20))
    timed_out = rng.random(n) < 0.1
    (np_args, torch_args) = both(obj_pos, q_obj, goal_pos, q_goal)
    out = {}
    for name, (op, oq, gp, gq), extra in (("np", np_args, (prev, actions, timed_out)), ("torch", torch_args, tuple(torch.as_tensor(x) for x in (prev, actions, timed_out)))):
        pos_err, rot_err = T.goal_errors(op, oq, gp, gq)
        dropped = T.is_dropped(cfg, op, pos_err, -0.02)
        reached = T.is_success(cfg, pos_err, rot_err, dropped)
        terms = T.reward_terms(cfg, pos_err, rot_err, 0.5 * pos_err, extra[0], extra[1], reached, dropped, extra[2])
        out[name] = {"dropped": dropped, "reached": reached, "reward": T.total_reward(terms), **terms}
    for k, v in out["np"].items():
        np.testing.assert_allclose(to_host(out["torch"][k]), v, atol=1e-5, err_msg=k)
    assert out["np"]["reached"].any() or out["np"]["dropped"].any()


def test_region_wrenches_agree() -> None:
    rng = np.random.default_rng(2)
    raw = rng.normal(size=(8, 19, 10))
    pos = rng.normal(size=(8, 19, 3))
    mat = np.stack([quat.to_matrix(quat.uniform(rng, 19)) for _ in range(8)]).reshape(8, 19, 9)
    (r, p, m), (tr, tp, tm) = both(raw, pos, mat)
    np.testing.assert_allclose(to_host(to_site_frame(tr, tp, tm, -1.0)), to_site_frame(r, p, m, -1.0), atol=1e-12)


def test_device_draws_have_their_spread_and_restore() -> None:
    d = Draws(device=torch.device("cpu"), seed=4)
    x = d.normal(0.3, (20000,))
    assert x.dtype == torch.float32 and float(x.std()) == pytest.approx(0.3, rel=0.03)
    assert float(d.random(1000).min()) >= 0.0 and float(d.random(1000).max()) < 1.0
    state = d.get_state()
    first = d.normal(1.0, (5,))
    d.set_state(state)
    assert torch.equal(d.normal(1.0, (5,)), first)
    # the numpy side is the batch's generator itself, in the CPU backend's order
    g = np.random.default_rng(9)
    assert Draws(g).normal(0.5, (3,)).tolist() == np.random.default_rng(9).normal(0.0, 0.5, (3,)).tolist()
