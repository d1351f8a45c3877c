"""friction.py: the true arm's joint friction, alone and in the closed loop, against references."""

from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from test_params import edited
from test_simulate import scipy_reference

from acm_design import InputError, load_model
from acm_design.model.friction import FRICTION_MODES, friction_function, friction_vector
from acm_design.simulation.simulate import SimSettings, Simulator

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PUMA = Path(__file__).parents[1] / "models" / "puma560.toml"
FILE = tomllib.loads(PUMA.read_text())["friction"]
V_S = FILE["v_s"]


@lru_cache(maxsize=1)
def rtb_links():
    rtb = pytest.importorskip("roboticstoolbox")
    return rtb.models.DH.Puma560().links[:3]


def numpy_friction(mode: str = "full"):
    """tau_f(qdot) from the model file's numbers and roboticstoolbox's gear ratios, in NumPy.

    Written apart from acm_design: viscous ``B G^2 qdot``; Coulomb ``|G| Tc+`` for
    qdot >> v_s and ``|G| Tc-`` for qdot << -v_s, blended by ``s = tanh(qdot / v_s)``
    with the weights ``s (1 + s) / 2`` (of Tc+) and ``-s (1 - s) / 2`` (of Tc-).
    """
    gear = np.abs([float(lk.G) for lk in rtb_links()])
    B, tc_plus, tc_minus = (np.asarray(FILE[k], float) for k in ("B", "Tc_plus", "Tc_minus"))
    viscous = mode in ("viscous", "full")
    coulomb = mode in ("coulomb", "full")

    def tau_f(qd):
        s = np.tanh(np.asarray(qd, float) / V_S)
        out = np.zeros(3)
        if viscous:
            out = out + B * gear**2 * qd
        if coulomb:
            out = out + gear * (tc_plus * s * (1 + s) / 2 - tc_minus * s * (1 - s) / 2)
        return out

    return tau_f


@pytest.fixture(scope="module")
def sim():
    return Simulator()  # its artifacts are the session's (one per controller)


@pytest.fixture(scope="module")
def model():
    return load_model()


# ------------------------------------------------------------ the torque itself


def test_the_model_file_holds_roboticstoolbox_friction(model):
    for j, lk in enumerate(rtb_links()):
        assert model.arm.friction.B[j] == lk.B
        assert (model.arm.friction.Tc_plus[j], model.arm.friction.Tc_minus[j]) == tuple(lk.Tc)
    assert model.arm.friction.v_s == V_S == 0.01


@pytest.mark.parametrize("mode", FRICTION_MODES)
def test_friction_torque_is_roboticstoolbox_link_friction(model, mode):
    """``tau_f = -Link.friction(qd)`` for |qd| >= 20 v_s (tanh = sign to rounding), joints 1-3.

    roboticstoolbox has viscous-only (``coulomb=False``) and full; Coulomb only is
    their difference.
    """
    links = rtb_links()
    fn = friction_function(3)
    vector = model.friction_input(mode)
    rng = np.random.default_rng(13)
    scale = np.array([1.0, -1 / 0.7, 1.3])  # every |qdot_j| >= 20 v_s
    speeds = np.concatenate([20 * V_S * np.array([1, -1]), rng.uniform(-3, 3, 40)])
    for qd in speeds[np.abs(speeds) >= 20 * V_S]:
        qdot = qd * scale
        ours = np.asarray(fn(qdot=qdot, friction=vector)["tau_f"]).ravel()
        for j, lk in enumerate(links):
            full, viscous = lk.friction(qdot[j]), lk.friction(qdot[j], coulomb=False)
            rtb = {"none": 0.0, "viscous": viscous, "coulomb": full - viscous, "full": full}[mode]
            assert ours[j] == pytest.approx(-rtb, rel=1e-12, abs=1e-12), (mode, j, qd)
        assert np.array_equal(model.friction_torque(qdot, mode), ours)


@pytest.mark.parametrize("mode", FRICTION_MODES)
def test_friction_only_dissipates_and_vanishes_at_rest(model, mode):
    rng = np.random.default_rng(4)
    qd = np.concatenate([rng.uniform(-s, s, (200, 3)) for s in (0.1 * V_S, V_S, 10 * V_S, 3.0)])
    batch = friction_function(3).map(len(qd))
    tau = np.asarray(batch(qd.T, model.friction_input(mode))).T
    assert np.all(tau * qd >= 0)  # per joint: friction opposes the motion
    reference = numpy_friction(mode)
    assert np.allclose(tau, [reference(v) for v in qd], rtol=1e-13, atol=1e-13)
    assert np.array_equal(model.friction_torque(qd[0], mode), tau[0])
    assert np.array_equal(model.friction_torque(np.zeros(3), mode), np.zeros(3))


def test_mode_none_is_exactly_zero():
    """All-zero input (mode none, or an omitted input): tau - tau_f is tau to the last bit."""
    fn = friction_function(3)
    for qd in ([1e3, -1e3, 0.0], [1e-300, -5e-324, 2.0]):
        assert np.all(np.asarray(fn(qdot=qd, friction=np.zeros(10))["tau_f"]) == 0.0)
        assert np.all(np.asarray(fn(qdot=qd)["tau_f"]) == 0.0)  # CasADi fills in zeros


# ---------------------------------------------------------------- closed loop


# name, compared horizon [s], delay mode: the continuous loop and the sampled-data arm
# integration (its own path, acm_design.simulation.sampled)
FULL = [("CTM/L", 1.0, "none"), ("ACM/L", 0.6, "none"), ("CTM/LD", 1.0, "sampled")]


@pytest.mark.parametrize("name,horizon,mode", FULL)
def test_full_friction_run_agrees_with_scipy_reference(name, horizon, mode):
    """The loop with friction ``full`` against the SciPy reference plus the NumPy friction."""
    s = Simulator(settings=SimSettings(horizon=horizon, friction="full"))
    res = s.run(name, delay_mode=mode if mode != "none" else None)
    assert res.friction == {"mode": "full", "v_s": V_S} and res.delay_mode == mode
    assert res.unstable_at is None
    method = name.split("/")[0]
    ref = scipy_reference(
        method, 5.0, None, mode, horizon=horizon, rtol=1e-9, friction=numpy_friction()
    )
    t = res.signals["t"][0][::10]
    ours = res.signals["hand_error"][0][::10]
    theirs = np.array([ref(ti) for ti in t])
    # measured 1.3e-6 mm (CTM/L), 3.1e-7 mm (ACM/L), 5.6e-6 mm (CTM/LD sampled): RK4's
    # error at h = 0.5 ms with the stiff Coulomb term near qdot = 0 (h / 2 divides it by
    # 12-14; the frictionless loop's is ~4e-8 mm); friction itself moves P_e by ~10 mm
    assert np.abs(ours - theirs).max() < 2e-5
    frictionless = s.run(name, delay_mode=mode if mode != "none" else None, friction="none")
    assert np.abs(frictionless.signals["hand_error"][0][::10] - theirs).max() > 0.1


def _same(a, b):
    assert a.status == b.status
    assert set(a.signals) == set(b.signals)
    for key in a.signals:
        assert np.array_equal(a.signals[key], b.signals[key]), key


@pytest.mark.parametrize(
    "name,options",
    [("ACM/L", {}), ("CTM/LD", {"delay_mode": "loop"}), ("CTM/LD", {"delay_mode": "sampled"})],
)
def test_mode_none_is_bit_identical_to_a_run_without_friction(sim, name, options):
    plain = sim.run(name, **options)
    assert plain.friction == {"mode": "none", "v_s": None}
    _same(plain, sim.run(name, friction="none", **options))
    explicit = Simulator(settings=SimSettings(friction="none")).run(name, **options)
    _same(plain, explicit)
    spec = sim.spec(name, delay_mode=options.get("delay_mode"))
    assert not spec.friction_input.any()
    assert sim.run(name, friction="viscous", **options).signals["q"][:, -1].tolist() != (
        plain.signals["q"][:, -1].tolist()
    )


def test_settings_record_friction_and_v_s(sim):
    s = SimSettings(friction="coulomb", friction_vs=0.02)
    spec = Simulator(settings=s).spec("ACM/L")
    assert spec.friction_info == {"mode": "coulomb", "v_s": 0.02}
    assert spec.friction_input[-1] == 50.0 and not spec.friction_input[:3].any()
    assert sim.spec("ACM/L", friction="viscous").friction_info == {"mode": "viscous", "v_s": None}


# ---------------------------------------------------------------------- errors


def _one_line(info):
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("mode", ["bogus", "", "Full", None, 1])
def test_bad_mode(sim, mode):
    with pytest.raises(
        InputError, match=r"friction mode .* unknown \(known: none, viscous, coulomb, full\)"
    ) as info:
        SimSettings(friction=mode)
    _one_line(info)
    if isinstance(mode, str):
        with pytest.raises(InputError, match=f"friction mode {mode!r} unknown"):
            sim.run("ACM/L", friction=mode)


@pytest.mark.parametrize("v_s", [0.0, -0.01, 11.0, float("nan"), "fast", True])
def test_bad_v_s_setting(v_s):
    with pytest.raises(InputError, match=r"friction v_s = .*") as info:
        SimSettings(friction="full", friction_vs=v_s)
    _one_line(info)


@pytest.mark.parametrize(
    "old,new,message",
    [
        (
            "B = [1.48e-3,",
            "B = [-1.48e-3,",
            r"friction\.B = \[-0\.00148, .*\]: entries must be >= 0",
        ),
        (
            "Tc_plus = [0.395,",
            "Tc_plus = [-0.395,",
            r"friction\.Tc_plus = .*: entries must be >= 0",
        ),
        (
            "Tc_minus = [-0.435,",
            "Tc_minus = [0.435,",
            r"friction\.Tc_minus = .*: entries must be <= 0",
        ),
        ("B = [1.48e-3, ", "B = [", r"friction\.B = .*: expected a list of 3 numbers"),
        ("B = [1.48e-3,", 'B = ["x",', r"friction\.B = .*: expected a list of 3 numbers"),
        ("B = [1.48e-3,", "B = [1e9,", r"friction\.B = .*: \|entries\| must be <= 1000"),
        ("B = [1.48e-3,", "B = [inf,", r"friction\.B = .*: entries must be finite"),
        ("v_s = 0.01", "v_s = 0.0", r"friction\.v_s = 0\.0 rad/s: must be in \(0, 10\] rad/s"),
        ("v_s = 0.01", "v_s = -1", r"friction\.v_s = -1 rad/s: must be in \(0, 10\]"),
        ("v_s = 0.01", 'v_s = "slow"', r"friction\.v_s = 'slow': expected a number"),
        ("v_s = 0.01", "v_s = 0.01\ncolour = 1", r"\[friction\] has unknown field\(s\) colour"),
        ("Tc_plus = [0.395, 0.126, 0.132]\n", "", r"friction: missing field 'Tc_plus'"),
        ('source = "Viscous', "source = 3 #", r"friction\.source = 3: expected a provenance note"),
    ],
)
def test_bad_friction_table(tmp_path, old, new, message):
    with pytest.raises(InputError, match=message) as info:
        load_model(edited(tmp_path, old, new))
    _one_line(info)


def test_friction_needs_a_friction_table(tmp_path):
    text = PUMA.read_text()
    start, end = text.index("\n[friction]\n"), text.index("# One [[link]] table")
    path = tmp_path / "frictionless.toml"
    path.write_text(text[:start] + text[end:])
    model = load_model(path)
    assert model.arm.friction is None
    assert not model.friction_input("none").any()
    s = Simulator(model=model)
    assert s.spec("ACM/L").friction_info["mode"] == "none"
    with pytest.raises(
        InputError, match=r"friction mode 'full': the model file has no \[friction\]"
    ):
        s.spec("ACM/L", friction="full")
    with pytest.raises(InputError, match="no .friction. table"):
        friction_vector(None, (1.0, 1.0, 1.0), "viscous")


def test_a_v_s_too_stiff_for_the_step_is_refused():
    s = Simulator(settings=SimSettings(friction="full", friction_vs=0.001))
    with pytest.raises(InputError, match=r"too stiff for the step h = 0\.0005 s: RK4") as info:
        s.spec("ACM/L")
    _one_line(info)
    s.spec("ACM/L", step=0.00025)  # a smaller step takes it
    Simulator(settings=SimSettings(friction="viscous", friction_vs=0.001)).spec("ACM/L")
