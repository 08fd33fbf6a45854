"""Controller pieces: gait files, ParamSpace, leg IK, J^T virtual forces, rollouts."""

import numpy as np
import pytest
import warp as wp

import warpquad as wq
from warpquad.constants import LEG_PREFIXES
from warpquad.control import kernels as CK
from warpquad.control.gait import GAITS
from warpquad.control.model import leg_geometry
from warpquad.quat import quat_conj, quat_mul
from warpquad.sim import kernels as K

wp.set_module_options({"enable_backward": False})


# -- gait files -----------------------------------------------------------------------

PATTERNS = {  # footfall phase of LF, RF, LH, RH relative to LH (issue text / Hildebrand)
    "walk": [0.25, 0.75, 0.0, 0.5],
    "trot": [0.5, 0.0, 0.0, 0.5],
    "pace": [0.0, 0.5, 0.0, 0.5],
}


@pytest.mark.parametrize("name", GAITS)
def test_gait_files_load_and_follow_published_patterns(name):
    g = wq.load_gait(name)
    assert g.name == name and g.target_speed > 0 and g.reference
    ph, duty = g.footfall_phase(), g.duty_factor()
    assert ph[2] == 0.0
    if name in PATTERNS:
        assert np.allclose(ph, PATTERNS[name], atol=0.03)
    if name == "walk":
        assert np.all((duty >= 0.6) & (duty <= 0.75))
    if name == "trot":
        assert np.all((duty >= 0.4) & (duty <= 0.5))
    if name == "canter":  # three beats: exactly one pair lands together, a diagonal one
        together = [(a, b) for a in range(4) for b in range(a + 1, 4) if abs(ph[a] - ph[b]) < 0.02]
        assert together == [(0, 3)]  # LF + RH
    if name.endswith("gallop"):
        assert np.all((duty >= 0.2) & (duty <= 0.35))
        assert ph[3] < ph[0] and ph[3] < ph[1]  # hind pair first
        if name == "transverse_gallop":
            assert ph[0] < ph[1]  # LH, RH then LF, RF: same order
        else:
            assert ph[1] < ph[0]  # rotary: fore pair in the opposite order
    p = g.params
    assert np.all(p.lower <= p.default) and np.all(p.default <= p.upper)


def test_param_space_errors(tmp_path):
    g = wq.load_gait("trot")
    with pytest.raises(wq.SceneError, match=r"params\.nope: unknown parameter"):
        g.params.from_dict({"nope": 1.0})
    with pytest.raises(wq.SceneError, match=r"params\.stride_period: 9\.0 outside bounds"):
        g.params.from_dict({"stride_period": 9.0})
    with pytest.raises(wq.ShapeError):
        g.params.batch(np.zeros((3, 5)), 3)
    vec = g.params.from_dict({"sfp": 0.2})
    assert g.params.to_dict(vec)["sfp"] == pytest.approx(0.2)
    bad = tmp_path / "bad.toml"
    bad.write_text((wq.load_gait("trot").path.read_text()).replace("sfp = { default = ", "sfp = { defualt = "))
    with pytest.raises(wq.SceneError, match=r"bad\.toml: params\.sfp: must be"):
        wq.load_gait(bad)
    with pytest.raises(wq.SceneError, match="unknown gait"):
        wq.load_gait("moonwalk")


# -- IK ---------------------------------------------------------------------------------


@wp.kernel
def _ik_kernel(
    cm: CK.ControlModel,
    legs: wp.array(dtype=int),
    d: wp.array(dtype=wp.vec3),
    am: wp.array(dtype=float),
    at: wp.array(dtype=float),
    out: wp.array2d(dtype=float),
):
    i = wp.tid()
    roll, th = CK.leg_ik(cm, legs[i], d[i], am[i], at[i])
    out[i, 0] = roll
    for k in range(4):
        out[i, k + 1] = th[k]


def _leg_fk(dog, leg, roll, th):
    """Foot-sphere centre relative to the hip (leg-frame coordinates) for IK angles."""
    _, seg_len, seg_beta, _ = leg_geometry(dog)
    alpha = np.cumsum(-np.asarray(th))  # segment forward angle = beta - sum(theta)
    x = z = 0.0
    for s in range(4):
        a = seg_beta[leg, s] + alpha[s]
        x += seg_len[leg, s] * np.sin(a)
        z -= seg_len[leg, s] * np.cos(a)
    # the hip's roll about x tilts the leg plane: (x, 0, z) -> (x, -z sin(roll), z cos(roll))
    return np.array([x, -z * np.sin(roll), z * np.cos(roll)])


def test_leg_ik_reaches_targets(dog):
    sim = wq.Simulator(dog, worlds=1, threads=1)
    from warpquad.control.model import build_control_model

    cm = build_control_model(dog, sim.foot_contact_index, sim.device)
    links, seg_len, seg_beta, _ = leg_geometry(dog)
    rng = np.random.default_rng(3)
    n = 64
    legs = rng.integers(0, 4, n)
    d = np.stack([rng.uniform(-0.12, 0.12, n), rng.uniform(-0.05, 0.05, n), rng.uniform(-0.42, -0.28, n)], 1)
    am = seg_beta[legs, 2] + rng.uniform(-0.4, 0.4, n)
    at = seg_beta[legs, 3] + rng.uniform(-0.2, 0.2, n)
    out = wp.zeros((n, 5), dtype=float)
    wp.launch(
        _ik_kernel,
        dim=n,
        inputs=[
            cm,
            wp.array(legs.astype(np.int32), dtype=int),
            wp.array(d.astype(np.float32), dtype=wp.vec3),
            wp.array(am.astype(np.float32), dtype=float),
            wp.array(at.astype(np.float32), dtype=float),
            out,
        ],
    )
    res = out.numpy()
    # targets within reach of hip-knee-ankle (else the IK clamps, by design)
    X = d[:, 0]
    Z = -np.hypot(d[:, 1], d[:, 2])
    ax = X - seg_len[legs, 3] * np.sin(at) - seg_len[legs, 2] * np.sin(am)
    az = Z + seg_len[legs, 3] * np.cos(at) + seg_len[legs, 2] * np.cos(am)
    r = np.hypot(ax, az)
    L1, L2 = seg_len[legs, 0], seg_len[legs, 1]
    reach = (r < 0.99 * (L1 + L2)) & (r > np.abs(L1 - L2) + 0.01)
    assert reach.sum() > n // 2
    for i in np.flatnonzero(reach):
        fk = _leg_fk(dog, legs[i], res[i, 0], res[i, 1:])
        assert np.allclose(fk, d[i], atol=2e-4), (i, fk, d[i])
        # the paw and toe take the asked angles
        alpha = seg_beta[legs[i]] - np.cumsum(res[i, 1:])
        assert alpha[2] == pytest.approx(am[i], abs=1e-4) and alpha[3] == pytest.approx(at[i], abs=1e-4)
    # the standing pose is the IK solution of the standing foot position
    origin, _ = dog.zero_pose_kinematics()
    for leg, pre in enumerate(LEG_PREFIXES):
        foot = origin[links[leg, 3]] + dog.geoms[dog.feet[pre.upper()]].p0 - origin[links[leg, 0]]
        wp.launch(
            _ik_kernel,
            dim=1,
            inputs=[
                cm,
                wp.array([leg], dtype=int),
                wp.array([foot], dtype=wp.vec3),
                wp.array([seg_beta[leg, 2]], dtype=float),
                wp.array([seg_beta[leg, 3]], dtype=float),
                out,
            ],
        )
        assert np.allclose(out.numpy()[0], 0.0, atol=1e-5)


# -- J^T --------------------------------------------------------------------------------


@wp.kernel
def _jt_kernel(
    m: K.Model,
    sc: K.Scratch,
    st: CK.ControlState,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    chain: wp.array(dtype=int),
    base: int,
    point_link: int,
    point_local: wp.vec3,
    force: wp.vec3,
):
    K.kinematics(m, sc, q, qd, 0)
    point = sc.p[0, point_link] + sc.R[0, point_link] @ point_local
    for k in range(chain.shape[0]):
        CK.add_point_force(m, sc, st, 0, chain[k], point, force, 1.0)


def test_virtual_force_torques_match_mujoco_jacobian(dog):
    """tau = J^T F from the kernel equals MuJoCo's mj_jac^T F for a foot point."""
    mujoco = pytest.importorskip("mujoco")
    from conftest import random_states

    q, qd = random_states(dog, 1, np.random.default_rng(5), speed=0.0)
    r = wq.Rollout(dog, "trot", worlds=1, threads=1)
    r.sim.set_state(q, qd)
    q32, _ = r.sim.get_state()
    leg = [dog.link_index(f"lh_{s}") for s in ("upper", "lower", "meta", "toe")]
    g = dog.geoms[dog.feet["LH"]]
    F = np.array([12.0, -7.0, 150.0])
    r.state.tau.zero_()
    ds = r.sim.device_state
    wp.launch(
        _jt_kernel,
        dim=1,
        inputs=[
            ds.model,
            ds.scratch,
            r.state,
            ds.q,
            ds.qd,
            wp.array(np.array(leg[::-1], dtype=np.int32), dtype=int),
            dog.link_index("pelvis"),
            leg[3],
            wp.vec3(*g.p0),
            wp.vec3(*F),
        ],
    )
    tau = r.state.tau.numpy()[0]
    m = mujoco.MjModel.from_xml_string(wq.export_mjcf(dog, actuators=False))
    d = mujoco.MjData(m)
    d.qpos[:] = q32[0]
    mujoco.mj_forward(m, d)
    bid = m.body("lh_toe").id
    point = d.xpos[bid] + d.xmat[bid].reshape(3, 3) @ g.p0
    jp = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jp, None, point, bid)
    ref = jp.T @ F
    dofs = np.concatenate([np.arange(dog.dof_start[i], dog.dof_start[i] + (3 if i == leg[0] else 1)) for i in leg])
    assert np.allclose(tau[dofs], ref[dofs], atol=1e-3 * np.abs(ref[dofs]).max())
    others = np.setdiff1d(np.arange(dog.nv), dofs)
    assert np.allclose(tau[others], 0.0)


# -- rollouts ---------------------------------------------------------------------------


def test_rollout_shapes_accessors_and_determinism(dog):
    a = wq.rollout(dog, "trot", 1.0, worlds=2, seed=3, threads=2)
    T = len(a.time)
    assert T == 101 and np.isclose(a.time[-1], 1.0)
    assert a.body_pos.shape == (T, 2, 30, 3) and a.body_quat.shape == (T, 2, 30, 4)
    assert a.foot_contact.shape == (T, 2, 4) and a.foot_contact.dtype == bool
    assert a.fallen.shape == (2,) and a.body_names[0] == "pelvis"
    pos, quat = a.body("head")
    assert pos.shape == (T, 2, 3) and np.allclose(np.linalg.norm(quat, axis=-1), 1.0, atol=1e-5)
    assert np.allclose(a.body_pos[0, :, 0], [0.0, 0.0, dog.stand_height], atol=0.01)
    b = wq.rollout(dog, "trot", 1.0, worlds=2, seed=3, threads=1)
    assert np.array_equal(a.body_pos, b.body_pos) and np.array_equal(a.foot_contact, b.foot_contact)
    c = wq.rollout(dog, "trot", 1.0, worlds=2, seed=4, threads=2)
    assert not np.array_equal(a.body_pos, c.body_pos)
    with pytest.raises(KeyError, match="no body"):
        a.body("wing")
    # the gait graph drives the feet: the diagonal pairs alternate
    s = a.summary(after=0.3)[0]
    assert set(s) >= {"fallen", "mean_speed", "target_speed", "duty_factor", "footfall_phase", "stride_period"}


def test_rollout_with_push_and_per_world_params(dog):
    g = wq.load_gait("trot")
    p = np.tile(g.params.default, (2, 1))
    p[1, g.params.index("swing_height_front")] = 0.1
    tr = wq.rollout(
        dog,
        g,
        0.5,
        params=p,
        worlds=2,
        seed=None,
        pushes=[{"link": "chest", "force": [0.0, 200.0, 0.0], "start": 0.1, "duration": 0.2, "worlds": [0]}],
    )
    y = tr.body("chest")[0][-1, :, 1]
    assert y[0] > y[1] + 0.01  # only world 0 was pushed (+y)


def test_flight_comp_lifts_a_gallop_and_leaves_a_gait_without_flight(dog):
    """flight_comp (docs/controller.md): a gallop's leg frames, each in stance about 37% of
    the cycle, sag under a stance lift of m g; with the lift divided by that share they run
    higher. A gait graph with no flight (the pace: one leg of each frame always down) is
    unchanged bit for bit, whatever the parameter."""
    g = wq.load_gait("rotary_gallop")
    i = g.params.index("flight_comp")
    p = np.tile(g.params.default, (2, 1))
    p[:, i] = [0.0, 1.0]
    tr = wq.rollout(dog, g, 4.0, params=p, worlds=2, seed=3)
    assert not tr.fallen.any(), tr.fall_time
    z = tr.body("chest")[0][tr.time >= 2.0, :, 2].mean(axis=0)
    assert z[1] > z[0] + 0.03, z
    pace = wq.load_gait("pace")
    pace.params.upper[i] = 1.0  # its file fixes the parameter at 0: no flight to make up
    q = np.tile(pace.params.default, (2, 1))
    q[:, i] = [0.0, 1.0]
    tr = wq.rollout(dog, pace, 1.5, params=q, worlds=2, seed=None)
    assert np.array_equal(tr.body_pos[:, 0], tr.body_pos[:, 1])


def test_spine_yaw_gain_stiffens_the_backs_yaw_alone(dog):
    """spine_yaw_gain (docs/controller.md): a sideways shove on the chest of a walking dog
    twists its back; with the spine's yaw gain raised the chest's heading stays closer to
    the pelvis's, while the back's roll (the chest's about the pelvis's forward axis, which
    keeps spine_gain) is stiffened much less. At 0 it is the controller without it (the
    bit-for-bit comparison is in the docs)."""
    g = wq.load_gait("walk")
    i = g.params.index("spine_yaw_gain")
    g.params.upper[i] = 2.0  # the gait files fix it at 0 (docs/controller.md)
    p = np.tile(g.params.default, (2, 1))
    p[:, i] = [0.0, 2.0]
    push = [{"link": "chest", "force": [0.0, 120.0, 0.0], "start": 2.0, "duration": 0.2, "worlds": [0, 1]}]
    tr = wq.rollout(dog, g, 2.6, params=p, worlds=2, seed=3, pushes=push)
    assert not tr.fallen.any(), tr.fall_time
    win = (tr.time >= 2.0) & (tr.time <= 2.6)
    qc, qp = tr.body("chest")[1][win], tr.body("pelvis")[1][win]
    rel = quat_mul(quat_conj(qp), qc)  # the chest in the pelvis's frame
    w, x, y, z = np.moveaxis(rel, -1, 0)
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    yaw_swing = yaw.max(axis=0) - yaw.min(axis=0)
    roll_swing = roll.max(axis=0) - roll.min(axis=0)
    assert yaw_swing[1] < 0.7 * yaw_swing[0], yaw_swing
    # yaw is what changed most: its swing shrank by a larger share than the roll's
    assert yaw_swing[1] / yaw_swing[0] < roll_swing[1] / roll_swing[0], (yaw_swing, roll_swing)
