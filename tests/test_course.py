"""Skills: terrains in the kernels, command schedules that blend gaits, steering, course
files and `warpquad run --course`."""

import json

import numpy as np
import pytest
import warp as wp

import warpquad as wq
from warpquad import falls
from warpquad.cli import main
from warpquad.control import kernels as CK
from warpquad.control import schedule
from warpquad.course import analyze, find_course, load_course, make_course
from warpquad.sim import kernels as K
from warpquad.terrain import Terrain


@wp.kernel
def _heights(m: K.Model, xy: wp.array(dtype=wp.vec2), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = K.ground_height(m, 0, xy[i][0], xy[i][1])


@pytest.mark.parametrize(
    "t",
    [
        Terrain(kind="step", step_x=0.3, step_height=0.05),
        Terrain(kind="slope", angle_deg=8.0),
        Terrain(kind="rough", rms=0.02, wavelength=0.4, seed=3),
    ],
    ids=["step", "slope", "rough"],
)
def test_kernel_ground_is_the_terrain(dog, t):
    """ground_height in the kernels equals Terrain.height on the host."""
    sim = wq.Simulator(dog, worlds=1)
    sim.set_ground(t)
    rng = np.random.default_rng(0)
    xy = np.stack([rng.uniform(-1, 6, 256), rng.uniform(-2, 2, 256)], 1)
    out = wp.zeros(256, dtype=float)
    wp.launch(_heights, dim=256, inputs=[sim.model, wp.array(xy.astype(np.float32), dtype=wp.vec2), out])
    np.testing.assert_allclose(out.numpy(), t.height(xy[:, 0], xy[:, 1]), atol=2e-5)


def test_rough_ground_has_its_statistics():
    t = Terrain(kind="rough", rms=0.02, wavelength=0.4, seed=1)
    g = t.grid()
    x, y = t.grid_axes()
    far = np.hypot(*np.meshgrid(x, y, indexing="ij")) > t.flat_start + t.ramp
    assert g[far].std() == pytest.approx(0.02, rel=0.1)
    assert np.all(g[np.hypot(*np.meshgrid(x, y, indexing="ij")) < t.flat_start] == 0.0)  # a flat start
    # correlation: neighbours 5 cm apart nearly equal, 1 m apart unrelated
    a = g[far.all(axis=1)][:, 0]
    assert np.corrcoef(g[:-1, 0], g[1:, 0])[0, 1] > 0.9
    assert abs(np.corrcoef(g[:-20, 0], g[20:, 0])[0, 1]) < 0.3
    assert a.size > 0


@pytest.mark.parametrize(
    "t",
    [
        Terrain(kind="slope", angle_deg=10.0, slope_start=-5.0),
        Terrain(kind="rough", rms=0.02, wavelength=0.4, seed=3, flat_start=0.0, ramp=0.0),
    ],
    ids=["slope", "rough"],
)
def test_a_dog_stands_on_the_terrain(dog, t):
    """Standing under PD on a slope or rough ground: the paws carry the weight and sit on
    the surface (not in it), nothing else touches (on the slope the hind pasterns may)."""
    sim = wq.Simulator(dog, worlds=1)
    sim.set_ground(t)
    q, qd = sim.get_state()
    feet = sim.link_states()["pos"][0, [dog.link_index(f"{p}_toe") for p in ("lf", "rf", "lh", "rh")]]
    q[0, 2] += float(t.height(feet[:, 0], feet[:, 1]).max()) + 0.01
    sim.set_state(q, qd)
    sim.set_pd()
    sim.step(1500)
    c = sim.contact_state()
    assert not sim.diverged.any()
    paws = falls.paw_links(dog)
    touching = {int(sim.contact_link[k]) for k in np.flatnonzero(c["depth"][0] > 0)}
    assert touching <= paws and {int(sim.contact_link[k]) for k in c["feet"]} <= touching
    assert c["depth"][0].max() < 2e-3
    assert c["force"][0, :, 2].sum() == pytest.approx(dog.total_mass * 9.81, rel=0.1)


@wp.kernel
def _sched(sch: schedule.Schedule, p: wp.array2d(dtype=float), t: float, out: wp.array(dtype=float)):
    """Each world's parameters at time t into p[w], its turn rate into out[w]."""
    w = wp.tid()
    out[w] = schedule.schedule_step(sch, p, w, t, schedule.schedule_segment(sch, w, t))


def test_schedule_blends_over_a_stride_the_short_way_round():
    g1, g2 = wq.load_gait("trot"), wq.load_gait("pace")
    P = np.stack([g1.params.default, g2.params.default])
    i = g1.params.index("liftoff_LF")
    P[0, i], P[1, i] = 0.95, 0.05  # 0.1 apart across the cycle's end
    iv = g1.params.index("speed")
    P[1, iv] = P[0, iv]  # one speed: no slowing-down lag before the gait's blend
    T2 = P[1, g1.params.index("stride_period")] * schedule.BLEND_STRIDES  # the blend's length [s]
    sch = schedule.build(np.array([[0.0, 10.0]]), P[None], np.radians([[0.0, 30.0]]), "cpu")
    p = wp.array(P[:1].astype(np.float32), dtype=float)
    out = wp.zeros(1, dtype=float)
    T_turn = max(T2, np.radians(30.0) / schedule.TURN_CHANGE_RATE)  # the turn's blend [s]
    vals = []
    for t in (9.0, 10.0, 10.0 + 0.5 * T2, 10.0 + T2, 30.0, 10.0 + 0.5 * T_turn):
        wp.launch(_sched, dim=1, inputs=[sch, p, t, out])
        vals.append((p.numpy()[0].copy(), float(out.numpy()[0])))
    np.testing.assert_allclose(vals[0][0], P[0], rtol=1e-6)
    assert vals[1][0][i] == pytest.approx(0.95, abs=1e-6)
    mid = vals[2][0][i] % 1.0
    assert min(abs(mid - 0.0), abs(mid - 1.0)) < 1e-5  # halfway through 1.0, not back through 0.5
    np.testing.assert_allclose(vals[3][0][1:], P[1, 1:], rtol=1e-5, atol=1e-5)
    assert vals[5][1] == pytest.approx(np.radians(15.0), rel=1e-4) and vals[4][1] == pytest.approx(np.radians(30.0))
    assert vals[2][1] < np.radians(15.0)  # the turn rate changes no faster than TURN_CHANGE_RATE


def test_slowing_down_the_gait_changes_late_in_the_speed_ramp():
    g1, g2 = wq.load_gait("transverse_gallop"), wq.load_gait("canter")
    P = np.stack([g1.params.default, g2.params.default])
    iv, iT, ih = (g1.params.index(n) for n in ("speed", "stride_period", "height_front"))
    P[0, ih], P[1, ih] = 0.40, 0.50  # a parameter that blends with the gait
    t_gait = float(schedule.BLEND_STRIDES) * P[1, iT]
    t_speed = abs(P[1, iv] - P[0, iv]) / float(schedule.SLOW_DOWN_RATE)
    assert t_speed > t_gait  # the case the lag is for
    lag = float(schedule.SLOWING_GAIT_LAG) * (t_speed - t_gait)
    t1 = 10.0

    def at(P, t):
        sch = schedule.build(np.array([[0.0, t1]]), P[None], np.zeros((1, 2)), "cpu")
        p = wp.array(P[:1].astype(np.float32), dtype=float)
        wp.launch(_sched, dim=1, inputs=[sch, p, t, wp.zeros(1, dtype=float)])
        return p.numpy()[0]

    early = at(P, t1 + 0.9 * lag)
    assert early[ih] == pytest.approx(0.40, abs=1e-5)  # still the old gait...
    assert early[iv] < P[0, iv] - 0.01  # ... while the speed already falls
    assert at(P, t1 + lag + 0.5 * t_gait)[ih] == pytest.approx(0.45, abs=1e-5)
    assert at(P, t1 + lag + t_gait)[ih] == pytest.approx(0.50, abs=1e-6)
    up = P[::-1].copy()  # speeding up: the new gait blends in from the segment's start
    assert at(up, t1 + 0.5 * float(schedule.BLEND_STRIDES) * up[1, iT])[ih] == pytest.approx(0.45, abs=1e-5)
    assert schedule.blend_timing(P[1, iT], P[1, iv] - P[0, iv])[2] == pytest.approx(t_speed)


def test_steering_follows_the_turn_rate(dog):
    """A trot commanded to turn left at 45 deg/s turns at that rate (15%) and keeps its speed."""
    c = make_course([(3.0, "trot", 2.0, 0.0), (7.0, "trot", 2.0, 45.0)])
    tr = wq.rollout(dog, c, worlds=2, seed=1)
    res = analyze(tr, c)
    seg = res["segments"][1]
    assert not any(w["fallen"] for w in res["worlds"])
    assert seg["turn_rate"] == pytest.approx(45.0, rel=0.15)
    assert seg["speed"] == pytest.approx(2.0, rel=0.15)


def test_course_files_load_and_bad_ones_name_the_key(tmp_path, capsys):
    for name in ("tour", "figure_eight", "rough", "slope"):
        c = find_course(name)
        assert c.duration > 0 and c.segments
    tour = find_course("tour")
    assert [s.gait.name for s in tour.segments][:3] == ["walk", "pace", "trot"]
    bad = {
        "segment[0].speed": '[[segment]]\nduration = 1\ngait = "trot"\n',
        "segment[0].gait": '[[segment]]\nduration = 1\ngait = "moonwalk"\nspeed = 1\n',
        "segment[0].duration": '[[segment]]\nduration = -1\ngait = "trot"\nspeed = 1\n',
        "segment[0].spped": '[[segment]]\nduration = 1\ngait = "trot"\nspped = 1\n',
        "terrain.kind": '[[segment]]\nduration = 1\ngait = "trot"\nspeed = 1\n[terrain]\nkind = "lava"\n',
        "terrain.rms": '[[segment]]\nduration = 1\ngait = "trot"\nspeed = 1\n[terrain]\nkind = "rough"\nrms = "x"\n',
        "segment": "[course]\nname = 'empty'\n",
    }
    # 11 segments fit the schedule's 32 slots, but walk <-> rotary gallop passes 3 gaits each way
    hops = "".join(
        f'[[segment]]\nduration = 5\ngait = "{g}"\nspeed = {v}\n'
        for g, v in [("walk", 1.0), ("rotary_gallop", 5.5)] * 6
    )
    for key, text in [*bad.items(), ("segment", hops)]:
        p = tmp_path / "c.toml"
        p.write_text(text)
        with pytest.raises(wq.SceneError) as e:
            load_course(p)
        assert e.value.key == key, (key, str(e.value))
        assert main(["run", "--course", str(p)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(p) in err and key in err


def test_run_course_json_and_usd(tmp_path, capsys):
    c = tmp_path / "c.toml"
    c.write_text(
        '[[segment]]\nduration = 2.5\ngait = "trot"\nspeed = 2.0\n\n'
        '[[segment]]\nduration = 2.5\ngait = "pace"\nspeed = 1.4\nturn_rate = 20.0\n\n'
        '[terrain]\nkind = "rough"\nrms = 0.005\nwavelength = 0.4\nseed = 2\n'
    )
    out = tmp_path / "c.usda"
    assert main(["run", "--course", str(c), "--worlds", "2", "--json", "--usd", str(out)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert [w["world"] for w in res["worlds"]] == [0, 1] and {"fallen", "fall_time"} <= set(res["worlds"][0])
    segs = res["segments"]
    assert [s["gait"] for s in segs] == ["trot", "pace"]
    assert {"gait", "speed_target", "speed", "turn_rate_target", "turn_rate", "settle_s"} <= set(segs[0])
    assert segs[1]["turn_rate_target"] == 20.0
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(out))
    ground = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Ground"))
    z = np.array(ground.GetPointsAttr().Get())[:, 2]
    assert np.ptp(z) > 0.005  # the stage carries the rough ground
    assert main(["run", "--course", str(c), "--gait", "trot"]) == 2
    # --spread: world 1 switches half the trot's stride after world 0
    assert main(["run", "--course", str(c), "--worlds", "2", "--json", "--spread"]) == 0
    res = json.loads(capsys.readouterr().out)
    g = wq.load_gait("trot")
    T = g.params.default[g.params.index("stride_period")]
    assert res["switch_delay_s"] == pytest.approx([0.0, 0.5 * T])
    assert all(s["speed_by_world"][1] is not None for s in res["segments"])
    capsys.readouterr()
    # stopped before world 1's (later) switch: segment 1 is not reached by every world
    assert main(["run", "--course", str(c), "--worlds", "2", "--spread", "--seconds", "2.6"]) == 0
    assert "segment(s) 1 are not reached" in capsys.readouterr().err
    assert main(["run", "--gait", "trot", "--spread", "--seconds", "0.1"]) == 2
    assert "--spread" in capsys.readouterr().err


def test_pushes_run_on_courses(dog):
    """A course goes where a gait goes: the case runner runs the course's own schedule
    (the figure-eight turns left at 45 deg/s from 4 s), and random pushes run on it,
    judged by the speed along its path, deterministically."""
    from warpquad.cases import CaseBatch, LocalRunner
    from warpquad.robustness import random_pushes

    c = find_course("figure_eight")
    r = LocalRunner(dog, c)
    res = r.run(
        CaseBatch.make(
            np.tile(c.segments[0].params, (2, 1)), seconds=10.0, start_seed=[1, 2], speed_from=6.0, speed_to=10.0
        )
    )
    r.close()
    assert np.degrees(res.yaw_rate) == pytest.approx([45.0, 45.0], rel=0.15)
    assert res.path_speed == pytest.approx([2.0, 2.0], rel=0.15)
    a = random_pushes(dog, c, 4, 40.0, seed=1)
    assert a["gait"] == "figure_eight" and a == random_pushes(dog, c, 4, 40.0, seed=1)
    assert random_pushes(dog, c, 2, 3000.0, seed=1)["survived_fraction"] == 0.0


def test_turn_starts_when_asked_and_skills_report(dog):
    from warpquad.cases import CaseBatch, LocalRunner
    from warpquad.skills import run_skills

    g = wq.load_gait("trot")
    rate = np.radians(45.0)
    # the same case measured before and after its turn starts (3 s)
    b = CaseBatch.make(
        np.tile(g.params.default, (2, 1)),
        seconds=6.0,
        start_seed=[5, 5],
        speed_from=[1.0, 4.5],
        speed_to=[3.0, 6.0],
        turn_rate=rate,
        turn_start=3.0,
    )
    r = LocalRunner(dog, g)
    res = r.run(b)
    r.close()
    assert not res.fallen.any()
    assert abs(res.yaw_rate[0]) < 0.1 * rate  # straight before
    assert res.yaw_rate[1] == pytest.approx(rate, rel=0.2)  # turning after
    s = run_skills(dog, "trot", starts=1, seconds=6.0)
    names = [t["name"] for t in s["trials"]]
    assert names == ["turn left", "turn right", "slope up", "slope down", "rough"]
    left = s["trials"][0]
    assert left["turn_rate_target_deg"] == pytest.approx(45.0) and left["starts"] == 1
    assert left["fell"] + (left["turn_rate_deg"] is not None) == 1


def test_speed_int0_starts_a_segments_speed_loop(dog):
    """speed_int0: a course segment that does not slow down starts its speed integral from
    its own gait's value (here inside the canter's start ramp, where the integral does not
    move); one that slows down starts from 0, as every segment did before; a straight case
    beside a turning one (whose turn is a second segment, in the case runner) runs as it
    does alone, whatever its batch holds."""
    from warpquad.cases import CaseBatch, LocalRunner
    from warpquad.rollout import Rollout

    c = make_course([(1.0, "canter", 2.5, 0.0), (1.0, "canter", 3.0, 0.0), (1.0, "canter", 2.5, 0.0)])
    k = c.segments[0].gait.params.index("speed_int0")
    for seg in c.segments:
        seg.params[k] = 0.6
    r = Rollout(dog, c, worlds=1, threads=1)
    try:
        for t, want in ((1.05, 0.6), (2.05, 0.0)):  # the canter's speed ramp lasts 3.1 s
            r.reset(None, seed=0)
            r.run(t, record_hz=0)
            assert float(r.state.v_int.numpy()[0]) == pytest.approx(want, abs=1e-6)
    finally:
        r.close()
    g = wq.load_gait("canter")
    p = g.params.default.copy()
    p[k] = 0.6
    kw = dict(seconds=2.0, start_seed=5, speed_from=1.0, speed_to=2.0)
    lone = LocalRunner(dog, g, threads=1).run(CaseBatch.make(p[None], **kw))
    both = LocalRunner(dog, g, threads=1).run(
        CaseBatch.make(np.tile(p, (2, 1)), turn_rate=[0.0, 0.3], turn_start=[0.0, 1.0], **kw)
    )
    assert both.speed[0] == lone.speed[0] and both.path_speed[0] == lone.path_speed[0]


def test_speed_int0_slowing_phases_the_preload_in_along_the_ramp(dog):
    """speed_int0_slowing: a segment that slows down starts its speed integral from 0 and
    phases its gait's share x speed_int0 in along its speed ramp's smoothstep (here inside
    the canter's start ramp, where the loop's own integration does not move the integral):
    half of it halfway through the ramp, all of it after; at share 0 it stays at 0, as before."""
    from warpquad.control import schedule
    from warpquad.rollout import Rollout

    c = make_course([(1.0, "canter", 2.5, 0.0), (1.0, "canter", 3.0, 0.0), (1.0, "canter", 2.5, 0.0)])
    spec = c.segments[0].gait.params
    k, ks = spec.index("speed_int0"), spec.index("speed_int0_slowing")
    t_speed = float(schedule.blend_timing(c.segments[2].params[spec.index("stride_period")], -0.5)[2])
    assert 0.3 < t_speed < 0.95  # the slowing ramp ends inside the course (and the canter's 3.1-s start ramp)
    for share, checks in (
        (0.5, ((0.5 * t_speed, 0.3 * 0.5), (t_speed + 0.05, 0.3))),  # the smoothstep is 1/2 halfway
        (0.0, ((0.5 * t_speed, 0.0), (t_speed + 0.05, 0.0))),
    ):
        for seg in c.segments:
            seg.params[k], seg.params[ks] = 0.6, share
        r = Rollout(dog, c, worlds=1, threads=1)
        try:
            for dt_in, want in checks:
                r.reset(None, seed=0)
                r.run(2.0 + dt_in, record_hz=0)
                assert float(r.state.v_int.numpy()[0]) == pytest.approx(want, abs=1e-3), (share, dt_in)
        finally:
            r.close()


@wp.kernel
def _grade(m: K.Model, mid: wp.vec3, heading: wp.vec3, base: float, out: wp.array(dtype=float)):
    out[0] = CK.terrain_grade(m, 0, mid, heading, base)


@pytest.mark.parametrize(
    "t",
    [Terrain(), Terrain(kind="step", step_x=0.3, step_height=0.05), Terrain(kind="slope", angle_deg=8.0)]
    + [Terrain(kind="rough", rms=0.02, wavelength=0.4, seed=3)],
    ids=["flat", "step", "slope", "rough"],
)
def test_terrain_grade_is_the_ground_under_the_body(dog, t):
    """The leg frames pitch with the mean grade of the ground between them (the rise from
    under the pelvis to under the chest), not with the bump under the belly: 0 on flat
    ground and on a step's levels, the angle on a slope, the chord of the rough field."""
    sim = wq.Simulator(dog, worlds=1)
    sim.set_ground(t)
    out = wp.zeros(1, dtype=float)
    yaw, base, mid = 0.3, 0.55, np.array([2.0, 0.4, 0.4])
    h = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    wp.launch(_grade, dim=1, inputs=[sim.model, wp.vec3(*mid), wp.vec3(*h), base, out])
    a, b = mid - 0.5 * base * h, mid + 0.5 * base * h
    if t.kind in ("flat", "step"):
        assert out.numpy()[0] == 0.0
    else:
        rise = t.height(b[:1], b[1:2])[0] - t.height(a[:1], a[1:2])[0]
        assert out.numpy()[0] == pytest.approx(np.arctan(rise / base), abs=1e-4)
    if t.kind == "slope":  # along a heading at yaw 0.3 the slope's grade is atan(tan 8 deg cos 0.3)
        assert out.numpy()[0] == pytest.approx(np.arctan(np.tan(np.radians(8.0)) * np.cos(yaw)), abs=1e-4)


def test_trot_crosses_rough_ground(dog):
    """2 cm RMS rough ground (0.4 m correlation), 6 fields x 2 starts x 12 s. Before the
    controller read the terrain along its swings and under its stance feet
    (docs/controller.md, uneven ground) the trot fell in 10 of these 12 runs; then in 1.
    It slows for the broken ground (rough_slow), to about 85% of its target."""
    from warpquad.cases import CaseBatch, run_batch

    g = wq.load_gait("trot")
    fields = [Terrain(kind="rough", rms=0.02, wavelength=0.4, seed=s) for s in range(1, 7) for _ in range(2)]
    b = CaseBatch.make(np.tile(g.params.default, (12, 1)), seconds=12.0, start_seed=[11, 12] * 6, terrain=fields)
    res = run_batch(dog, g, b)
    assert res.fallen.sum() <= 1, res.fall_time
    assert np.all(res.speed[~res.fallen] > 0.75 * g.target_speed), res.speed


def _clockwork_trot(seconds=4.0, hz=100.0):
    """A synthetic one-world trot trajectory that follows its gait graph exactly: each foot
    on the ground for half the stride from its gait-graph footfall, the pelvis at the
    target speed along x. Returns (course, trajectory, stride period [s])."""
    c = make_course([(seconds, "trot", 2.0, 0.0)])
    seg = c.segments[0]
    T = float(seg.params[seg.gait.params.index("stride_period")])
    time = np.arange(int(seconds * hz)) / hz
    phase = seg.gait.footfall_phase(seg.params)
    contact = np.zeros((len(time), 1, 4), dtype=bool)
    for f in range(4):
        contact[:, 0, f] = ((time / T - phase[f]) % 1.0) < 0.5
    pos = np.zeros((len(time), 1, 1, 3))
    pos[:, 0, 0, 0] = 2.0 * time
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(time), 1, 1, 1))
    tr = wq.Trajectory(
        time=time,
        body_pos=pos,
        body_quat=quat,
        foot_contact=contact,
        fallen=np.zeros(1, dtype=bool),
        fall_time=-np.ones(1),
        diverged=np.zeros(1, dtype=bool),
        body_names=["pelvis"],
    )
    return c, tr, T


def test_settle_counts_footfalls_not_contact_flicker():
    """A transition settles once every stride follows the gait graph at its speed. Contact
    flicker is no footfall (Trajectory.touchdowns' rule): a one-sample touch just after
    lift-off and a foot due at phase 0 landing a sample before the LH leave a settled
    gait settled (the first made the tour's walk and trot 'never settle'); a real phase
    error in the last strides does not."""
    from warpquad.course import settle_time, stride_errors

    c, tr, T = _clockwork_trot()
    seg = c.segments[0]
    clean = settle_time(tr, 0, seg, 0.0, 4.0)
    lh, err, speed = stride_errors(tr, 0, seg, 0.0, 4.0)
    assert len(lh) >= 8 and np.all(err <= 0.02) and speed == pytest.approx(2.0, rel=0.02)
    assert clean == pytest.approx(lh[0], abs=1e-9)

    flick = tr.foot_contact.copy()
    lift = np.flatnonzero(flick[:-1, 0, 2] & ~flick[1:, 0, 2])[-2] + 1  # a late LH lift-off
    flick[lift + 2, 0, 2] = True  # touches for one sample 20 ms into the swing
    rf_td = np.flatnonzero(~flick[:-1, 0, 1] & flick[1:, 0, 1])[-3] + 1
    flick[rf_td - 1, 0, 1] = True  # RF (due at phase 0) lands a sample early
    from dataclasses import replace

    assert settle_time(replace(tr, foot_contact=flick), 0, seg, 0.0, 4.0) == pytest.approx(clean)

    late = tr.foot_contact.copy()
    shift = int(round(0.25 * T * 100))
    late[-2 * int(T * 100) :, 0, 1] = np.roll(tr.foot_contact[:, 0, 1], shift)[-2 * int(T * 100) :]
    assert np.isnan(settle_time(replace(tr, foot_contact=late), 0, seg, 0.0, 4.0))


def test_settle_parts_tell_the_graph_from_the_speed():
    """settle_times splits the settling into the gait graph's and the speed's: a clockwork
    trot that runs slow for its first 1.5 s has its graph settled from the first stride and
    its speed (and so the whole) only once it is at speed; one whose feet are off the graph
    in its last strides never settles its graph, whatever its speed."""
    from dataclasses import replace

    from warpquad.course import settle_times, stride_errors

    c, tr, T = _clockwork_trot()
    seg = c.segments[0]
    lh = stride_errors(tr, 0, seg, 0.0, 4.0)[0]
    pos = tr.body_pos.copy()
    x = np.where(tr.time < 1.5, 1.5 * tr.time, 1.5 * 1.5 + 2.0 * (tr.time - 1.5))  # 25% slow, then at speed
    pos[:, 0, 0, 0] = x
    slow = settle_times(replace(tr, body_pos=pos), 0, seg, 0.0, 4.0)
    assert slow["graph"] == pytest.approx(lh[0], abs=1e-9)
    first_fast = lh[np.flatnonzero(lh >= 1.5)[0]]  # the first stride wholly at speed
    assert slow["speed"] == pytest.approx(first_fast, abs=1e-9) and slow["settle"] == pytest.approx(first_fast)

    late = tr.foot_contact.copy()
    n = 2 * int(T * 100)
    late[-n:, 0, 1] = np.roll(tr.foot_contact[:, 0, 1], int(round(0.25 * T * 100)))[-n:]
    off = settle_times(replace(tr, foot_contact=late), 0, seg, 0.0, 4.0)
    assert np.isnan(off["graph"]) and np.isnan(off["settle"]) and off["speed"] == pytest.approx(lh[0], abs=1e-9)


def test_transitions_pass_through_the_gaits_between():
    """A transition between gaits whose speeds have ladder gaits between them passes through
    those, each at its hand-set speed: a direct blend from the transverse gallop (4.5 m/s)
    into the pace fell in 4 of 4 starts; through the canter and the trot none does. Within
    one gait, and between neighbours (the tour's every transition), there is no chain."""
    from warpquad.course import transition_chain

    c = make_course([(5.0, "transverse_gallop", 4.5, 0.0), (6.0, "pace", 1.4, 0.0)])
    assert c.via(1) == ["canter", "trot"]
    up = make_course([(2.0, "walk", 1.0, 0.0), (2.0, "rotary_gallop", 5.5, 0.0)])
    assert up.via(1) == ["trot", "canter", "transverse_gallop"]
    t0, P, _, _ = up.schedule()
    assert len(t0) == 5 and np.all(np.diff(t0) >= 0) and t0[-1] <= 4.0  # squeezed into its segment
    speed = up.segments[0].gait.params.index("speed")
    assert P[:, speed] == pytest.approx([1.0, 2.0, 3.0, 4.5, 5.5])  # each at its hand-set speed
    same = make_course([(2.0, "trot", 2.0, 0.0), (2.0, "trot", 5.0, 0.0)])
    assert transition_chain(*same.segments) == [] and len(same.schedule()[0]) == 2
    fast_trot = make_course([(2.0, "trot", 3.5, 0.0), (2.0, "walk", 1.0, 0.0)])
    assert fast_trot.via(1) == []  # no rung between the trot and the walk, whatever the speeds
    pace_up = make_course([(2.0, "pace", 1.4, 0.0), (2.0, "canter", 3.0, 0.0)])
    assert pace_up.via(1) == ["trot"]  # the pace is no rung: its speed places it
    tour = find_course("tour")
    assert all(tour.via(k) == [] for k in range(len(tour.segments)))
    tr = wq.rollout(wq.load_dog(), c, worlds=2, seed=5)
    res = analyze(tr, c)
    assert not any(w["fallen"] for w in res["worlds"])
    assert res["segments"][1]["via"] == ["canter", "trot"]


def test_a_gait_change_in_a_turn_comes_before_the_new_turn_rate():
    """Where the gait and the turn rate both change, the gait changes at the gentler of the
    two rates (straight if they turn opposite ways) and the turn rate after it: a canter
    turning at 20 deg/s into a trot at 30 fell in 2 of 8 starts when both blended at
    once, into a walk at 30 in 5 of 8; a walk at 30 into the rotary gallop (through the
    trot, canter and transverse gallop) fell in 8 of 8 when the gallops turned at 30."""
    c = make_course([(5.0, "canter", 3.0, 20.0), (8.0, "trot", 2.0, 30.0)])
    t0, P, turn, _ = c.schedule()
    assert np.degrees(turn) == pytest.approx([20.0, 20.0, 30.0])
    speed = c.segments[0].gait.params.index("speed")
    assert P[1, speed] == P[2, speed] == 2.0 and t0[1] == 5.0
    T_trot = c.segments[1].params[c.segments[1].gait.params.index("stride_period")]
    from warpquad.course import PASSAGE_BLEND_STRIDES, PASSAGE_SPEED_UP_RATE

    assert t0[2] - t0[1] == pytest.approx(max(PASSAGE_BLEND_STRIDES * T_trot, 1.0 / schedule.SLOW_DOWN_RATE))
    # the gait change blends at the passages' rates, the turn-only entry after it at the defaults
    timing = c.schedule()[3]
    f = np.float32
    assert timing[1, 0] == f(PASSAGE_BLEND_STRIDES) * f(T_trot) and timing[2, 0] == f(schedule.BLEND_STRIDES) * f(
        T_trot
    )
    up = make_course([(5.0, "trot", 2.0, 20.0), (8.0, "canter", 3.0, 30.0)])
    T_canter = up.segments[1].params[up.segments[1].gait.params.index("stride_period")]
    assert up.schedule()[3][1, 2] == max(f(PASSAGE_BLEND_STRIDES) * f(T_canter), f(1.0) / f(PASSAGE_SPEED_UP_RATE))
    back = make_course([(5.0, "canter", 3.0, 20.0), (8.0, "walk", 1.0, -30.0)])
    assert np.degrees(back.schedule()[2]) == pytest.approx([20.0, 0.0, 0.0, -30.0])  # via the trot, straight
    same = make_course([(5.0, "trot", 2.0, 0.0), (8.0, "trot", 2.0, 45.0)])
    assert len(same.schedule()[0]) == 2  # within one gait the turn blends as before


def test_slope_carry_climbs_and_touches_nothing_else(dog):
    """slope_carry (docs/controller.md): the walk climbs 8 degrees at about 0.44 m/s of its
    1.0 without it and about 0.6 with its default (0.4 and 0.7 before the walk's
    retuning); on flat ground and on a height field the parameter changes no rollout,
    bit for bit."""
    from warpquad.cases import CaseBatch, run_batch

    g = wq.load_gait("walk")
    i = g.params.index("slope_carry")
    assert g.params.default[i] > 0.5
    off = g.params.default.copy()
    off[i] = 0.0
    up = Terrain(kind="slope", angle_deg=8.0)
    b = CaseBatch.make(
        np.stack([g.params.default, g.params.default, off, off]),
        seconds=12.0,
        start_seed=[3, 4, 3, 4],
        terrain=[up] * 4,
        speed_from=8.0,
        speed_to=12.0,
    )
    res = run_batch(dog, g, b)
    assert not res.fallen.any(), res.fall_time
    assert np.all(res.speed[:2] > 0.55) and np.all(res.speed[2:] < 0.5), res.speed
    for t in (None, Terrain(kind="rough", rms=0.02, wavelength=0.4, seed=2)):
        on = wq.rollout(dog, g, 2.0, params=g.params.default, worlds=1, seed=3, terrain=t)
        no = wq.rollout(dog, g, 2.0, params=off, worlds=1, seed=3, terrain=t)
        assert np.array_equal(on.body_pos, no.body_pos)


def test_rough_ki_keeps_the_walk_up_on_rough_ground_and_touches_nothing_else(dog):
    """rough_ki (docs/controller.md): on 2-cm rough ground the walk's speed integral winds
    up and the harder push tips it; with its default share (0.25) of speed_ki on a height
    field the walk crosses, from all 8 starts, the field that fells 2 of them at the full
    integral (every start before the walk's retuning: its less sideways foot placement
    and steadier trunk ride the bumps better). On flat ground the parameter changes no
    rollout, bit for bit."""
    from warpquad.cases import CaseBatch, run_batch

    g = wq.load_gait("walk")
    i = g.params.index("rough_ki")
    assert g.params.default[i] < 0.5
    full = g.params.default.copy()
    full[i] = 1.0
    field = Terrain(kind="rough", rms=0.02, wavelength=0.4, seed=1, extent=(-5.0, 34.0, -6.0, 6.0))
    b = CaseBatch.make(
        np.repeat(np.stack([g.params.default, full]), 8, axis=0),
        seconds=20.0,
        start_seed=np.tile(np.arange(8) + 3, 2),
        terrain=[field] * 16,
        speed_from=10.0,
        speed_to=20.0,
    )
    res = run_batch(dog, g, b)
    assert res.fallen[:8].sum() == 0 and res.fallen[8:].sum() >= 2, res.fallen
    assert np.all(res.path_speed[:8][~res.fallen[:8]] > 0.5 * g.target_speed), res.path_speed
    on = wq.rollout(dog, g, 2.0, params=g.params.default, worlds=1, seed=3)
    no = wq.rollout(dog, g, 2.0, params=full, worlds=1, seed=3)
    assert np.array_equal(on.body_pos, no.body_pos)


def test_rough_slow_slows_the_trot_for_broken_ground_and_touches_nothing_else(dog):
    """rough_slow (docs/controller.md): on the rough course's field (2 cm, seed 1) the trot
    at its full 2 m/s falls where the ground drops 11 cm in 0.7 m; slowing for the relief
    ahead, it crosses the field from every start, slower but not stopped. On flat ground and
    a slope (not a height field) the parameter changes no rollout, bit for bit."""
    g = wq.load_gait("trot")
    i = g.params.index("rough_slow")
    assert g.params.default[i] > 0.0
    off = g.params.default.copy()
    off[i] = 0.0
    field = Terrain(kind="rough", rms=0.02, wavelength=0.4, seed=1)
    tr = wq.rollout(
        dog,
        g,
        20.0,
        params=np.stack([g.params.default] * 12 + [off] * 12),
        worlds=24,
        seed=0,
        terrain=field,
        record_hz=10,
    )
    fell = np.asarray(tr.fallen)
    assert fell[:12].sum() == 0 and fell[12:].sum() >= 3, fell
    x = np.asarray(tr.body_pos)[:, :12, 0, 0]
    t = np.asarray(tr.time)
    k = np.searchsorted(t, 10.0)
    v = (x[-1] - x[k]) / (t[-1] - t[k])
    assert np.all(v > 0.75 * g.target_speed) and np.all(v < 0.95 * g.target_speed), v
    for ter in (None, Terrain(kind="slope", angle_deg=-8.0)):
        on = wq.rollout(dog, g, 2.0, params=g.params.default, worlds=1, seed=3, terrain=ter)
        no = wq.rollout(dog, g, 2.0, params=off, worlds=1, seed=3, terrain=ter)
        assert np.array_equal(on.body_pos, no.body_pos)


def test_skill_judge_needs_half_the_speed_on_uneven_ground():
    """A slope or rough-ground trial passes only standing and at least UNEVEN_MIN_SPEED of
    the target speed along the path (a dog that stops has not crossed it); a turn keeps
    its own criteria, and a fall fails either."""
    from types import SimpleNamespace

    from warpquad import skills

    g = wq.load_gait("walk")
    tl = skills.trials(g)
    kinds = [t["kind"] for t in tl]
    rough, turn = kinds.index("rough"), kinds.index("turn")
    v = g.target_speed
    res = SimpleNamespace(
        fallen=np.array([False, False, False, True, False]),
        yaw_rate=np.array([0.0, 0.0, 0.0, 0.0, tl[turn]["turn"]]),
        path_speed=np.array([0.6 * v, 0.4 * v, np.nan, 0.9 * v, 0.95 * v]),
    )
    j = skills.judge(g, tl, np.array([rough, rough, rough, rough, turn]), res)
    assert j["passed"].tolist() == [True, False, False, False, True]


def test_a_bundled_course_is_found_by_name_or_its_repository_path(tmp_path, monkeypatch):
    """run --course takes a bundled course's name (tour) or its path in the repository
    (scenes/courses/tour.toml) from any directory, as --gait takes a gait's name."""
    from warpquad.course import find_course

    monkeypatch.chdir(tmp_path)
    a = find_course("tour")
    b = find_course("scenes/courses/tour.toml")
    assert a.path == b.path and a.path.exists() and len(a.segments) == len(b.segments) > 1
    mine = tmp_path / "scenes" / "courses" / "tour.toml"  # a file of one's own wins
    mine.parent.mkdir(parents=True)
    mine.write_text('[[segment]]\nduration = 1.0\ngait = "walk"\nspeed = 1.0\n')
    assert len(find_course("scenes/courses/tour.toml").segments) == 1


def test_a_gait_files_transition_table_sets_how_courses_blend_into_it(tmp_path):
    """[transition] in a gait file: the rotary gallop's own blend (3 strides) and speed-up
    rate (1.25 m/s^2) against the defaults, the pace's slowing lag (0: slowing into it, its
    blend starts with the speed's ramp); the plan is the kernel's float32 reading; bad keys
    and values name the key."""
    from warpquad.control.gait import load_gait
    from warpquad.errors import SceneError

    rot, trans = wq.load_gait("rotary_gallop"), wq.load_gait("transverse_gallop")
    assert rot.transition == {"blend_strides": 3.0, "speed_up_rate": 1.25}
    assert trans.transition == {} and wq.load_gait("pace").transition == {"slowing_lag": 0.0}
    c = make_course([(3.0, "canter", 3.0, 0.0), (3.0, "transverse_gallop", 4.5, 0.0), (3.0, "rotary_gallop", 5.5, 0.0)])
    _, P, _, timing = c.schedule()
    iT = trans.params.index("stride_period")
    f = np.float32
    assert timing.dtype == np.float32 and not timing[0].any()
    assert timing[1, 0] == f(schedule.BLEND_STRIDES) * f(P[1, iT])  # the default blend
    assert timing[1, 2] == f(1.5) / f(schedule.SPEED_UP_RATE)  # 1.5 m/s more at the default rate
    assert timing[2, 0] == f(3.0) * f(P[2, iT]) and timing[2, 2] == f(1.0) / f(1.25)  # the rotary's own
    assert timing[2, 1] == 0.0  # speeding up: no lag
    down = make_course([(3.0, "rotary_gallop", 5.5, 0.0), (3.0, "transverse_gallop", 4.5, 0.0)])
    t = down.schedule()[3][1]
    assert t[2] == f(1.0) / f(schedule.SLOW_DOWN_RATE) and t[1] == f(schedule.SLOWING_GAIT_LAG) * (t[2] - t[0])
    assert t[1] > 0.0
    down = make_course([(3.0, "trot", 2.0, 0.0), (3.0, "pace", 1.4, 0.0)])
    t = down.schedule()[3][1]
    assert t[2] > t[0] and t[1] == 0.0  # the pace's own lag: none
    text = trans.path.read_text()  # a gait file without a [transition] table
    # within one gait too: the rotary gallop sped up from 4.5 to 5.5 m/s at its own rate
    same = make_course([(3.0, "rotary_gallop", 4.5, 0.0), (3.0, "rotary_gallop", 5.5, 0.0)]).schedule()[3][1]
    assert same[0] == f(3.0) * f(P[2, iT]) and same[2] == f(1.0) / f(1.25)
    for bad, key in (
        ("blend_strides = 0.0", "transition.blend_strides"),
        ("blend_strides = 11.0", "transition.blend_strides"),
        ('blend_strides = "3"', "transition.blend_strides"),
        ("speed_up_rate = true", "transition.speed_up_rate"),
        ("lag = 1.0", "transition.lag"),
        ("slowing_lag = -0.1", "transition.slowing_lag"),
        ("slowing_lag = 1.5", "transition.slowing_lag"),
    ):
        g = tmp_path / "g.toml"
        g.write_text(text.replace("\n[params]\n", f"\n[transition]\n{bad}\n\n[params]\n", 1))
        with pytest.raises(SceneError) as e:
            load_gait(g)
        assert e.value.key == key and str(g) in str(e.value), str(e.value)
    g.write_text("transition = 3\n" + text)  # not a table
    with pytest.raises(SceneError) as e:
        load_gait(g)
    assert e.value.key == "transition" and str(g) in str(e.value), str(e.value)


def test_passages_blend_at_the_passage_rates():
    """A walk -> rotary gallop passage (long enough not to be squeezed) blends into the
    trot, canter, transverse and rotary gallop each over PASSAGE_BLEND_STRIDES of their
    strides, the speed at PASSAGE_SPEED_UP_RATE, and holds each gait between as long as
    its blend takes: quicker blends through gaits barely reached fell. A direct transition
    keeps the quick defaults."""
    from warpquad.course import PASSAGE_BLEND_STRIDES, PASSAGE_SPEED_UP_RATE

    c = make_course([(3.0, "walk", 1.0, 0.0), (20.0, "rotary_gallop", 5.5, 0.0)])
    t0, P, _, timing = c.schedule()
    iT = c.segments[0].gait.params.index("stride_period")
    f = np.float32
    for k, dv in zip(range(1, 5), (1.0, 1.0, 1.5, 1.0)):
        assert timing[k, 0] == f(PASSAGE_BLEND_STRIDES) * f(P[k, iT])
        assert timing[k, 2] == max(timing[k, 0], f(dv) / f(PASSAGE_SPEED_UP_RATE))
    np.testing.assert_allclose(np.diff(t0)[1:], timing[1:4, 2], rtol=1e-6)  # each held for its blend
    _, Pd, _, direct = make_course([(3.0, "trot", 2.0, 0.0), (3.0, "canter", 3.0, 0.0)]).schedule()
    assert direct[1, 0] == f(schedule.BLEND_STRIDES) * f(Pd[1, iT])
    assert direct[1, 2] == f(1.0) / f(schedule.SPEED_UP_RATE)


def test_course_delay_shifts_a_worlds_transitions(dog):
    """Rollout.reset(course_delay=): world w's segments after the first start that much
    later, and analyze(delay=) measures each world over its own segments."""
    from warpquad.errors import WarpquadError
    from warpquad.rollout import Rollout

    c = make_course([(1.0, "trot", 2.0, 0.0), (1.0, "trot", 2.2, 0.0)])
    r = Rollout(dog, c, worlds=2)
    try:
        with pytest.raises(WarpquadError, match="course_delay"):
            r.reset(None, seed=5, course_delay=[0.0, -0.1])
        r.reset(None, seed=5, course_delay=[0.0, 0.25])
        assert r.schedule.t0.numpy()[:, 1] == pytest.approx([1.0, 1.25])
        tr = r.run(2.25, record_hz=100.0)
    finally:
        r.close()
    res = analyze(tr, c, delay=[0.0, 0.25])
    plain_res = analyze(tr, c)
    # world 1's first segment is measured over its own, longer window; world 0's is the same
    s0, p0 = res["segments"][0]["speed_by_world"], plain_res["segments"][0]["speed_by_world"]
    assert s0[0] == p0[0] and s0[1] != p0[1]
    # at 1.1 s world 0 blends toward the second segment's speed, world 1 still holds the first
    sch = r.schedule
    p = wp.array(np.tile(c.segments[0].params, (2, 1)).astype(np.float32), dtype=float)
    wp.launch(_sched, dim=2, inputs=[sch, p, 1.1, wp.zeros(2, dtype=float)])
    iv = c.segments[0].gait.params.index("speed")
    assert p.numpy()[0, iv] > 2.0 + 1e-4 and p.numpy()[1, iv] == pytest.approx(2.0)
    from warpquad.course import spread_delay

    T = c.segments[0].params[c.segments[0].gait.params.index("stride_period")]
    assert spread_delay(c, 4) == pytest.approx([0.0, T / 4, T / 2, 3 * T / 4])  # over the first gait's stride
    assert res["segments"][1]["speed_by_world"][0] is not None and res["segments"][1]["speed_by_world"][1] is not None
    plain = Rollout(dog, "trot", worlds=1)
    try:
        with pytest.raises(WarpquadError, match="course_delay"):
            plain.reset(None, course_delay=[0.1])
    finally:
        plain.close()


def test_lead_change_acts_on_turns_away_from_the_lead_only(dog):
    """lead_change: the transverse gallop has a right lead (its right legs land second of
    each pair), so it mirrors its gait graph turning left and not turning right. Straight
    and turning right it runs bit for bit as without it; turning left it does not (its
    search's best turned left from 161 of 192 starts without it, from 192 with it:
    docs/controller.md)."""
    from warpquad.cases import CaseBatch, run_batch

    g = wq.load_gait("transverse_gallop")
    on = g.params.default.copy()
    touch = {k: (on[g.params.index(f"liftoff_{k}")] + on[g.params.index(f"swing_{k}")]) % 1.0 for k in ("LF", "RF")}
    assert (touch["RF"] - touch["LF"]) % 1.0 < 0.5  # a right lead
    assert on[g.params.index("lead_change")] == 1.0  # on in its hand-set (docs/controller.md)
    off = on.copy()
    off[g.params.index("lead_change")] = 0.0
    turn = np.radians(20.0)
    P = np.stack([off, on] * 3)
    b = CaseBatch.make(
        P, seconds=3.0, start_seed=[3] * 6, turn_rate=[0.0, 0.0, -turn, -turn, turn, turn], turn_start=1.0
    )
    res = run_batch(dog, g, b)
    assert not res.fallen.any()
    for k in (0, 2):  # straight, and turning right (towards the lead): the same
        assert res.path_speed[k] == res.path_speed[k + 1] and res.yaw_rate[k] == res.yaw_rate[k + 1]
    assert res.yaw_rate[4] != res.yaw_rate[5]  # turning left: the graph mirrored


def test_turn_frame_lateral_acts_in_turns_only(dog):
    """turn_frame_lateral measures each leg frame's sideways velocity in its own heading,
    which the spine's bend turns away from the middle one: on a straight path (no bend)
    the walk runs bit for bit as without it; in a 60 deg/s turn its placement differs (the
    hand-set walk's pelvis ran 13 degrees off its heading without it, docs/controller.md)."""
    from warpquad.cases import CaseBatch, run_batch

    g = wq.load_gait("walk")
    assert g.params.default[g.params.index("turn_frame_lateral")] == 1.0  # the walk's hand-set uses it
    on = g.params.default.copy()
    off = on.copy()
    off[g.params.index("turn_frame_lateral")] = 0.0
    P = np.stack([off, on, off, on])
    b = CaseBatch.make(
        P, seconds=4.0, start_seed=[3] * 4, turn_rate=[0.0, 0.0, np.radians(60.0), np.radians(60.0)], turn_start=1.0
    )
    res = run_batch(dog, g, b)
    assert not res.fallen.any()
    assert res.path_speed[0] == res.path_speed[1] and res.yaw_rate[0] == res.yaw_rate[1]  # straight: the same
    assert res.path_speed[2] != res.path_speed[3]  # turning: not
