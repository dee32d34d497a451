"""The synchroniser's drag in cold oil (docs/model.md, "The drag in cold oil"):
the Walther (ASTM D341) line of shiftact.loads against its two points and against its
constants root-solved again in 40 digits, the drag factor exactly 1 at the reference
temperature, the cone's impulse balance with the cold drag, a closed-loop downshift
that takes measurably longer in the cold, and the coldest end of the range, where the
drag exceeds what the cone can give and the run still ends, finite and flagged."""

import math

import mpmath
import numpy as np
import pytest

from cosim.analysis.runs import run_scenario
from cosim.setup.actuator import Actuator
from shiftact import loads
from shiftact.plant import INTERFACE, SYNC_LOADS, _drag_torques, check_geometry
from test_real_loads import OFF, _cone, _synchronise

START = INTERFACE.parameters({})
NU_HOT, NU_COLD = START["oil_nu_hot"], START["oil_nu_cold"]
# (nu at 100 degC, nu at -40 degC) [m^2/s]: the default 75W-90 line, a thinner one and a
# thick one (an ISO VG 320 class oil)
LINES = [(NU_HOT, NU_COLD), (1.0e-5, 2e-2), (2.4e-5, 0.9)]
TEMPERATURES = np.linspace(-40.0, 150.0, 20)


def walther_reference(nu_hot, nu_cold, T):
    """nu(T [degC]) [m^2/s] of ASTM D341's line log10(log10(nu + 0.7)) = A - B log10(T [K])
    (nu in mm^2/s) through (100 degC, nu_hot) and (-40 degC, nu_cold), its A and B found by
    mpmath.findroot on the two point equations in 40 digits."""
    with mpmath.workdps(40):
        mpf, log10 = mpmath.mpf, mpmath.log10
        kelvin = mpf("273.15")
        points = [(mpf(100) + kelvin, mpf(nu_hot) * 10 ** 6),
                  (mpf(-40) + kelvin, mpf(nu_cold) * 10 ** 6)]

        def equations(A, B):
            return [log10(log10(nu + mpf("0.7"))) - (A - B * log10(t)) for t, nu in points]

        A, B = mpmath.findroot(equations, (mpf(9), mpf(3)))
        nu = mpf(10) ** (mpf(10) ** (A - B * log10(mpf(T) + kelvin))) - mpf("0.7")
        return float(nu / 10 ** 6)


@pytest.mark.parametrize("nu_hot, nu_cold", LINES)
def test_the_walther_line_passes_through_its_two_points(nu_hot, nu_cold):
    nu = loads.oil_viscosity(nu_hot, nu_cold)
    assert nu(loads.OIL_T_HOT) == pytest.approx(nu_hot, rel=1e-12, abs=0.0)
    assert nu(loads.OIL_T_COLD) == pytest.approx(nu_cold, rel=1e-12, abs=0.0)


@pytest.mark.parametrize("nu_hot, nu_cold", LINES)
def test_the_walther_line_matches_a_40_digit_root_solve(nu_hot, nu_cold):
    nu = loads.oil_viscosity(nu_hot, nu_cold)
    for T in TEMPERATURES:
        assert nu(T) == pytest.approx(walther_reference(nu_hot, nu_cold, T), rel=1e-12, abs=0.0)


def test_the_default_line_is_a_75w_90_between_its_points():
    """SAE J306's 75W-90 at 100 degC and its 75W Brookfield limit at -40 degC (150 Pa s
    over 900 kg/m^3): the line thins the oil monotonically, 23 mm^2/s at the 80 degC the
    drag is given at, about 105 mm^2/s at 40 degC (a 75W-90 sheet's range)."""
    assert NU_HOT == 13.5e-6 and NU_COLD == 150.0 / 900.0
    nu = loads.oil_viscosity(NU_HOT, NU_COLD)
    values = [nu(T) for T in TEMPERATURES]
    assert all(a > b for a, b in zip(values, values[1:], strict=False))
    assert 22e-6 < nu(80.0) < 24e-6 and 95e-6 < nu(40.0) < 115e-6


def test_the_drag_factor_is_exactly_one_at_the_reference_temperature():
    """x/x == 1.0 and 1.0 ** e == 1.0: T_oil = T_oil_ref leaves T_drag the same double,
    whatever the line, the temperature and the exponent."""
    rng = np.random.default_rng(32)
    for _ in range(500):
        T = float(rng.uniform(-40.0, 150.0))
        nu_hot = float(rng.uniform(2e-6, 1e-4))
        nu_cold = nu_hot * float(np.exp(rng.uniform(0.0, 12.0)))
        e = float(rng.uniform(0.0, 1.0))
        assert loads.oil_drag_factor(nu_hot, nu_cold, T, T, e) == 1.0
        T_drag = float(rng.uniform(0.1, 10.0))
        p = dict(START, T_drag=T_drag, T_oil=T, T_oil_ref=T, oil_nu_hot=nu_hot,
                 oil_nu_cold=nu_cold, drag_exp=e, upshift_gear=2.0)
        assert _drag_torques(p) == (T_drag, -T_drag)


@pytest.mark.parametrize("e", [0.21, 2.0 / 3.0, 1.0])
def test_the_drag_factor_is_the_viscosity_ratio_to_the_exponent(e):
    ref = walther_reference(NU_HOT, NU_COLD, 80.0)
    factors = [loads.oil_drag_factor(NU_HOT, NU_COLD, T, 80.0, e) for T in TEMPERATURES]
    for T, f in zip(TEMPERATURES, factors, strict=True):
        assert f == pytest.approx((walther_reference(NU_HOT, NU_COLD, T) / ref) ** e,
                                  rel=1e-12)
    assert all(a > b for a, b in zip(factors, factors[1:], strict=False))


def test_oil_that_thins_in_the_cold_is_refused():
    p = dict(START, **SYNC_LOADS, oil_nu_hot=1e-3, oil_nu_cold=1e-4)
    assert ("parameter oil_nu_hot = 0.001 must be smaller than oil_nu_cold = 0.0001 (oil "
            "thickens in the cold)") in check_geometry(p)
    assert check_geometry(dict(START, oil_nu_hot=1e-3, oil_nu_cold=1e-4)) == []   # no J_in


def _drag_at(T_oil, e=START["drag_exp"]):
    """T_drag at T_oil from the 40-digit line (not the plant's factor)."""
    ratio = walther_reference(NU_HOT, NU_COLD, T_oil) / walther_reference(NU_HOT, NU_COLD,
                                                                          80.0)
    return SYNC_LOADS["T_drag"] * ratio ** e


def test_cold_drag_costs_cone_impulse_and_time():
    """A downshift into gear 2 at full duty (no struts: the blocker's impulse alone):
    J_in (dw0 - dw_tol) = cone impulse - T t_c with T the drag at T_oil from the
    independent line, so the factor is applied where the drag acts (t_c counts whole
    steps of h, the first contact and the release fall inside one: within two steps of
    the drag's impulse); the cone stays loaded longer the colder the oil, at full duty
    (a cone torque near 100 N m against 6.5 N m of drag at -40 degC) by 5 %."""
    loaded = {}
    for T_oil in (80.0, 0.0, -40.0):
        plant, t_c, _ = _synchronise({**OFF, **SYNC_LOADS, "upshift_gear": 0.0,
                                      "F_sync": 0.0, "T_oil": T_oil})
        p = plant.params
        dw_end = plant.outputs()["dw_sync"]
        assert p["J_in"] * (p["dw0"] - dw_end) == pytest.approx(
            _cone(p) * plant.y[4] - _drag_at(T_oil) * t_c, abs=2e-5 * _drag_at(T_oil))
        loaded[T_oil] = t_c
    assert loaded[80.0] < loaded[0.0] < loaded[-40.0]
    assert loaded[-40.0] > 1.04 * loaded[80.0]


def _bench(T_oil, **plant):
    """The bench's first two shifts (up into gear 2, down into gear 1) with the default
    FTAC, the catalogue motor and the real loads, native FMUs, at oil temperature T_oil:
    (summary, trace)."""
    result, frame, summary, _ = run_scenario(
        "bench", stop_time=12.0, overrides={"plant": dict(plant, T_oil=T_oil)},
        flavour="native", actuator=Actuator(loads="real", plant="catalogue"))
    assert result.status == "ok", result.status
    assert len(frame) == 12001
    return summary, frame


def test_a_cold_downshift_takes_measurably_longer():
    """At -20 degC the drag is 3.6 T_drag: the downshift's cone fights it, so it settles
    at least 20 % later than at 80 degC; the upshift, where the drag slows the input
    shaft towards synchronism, settles sooner."""
    warm, _ = _bench(80.0)
    cold, _ = _bench(-20.0)
    (up_warm, down_warm), (up_cold, down_cold) = (
        [s["settling_time"] for s in run["steps"]] for run in (warm, cold))
    assert down_cold > 1.2 * down_warm
    assert up_cold < up_warm
    assert cold["steps"][1]["sync_work"] > warm["steps"][1]["sync_work"]


def test_the_coldest_end_stalls_the_downshift_and_ends_finite():
    """-40 degC with the range's largest exponent (1, viscous shear): a drag of about
    7000 T_drag, far beyond the cone's torque. The run still ends after its 12000 steps
    with every output finite: the upshift clashes (the drag carries the speed difference
    through synchronism before the teeth), the downshift stalls at the blocker (the ring
    never indexes: unsettled, and dw_sync runs above dw0, the stall's mark)."""
    summary, frame = _bench(-40.0, drag_exp=1.0)
    plant_columns = [c for c in frame.columns if c.startswith("plant.")]
    assert np.isfinite(frame[plant_columns].to_numpy()).all()
    assert math.isnan(summary["steps"][1]["settling_time"])
    t, dw = frame["time"].to_numpy(), frame["plant.dw_sync"].to_numpy()
    assert dw[t > 10.5].min() > SYNC_LOADS["dw0"]
    assert frame["plant.clashes"].to_numpy()[t < 10.0][-1] >= 1.0
    x = frame["plant.x_fork"].to_numpy()[t > 10.5]
    assert (x > 0.0164 + 0.002).all()   # held before gear 1, at its blocker
