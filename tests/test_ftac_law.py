"""The control law: the analytic d(alpha1)/dt and d(alpha2)/dt against sympy,
the C1 sig-power, and the adaptation safeguards."""

import math
import random

import pytest
import sympy as sp

from _tiers import first_fast
from shiftact.ftac import DEFAULT_GAINS, PAPER_GAINS, FTACLaw, SigPower, virtual_controls

X1, X2, XD, XD1, XD2 = sp.symbols("x1 x2 xd xd1 xd2", real=True)


def sym_phi(z, z_value, phi):
    """sympy phi on the branch that holds at the numeric value z_value."""
    if abs(z_value) < phi.delta:
        return z * (phi.c1 + phi.c3 * z ** 2)
    s = 1 if z_value > 0 else -1
    return s * (s * z) ** sp.Float(phi.p, 30)


def check_point(g, phi, x1, x2, x3, xd, xd1, xd2):
    z1v, z2v, a1v, _, da1v, da2v = virtual_controls(g, phi, x1, x2, x3, xd, xd1, xd2)
    subs = {X1: x1, X2: x2, XD: xd, XD1: xd1, XD2: xd2}
    z1 = X1 - XD
    alpha1 = -g["k1"] * sym_phi(z1, z1v, phi) - g["s1"] * z1 + XD1
    # d(alpha1)/dt by the chain rule with dx1 = x2, dxd = xd1, dxd1 = xd2
    dalpha1 = sp.diff(alpha1, X1) * X2 + sp.diff(alpha1, XD) * XD1 + sp.diff(alpha1, XD1) * XD2
    z2 = X2 - alpha1
    alpha2 = (-g["k2"] * sym_phi(z2, z2v, phi) - g["s2"] * z2 - z1 + dalpha1)
    dalpha2 = (sp.diff(alpha2, X1) * X2 + sp.diff(alpha2, X2) * x3 + sp.diff(alpha2, XD) * XD1
               + sp.diff(alpha2, XD1) * XD2)  # d(alpha2)/d(xd2) * xd''' with xd''' = 0
    assert float(alpha1.subs(subs)) == pytest.approx(a1v, rel=1e-9, abs=1e-12)
    assert float(dalpha1.subs(subs)) == pytest.approx(da1v, rel=1e-9, abs=1e-9)
    assert float(dalpha2.subs(subs)) == pytest.approx(da2v, rel=1e-8, abs=1e-6)


def random_points(n, rng, near_zero):
    for _ in range(n):
        xd = rng.uniform(0.01, 0.05)
        scale = 5e-5 if near_zero else 0.02
        x1 = xd + rng.uniform(-scale, scale)
        yield (x1, rng.uniform(-0.3, 0.3) * (1e-3 if near_zero else 1), rng.uniform(-20, 20),
               xd, rng.uniform(-0.01, 0.01), rng.uniform(-0.1, 0.1))


@pytest.mark.parametrize("gains", first_fast([DEFAULT_GAINS, PAPER_GAINS,
                                               dict(DEFAULT_GAINS, beta=0.85)]),
                         ids=["default", "paper", "beta0.85"])
@pytest.mark.parametrize("near_zero", [False, True], ids=["large-error", "near-zero-error"])
def test_derivatives_match_sympy(gains, near_zero):
    phi = SigPower(2 * gains["beta"] - 1, 1e-4)
    rng = random.Random(11)
    for point in random_points(15, rng, near_zero):
        check_point(gains, phi, *point)


def test_near_zero_points_hit_the_polynomial_branch():
    """The near-zero sample really exercises |z| < delta for z1 (guards the test above)."""
    phi = SigPower(0.8, 1e-4)
    rng = random.Random(11)
    z1s = [p[0] - p[3] for p in random_points(15, rng, True)]
    assert all(abs(z) < phi.delta for z in z1s)


def test_sig_power_is_c1_and_odd():
    for p in (0.7, 0.8, 0.9):
        phi = SigPower(p, 1e-4)
        d = phi.delta
        for side in (1, -1):
            z = side * d
            assert phi.value(z * (1 - 1e-12)) == pytest.approx(phi.value(z * (1 + 1e-12)), rel=1e-9)
            assert phi.slope(z * (1 - 1e-12)) == pytest.approx(phi.slope(z * (1 + 1e-12)), rel=1e-9)
        assert phi.value(-3e-3) == -phi.value(3e-3)
        assert phi.value(2e-2) == pytest.approx(2e-2 ** p)
        assert math.isfinite(phi.slope(0.0)) and phi.slope(0.0) > 0


def test_beta_one_is_linear():
    phi = SigPower(1.0, 1e-4)
    for z in (-0.3, -1e-5, 0.0, 2e-5, 0.7):
        assert phi.value(z) == pytest.approx(z, abs=1e-18)
        assert phi.slope(z) == pytest.approx(1.0)
        assert phi.curvature(z) == 0.0


def test_saturated_step_does_not_adapt():
    law = FTACLaw({"k4": 0.0, "k5": 0.0, "k6": 0.0, "k7": 0.0,
                   "s4": 0.0, "s5": 0.0, "s6": 0.0, "s7": 0.0})
    u = law.compute(0.0466, 0.0, 0.0, 0.0164, 0.0, 0.0)   # a 30 mm step saturates
    assert abs(u) == law.params["u_max"]
    law.adapt(1e-3)
    assert law.theta == [0.0, 0.0, 0.0, 0.0]
    law.compute(0.0164, 0.0, 0.0, 0.01641, 0.001, 0.1)    # small error: unsaturated
    law.adapt(1e-3)
    assert any(t != 0.0 for t in law.theta)


def test_kappa_hat_stays_within_its_projection():
    law = FTACLaw({"gamma3": 1e6, "k6": 0.0, "s6": 0.0})
    lo = law.kappa_0 * law.params["kappa_min_ratio"]
    hi = law.kappa_0 * law.params["kappa_max_ratio"]
    rng = random.Random(3)
    for _ in range(200):
        law.compute(0.03, 0.0, 0.0, 0.03 + rng.uniform(-1e-4, 1e-4), rng.uniform(-0.01, 0.01),
                    rng.uniform(-5, 5))
        law.adapt(1e-3)
        k = law.estimates()["kappa_hat"]
        assert lo - 1e-18 <= k <= hi + 1e-18
        assert law.estimates()["D_hat"] >= 0.0


def test_leakage_never_crosses_the_prior():
    law = FTACLaw({"k4": 1e6, "s4": 1e6})
    law.theta[0] = 0.3
    law._grad = None
    law.adapt(1e-3)
    assert law.theta[0] == 0.0
