"""The loads of a real shift, each a small closure over its parameters, used by
the plant's extended model (shiftact.plant) only when switched on (parameter
value 0 switches a load off). Every function is smooth enough (C1 in the
state, or a documented switch) for the adaptive Dormand-Prince integrator;
docs/model.md writes the equations and the sources of the defaults.

Sign convention as in shiftact.plant: a force on the fork or nut is positive
when it resists motion in +x.

Standard library only: this module ships inside the FMU's resources.
"""

import math

from .sensors import MASK, TWO_POW_M53, splitmix64

# Force scale of tanh(F/F_EFF) in the power-flow sign of the screw efficiency:
# 1 N is 0.1 % of a shift load, so the blend is complete wherever it matters.
F_EFF = 1.0
# Width of the current limiter's fade-in, as a fraction of I_max.
CURRENT_LIMIT_BAND = 0.05
# Peak of sin(pi s) + sin(2 pi s)/2 on [0, 1] (at s = 1/3): 3 sqrt(3)/4.
_DETENT_PEAK = 0.75 * math.sqrt(3.0)


def stiction(F_s, v_s, v_eps):
    """Stribeck excess of static over Coulomb friction: F_s exp(-(v/v_s)^2) tanh(v/v_eps).

    With the Coulomb term F_c tanh(v/v_eps) the breakaway force is F_c + F_s,
    falling to F_c above |v| ~ 2 v_s (regularised breakaway, no stick state)."""
    exp, tanh = math.exp, math.tanh

    def force(v):
        r = v / v_s
        return F_s * exp(-r * r) * tanh(v / v_eps)

    return force


def lugre(F_c, F_s, v_s, x_pre, mass):
    """Stick-slip friction, the LuGre model (Canudas de Wit, Olsson, Astrom and
    Lischinsky, IEEE Trans. Automatic Control 40(3), 1995): a bristle deflection z
    with dz/dt = v - sigma0 |v| z / g(v), g(v) = F_c + F_s exp(-(v/v_s)^2), and the
    friction force sigma0 z + sigma1(v) dz/dt. At rest the bristles hold any force up
    to g(0) = F_c + F_s as a spring of stiffness sigma0 (no creep: v -> 0), so the
    breakaway force is Coulomb plus stiction; sliding steadily, z = g(v)/sigma0 and the
    force is g(v), the Stribeck curve. sigma0 = g(0)/x_pre puts the deflection at
    breakaway at the pre-sliding displacement x_pre; sigma1 = sqrt(sigma0 mass) damps
    the bristle-mass oscillation as the paper's example does (sigma0 = 1e5 N/m,
    sigma1 = sqrt(1e5) N s/m on 1 kg), faded out as exp(-(v/v_s)^2) while sliding
    (Olsson et al., European Journal of Control 4(3), 1998) so it adds no viscous
    drag at speed. A smooth ODE with no stick state or event: the adaptive integrator
    keeps its error control and step rejection unchanged, and the law is
    deterministic and bounded. force(z, v) -> (F, dz/dt)."""
    exp = math.exp
    sigma0 = (F_c + F_s) / x_pre
    sigma1 = math.sqrt(sigma0 * mass)

    def force(z, v):
        r = v / v_s
        fade = exp(-r * r)
        dz = v - sigma0 * abs(v) * z / (F_c + F_s * fade)
        return sigma0 * z + sigma1 * fade * dz, dz

    return force


def presync(F_sync, sync_start, sync_end, v_eps):
    """The pre-synchroniser's strut force inside its window (sync_end < d < sync_start
    before a gear, the caller's test): F_sync (1 - cos(2 pi (d - sync_end)/width))/2
    tanh(w)(1 + tanh(w))/2 with w = direction v/v_eps, smooth, -> 1 towards the gear,
    -> 0 away from it, the sign of the velocity (dissipative) everywhere. It resists the
    sleeve (the plant's fork force) and, with the driveline, presses the ring on the cone
    (Naunheimer et al.: the struts' detent force gives the cone torque that turns the ring
    to its blocking position). force(d, direction v) -> F >= 0 towards the gear."""
    tanh, cos = math.tanh, math.cos
    width = sync_start - sync_end
    two_pi = 2.0 * math.pi

    def force(d, v_towards):
        s = tanh(v_towards / v_eps)
        shape = 0.5 * (1.0 - cos(two_pi * (d - sync_end) / width))
        return F_sync * shape * s * 0.5 * (1.0 + s)

    return force


def detents(gears, F_det, w_det):
    """Detent springs centred at each gear: F_det g((x - gear)/w_det) for
    |x - gear| < w_det, with g(s) = (sin(pi s) + sin(2 pi s)/2)/peak, which is
    C1 at the edges (value and slope 0), peaks at F_det for |x - gear| = w_det/3
    and pulls the fork towards the gear (restoring) with the centre stiffness
    2 pi F_det/(peak w_det)."""
    sin, pi = math.sin, math.pi
    scale = F_det / _DETENT_PEAK
    centres = tuple(g for g, _ in gears)

    def force(x):
        F = 0.0
        for g in centres:
            s = (x - g) / w_det
            if -1.0 < s < 1.0:
                F += scale * (sin(pi * s) + 0.5 * sin(2.0 * pi * s))
        return F

    return force


def blockers(gears, block_at, contact):
    """Synchroniser blocker rings: while a gear's synchroniser has not released,
    a stiff one-sided contact at ``block_at`` before the gear (neutral side)
    holds the sleeve back. force(x, v, released) -> (F, pushes), pushes being the
    contact force per gear (>= 0), whose time integral is the sync impulse."""
    geometry = tuple((g, d) for g, d in gears)

    def force(x, v, released):
        F = 0.0
        pushes = []
        # released has one flag per gear (the plant's state), as geometry has
        for (gear, direction), done in zip(geometry, released, strict=False):
            push = 0.0
            if not done:
                pen = block_at - direction * (gear - x)    # past the blocking position
                if pen > 0.0:
                    push = contact(pen, direction * v)
                    F += direction * push
            pushes.append(push)
        return F, pushes

    return force


def screw_factor(eta, eta_back, v_eps):
    """T_load = F h/(2 pi) c(F, v): c = 1/eta when the motor drives the load (F v > 0),
    c = eta_back when the load drives the motor (F v < 0), blended smoothly by
    s = tanh(v/v_eps) tanh(F/F_EFF) as c = 1 + s ((1/eta - 1)(1 + s)/2 + (1 - eta_back)(1 - s)/2),
    which is >= 1 whenever s > 0 and <= 1 whenever s < 0: no power flow direction
    creates energy, even inside the blend."""
    tanh = math.tanh
    up, down = 0.5 * (1.0 / eta - 1.0), 0.5 * (1.0 - eta_back)

    def factor(F, v):
        s = tanh(v / v_eps) * tanh(F / F_EFF)
        return 1.0 + s * (up * (1.0 + s) + down * (1.0 - s))

    return factor


def current_limit(I_max):
    """Average model of the H-bridge's chopping current limit: the voltage across
    the armature inductance, e = u V_bat - R_a i - K_e w, is faded out by a
    smoothstep as |i| goes from (1 - CURRENT_LIMIT_BAND) I_max to I_max whenever
    it would drive |i| further up, so |i| settles at I_max and never exceeds it.
    Driving |i| down is never limited."""
    band = CURRENT_LIMIT_BAND * I_max
    onset = I_max - band

    def limit(i, e):
        if e > 0.0 and i > onset:
            s = (i - onset) / band
        elif e < 0.0 and i < -onset:
            s = (-onset - i) / band
        else:
            return e
        return 0.0 if s >= 1.0 else e * (1.0 - s * s * (3.0 - 2.0 * s))

    return limit


def coupling(backlash, contact):
    """Force of the nut on the fork across the play: zero while |x_nut - x_fork|
    < backlash/2, else the contact law of the stiff fork pads (push only)."""
    half = 0.5 * backlash

    def force(gap, dgap):   # gap = x_nut - x_fork, dgap its rate
        if gap > half:
            return contact(gap - half, dgap)
        if gap < -half:
            return -contact(-half - gap, -dgap)
        return 0.0

    return force


def brush_drop(V_drop, i_drop):
    """Voltage lost across the brush contacts: V_drop tanh(i/i_drop), a near-constant
    drop against the current once |i| exceeds a few i_drop, smooth (and dissipative,
    drop * i >= 0) through zero current."""
    tanh = math.tanh

    def drop(i):
        return V_drop * tanh(i / i_drop)

    return drop


def free_flight(gears, dog_at, sync_start):
    """The gear whose ring has indexed in this shift (flying: the plant sets it at the
    release, clears it once the sleeve has met the teeth or is back in neutral) while
    the sleeve is between the ring and the dog teeth (dog_at < d < sync_start before
    it): there the cone is unloaded and the teeth not yet in, so only the drag turns the
    input shaft and the speed difference may re-open; not on the way out of a gear.
    which(x, flying) -> gear index or None."""
    geometry = tuple((g, d) for g, d in gears)

    def which(x, flying):
        for k, (gear, direction) in enumerate(geometry):
            d = direction * (gear - x)
            if flying[k] and dog_at < d < sync_start:
                return k
        return None

    return which


def cone_factor(mu_cone, R_cone, alpha_cone):
    """Cone torque per newton of axial force: T_cone = mu R F_axial / sin(alpha), the
    friction torque of a cone clutch of mean radius R and half-angle alpha (the axial
    force presses the cone with F_axial / sin(alpha) normal to its surface)."""
    return mu_cone * R_cone / math.sin(alpha_cone)


def dog_teeth(gears, F_dog, dog_at, dog_width, v_eps):
    """Dog-tooth indexing after the ring has released: over the travel from dog_at to
    dog_at - dog_width before a gear the sleeve's chamfers turn the gear's teeth into
    the gaps, resisting the sleeve with the bump F_dog (1 - cos(2 pi s))/2,
    s = (dog_at - d)/dog_width, gated by tanh(w)(1 + tanh(w))/2 with w = direction v/v_eps
    (towards the gear only, dissipative) as the pre-synchronisation window is, and
    scaled by the gear's phase factor (dog_phase_factor: how far the chamfers must turn
    the gear in this shift). Its peak is the shift's second bump.
    force(x, v, factors) -> F."""
    tanh, cos = math.tanh, math.cos
    geometry = tuple((g, d, d * F_dog) for g, d in gears)
    start = dog_at - dog_width
    two_pi = 2.0 * math.pi

    def force(x, v, factors):
        F = 0.0
        for k, (gear, direction, push) in enumerate(geometry):
            d = direction * (gear - x)
            if start < d < dog_at:
                s = tanh(direction * v / v_eps)
                shape = 0.5 * (1.0 - cos(two_pi * (dog_at - d) / dog_width))
                F += push * factors[k] * shape * s * 0.5 * (1.0 + s)
        return F

    return force


# The Walther line's two points (docs/model.md, "The drag in cold oil"): the
# kinematic viscosities oil_nu_hot at 100 degC (SAE J306's grade temperature, on every
# product sheet) and oil_nu_cold at -40 degC (the 75W Brookfield point, the cold end of
# the oil's range, so the range is interpolated, not extrapolated).
OIL_T_HOT, OIL_T_COLD = 100.0, -40.0
KELVIN = 273.15
WALTHER_SHIFT = 0.7      # mm^2/s: ASTM D341's constant, for nu >= 2 mm^2/s
MM2 = 1e6                # mm^2/s per m^2/s


def oil_viscosity(nu_hot, nu_cold):
    """The oil's kinematic viscosity against temperature, ASTM D341's Walther form
    log10(log10(nu + 0.7)) = A - B log10(T) (nu in mm^2/s, T in K) through
    (OIL_T_HOT, nu_hot) and (OIL_T_COLD, nu_cold), both in m^2/s: the standard's
    straight line of a petroleum or synthetic oil from two measured points, which a
    product sheet or a viscosity grade gives. nu(T [degC]) -> m^2/s."""
    log10 = math.log10
    y_hot = log10(log10(nu_hot * MM2 + WALTHER_SHIFT))
    y_cold = log10(log10(nu_cold * MM2 + WALTHER_SHIFT))
    x_hot = log10(OIL_T_HOT + KELVIN)
    x_cold = log10(OIL_T_COLD + KELVIN)
    B = (y_cold - y_hot) / (x_hot - x_cold)
    A = y_hot + B * x_hot

    def nu(T):
        return (10.0 ** (10.0 ** (A - B * log10(T + KELVIN))) - WALTHER_SHIFT) / MM2

    return nu


def oil_drag_factor(nu_hot, nu_cold, T_oil, T_oil_ref, drag_exp):
    """How much the drag grows as the oil cools from T_oil_ref to T_oil:
    (nu(T_oil)/nu(T_oil_ref))^drag_exp, a drag torque that scales with the viscosity
    to a power (Palmgren's no-load bearing torque, M0 ~ (nu n)^(2/3); gear churning,
    ~ nu^0.21 after Changenet and Velex). A ratio of two viscosities raised to the
    power, so T_oil = T_oil_ref gives x/x = 1.0 and 1.0^e = 1.0: exactly 1."""
    nu = oil_viscosity(nu_hot, nu_cold)
    return (nu(T_oil) / nu(T_oil_ref)) ** drag_exp


# splitmix64's increment: its n-th output for seed s is the mix of s + (n + 1) GAMMA.
_GAMMA = 0x9E3779B97F4A7C15


def dog_phase_factor(dog_seed, n):
    """The phase factor of the n-th ring release (n = 0, 1, ...) of a run seeded with
    dog_seed: u = the n-th splitmix64 output of that seed's stream over 2^64 (53 bits)
    is where the sleeve's tooth meets the gear's tooth pitch, 0 and 1 the middle of a
    gap; the chamfers then turn the gear by min(u, 1 - u) of a pitch, so the factor
    2 min(u, 1 - u) runs from 0 (straight into a gap: no second bump) to 1 (tip on tip:
    the full F_dog). Lovas et al. (2006) trace the measured random dispersion of the
    second bump to this undetermined angular position. Stateless: a restored state
    needs only the count n."""
    _, z = splitmix64((int(dog_seed) + int(n) * _GAMMA) & MASK)
    u = (z >> 11) * TWO_POW_M53
    return 2.0 * (u if u < 1.0 - u else 1.0 - u)
