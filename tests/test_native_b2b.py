"""Back-to-back: every native core (fmu_sources/native/<core>.c) gives the outputs
of its Python twin (shiftact) bit for bit, at every step.

Compared as float64 bit patterns (-0.0 is not 0.0), never with a tolerance:
- the bench, square and slope scenarios in closed loop (plant + controller, for
  each of ftac, adaptive, pid and the paper's gains), over their whole length,
  with the data flow of the Gauss-Seidel master; the ReferenceSource over the
  same scenarios; overflowing inputs (the same inf and NaN bits);
- 20 seeded random input/parameter sequences per FMU, single FMU: random duties
  beyond saturation, disturbances, parameter sets across their ranges, step
  sizes that are not a round 1 ms, leakage on and off; each set asserts that
  it reached end-stop contact, synchroniser windows, errors inside the C1
  patch of sig(z)^p, saturated and free duty;
- the real actuator (docs/model.md): 20 plant sequences with random subsets of
  the real loads and sensors, asserting that stiction, detents, both sides of
  the backlash, blocking and release, back-driving, the current limit and the
  plausibility limits were reached; 20 StateEstimator sequences (Kalman filter
  with and without the current, Levant differentiator); the closed loops with
  REAL_LOADS, REAL_SENSORS and the estimator between plant and controller;
- the synchroniser with a driveline (J_in > 0): 20 sequences through cone slip, ring
  indexing, re-arming and the dog teeth, and the bench closed loop with SYNC_LOADS;
- the messages: the cross-parameter checks, the exceptions a Python core can
  raise on in-range parameters, and Python's float repr they are written with;
- the FMUs themselves: the master over the native pair (build/fmus/native) and
  over the Python pair (build/fmus), random sequences through both flavours,
  the errors both log;
- the traps of the compiled code: libm's pow where Python writes ``**`` (also
  for ``** 2``), no fused multiply-add whatever the host's compiler flags.

The Python cores are driven as their slaves drive them (tests/_native_cores.py);
test_trace_identity shows that the Python FMUs step exactly these cores.
"""

import ctypes
import math
import struct
import subprocess

import numpy as np
import pytest

import _native_cores as nc
from _tiers import first_fast
from cosim.engine.master import steps_for
from cosim.engine.recording import Recorder
from cosim.setup import scenario as scenario_mod
from cosim.setup.experiment import prepare
from cosim.setup.parameters import merge
from cosim.setup.registry import CONTROLLER_INPUTS, registry
from shiftact import adaptive, estimator, ftac, pid, plant, reference, sensors

pytestmark = pytest.mark.native   # the C FMUs or their cores

SEEDS = range(20)
RANDOM_STEPS = 300
# Every model the registry discovers, so a new one is in the suite with no edit here:
# the closed loops, the random sequences and the FMU comparisons below iterate these.
FMUS = tuple(registry().models)
CONTROLLERS = registry().controllers()
BASES = [m.base for m in CONTROLLERS]          # each controller's base preset, by rank
HOLDING = [m.base for m in CONTROLLERS if m.holds]
LAW_FMUS = {"FiniteTimeAdaptiveController": ftac, "AdaptiveController": adaptive}


@pytest.fixture(scope="module")
def cores(tmp_path_factory):
    out = tmp_path_factory.mktemp("native_cores")
    return {name: nc.build(name, out) for name in FMUS}


def bits(rows):
    return np.ascontiguousarray(rows, dtype="<f8").view(np.uint64)


def assert_bit_identical(py_rows, c_rows, names, label):
    a, b = bits(py_rows), bits(c_rows)
    assert a.shape == b.shape, f"{label}: {a.shape} rows vs {b.shape}"
    diff = np.argwhere(a != b)
    if len(diff):
        k, j = diff[0]
        x, y = np.asarray(py_rows)[k, j], np.asarray(c_rows)[k, j]
        pytest.fail(f"{label}: {len(diff)} values differ, first at row {k}, {names[j]}: "
                    f"Python {x!r} ({x.hex()}) vs C {y!r} ({y.hex()})")


def run(twin, inputs, hs, t0=0.0, probe=None):
    """Output rows (initial + one per completed step) and the error that stopped it.
    Stops, as the glue does, at a failed step or one with a non-finite output.
    ``probe(twin)`` after each completed step (to count the branches reached)."""
    rows, t = [twin.outputs().copy()], t0
    for x, h in zip(inputs, hs, strict=True):
        twin.set_inputs(x)
        try:
            twin.step(t, h)
        except nc.CoreError as exc:
            return np.array(rows), str(exc)
        if probe:
            probe(twin)
        rows.append(twin.outputs().copy())
        if not np.isfinite(rows[-1]).all():
            return np.array(rows), "non-finite"
        t = t + h
    return np.array(rows), None


def back_to_back(cores, name, params, inputs, hs, t0=0.0, label="", probe=None):
    """Python and native traces of one FMU, asserted bit-identical, and their error:
    (Python rows, error text or None); (None, text) when neither could be built.
    ``probe`` sees the Python twin after each step."""
    try:
        py = nc.PyTwin(name, params, t0)
    except nc.CoreError as exc:
        with pytest.raises(nc.CoreError) as c_exc:
            cores[name].instance(params, t0)
        assert str(c_exc.value) == str(exc)
        return None, str(exc)
    py_rows, py_err = run(py, inputs, hs, t0, probe)
    c_rows, c_err = run(cores[name].instance(params, t0), inputs, hs, t0)
    assert_bit_identical(py_rows, c_rows, py.names, f"{name} {label}")
    assert c_err == py_err, f"{name} {label}: C stopped with {c_err!r}, Python with {py_err!r}"
    return py_rows, py_err


# ---- closed loops --------------------------------------------------------------
PLANT_OUT = plant.INTERFACE.names("output")
X_MEAS, I_MEAS = PLANT_OUT.index("x_meas"), PLANT_OUT.index("i_meas")


def controller_inputs(fmu):
    """(the controller's input vector from {shared input: value} and the plant's
    outputs, the index of its duty output): the shared inputs by name, any other
    input from the plant's output of that name, as cosim.setup.system wires it."""
    model = registry().model(fmu)
    names, extra = model.interface.names("input"), [PLANT_OUT.index(n) for n in
                                                    model.extra_inputs]
    order = [CONTROLLER_INPUTS.index(n) if n in CONTROLLER_INPUTS
             else len(CONTROLLER_INPUTS) + model.extra_inputs.index(n) for n in names]

    def vector(shared, plant_outputs):
        both = list(shared) + [plant_outputs[j] for j in extra]
        return [both[j] for j in order]
    return vector, model.interface.names("output").index("u")


def closed_loop(scenario_name, controller, twin_factory, plant_params=None, sensing=None,
                stop_time=None, controller_params=None):
    """Rows of (controller outputs, plant outputs[, estimator outputs]) of the
    Gauss-Seidel loop: the controller samples the sources and the plant at t_k (or,
    with ``sensing`` = StateEstimator parameters, the estimator that has just read
    the plant's x_meas, i_meas and the duty held over the last step), the plant
    holds its duty over the step."""
    scen = scenario_mod.load(scenario_name)
    fmu, preset = registry().preset(controller).entry()
    params = merge({"controller": dict(preset, **(controller_params or {}))}, scen.parameters,
                   {"plant": plant_params or {}})
    ctrl = twin_factory(fmu, params.get("controller", {}))
    ctrl_inputs, duty = controller_inputs(fmu)
    plnt = twin_factory("ShiftActuatorPlant", params.get("plant", {}))
    est = None if sensing is None else twin_factory("StateEstimator", sensing)
    h = scen.step

    def row():
        return np.concatenate([ctrl.outputs(), plnt.outputs()]
                              + ([] if est is None else [est.outputs()]))

    rows = [row()]
    for k in range(steps_for(0.0, scen.stop_time if stop_time is None else stop_time, h)):
        t = k * h
        xr, xr1, xr2 = scen.reference(t)
        x, v, a = plnt.outputs()[:3]   # plant outputs x, v, a come first
        if est is not None:
            o = plnt.outputs()
            est.set_inputs([o[X_MEAS], o[I_MEAS], ctrl.outputs()[duty]])
            est.step(t, h)
            x, v, a = est.outputs()[:3]   # x_hat, v_hat, a_hat
        ctrl.set_inputs(ctrl_inputs([xr, xr1, xr2, x, v, a], plnt.outputs()))
        ctrl.step(t, h)
        plnt.set_inputs([ctrl.outputs()[duty], scen.disturbance(t)])   # u comes first
        plnt.step(t, h)
        rows.append(row())
    return np.array(rows)


def loop_names(controller, sensing=False):
    fmu = registry().preset(controller).fmu
    return ([f"controller.{n}" for n in nc.native_header.interfaces()[fmu][1].names("output")]
            + [f"plant.{n}" for n in PLANT_OUT]
            + ([f"estimator.{n}" for n in estimator.INTERFACE.names("output")] if sensing
               else []))


def test_output_layout_used_by_the_closed_loop():
    assert plant.INTERFACE.names("output")[:3] == ["x", "v", "a"]
    assert plant.INTERFACE.names("input") == ["u", "F_dist"]
    assert len(CONTROLLERS) >= 4 and "CascadeController" in FMUS   # all of them, and the new
    for model in CONTROLLERS:
        itf = nc.native_header.interfaces()[model.fmu][1]
        vector, duty = controller_inputs(model.fmu)
        assert itf.names("output")[duty] == "u"
        shared = [f"shared {n}" for n in CONTROLLER_INPUTS]
        sensed = [f"plant {n}" for n in PLANT_OUT]
        assert vector(shared, sensed) == [f"shared {n}" if n in CONTROLLER_INPUTS
                                          else f"plant {n}" for n in itf.names("input")]
    assert estimator.INTERFACE.names("input") == ["x_meas", "i_meas", "u"]
    assert estimator.INTERFACE.names("output")[:3] == ["x_hat", "v_hat", "a_hat"]


# the paper's gains chatter at 1 ms (docs/deviations.md): a bang-bang loop that would
# amplify any last-bit difference, with the leakage k4..k7 = 1000 active
@pytest.mark.parametrize("controller", first_fast(BASES + list(registry().preset_sets("-paper"))))
@pytest.mark.parametrize("scenario_name", first_fast(["bench", "square", "slope"]))
def test_closed_loop_bit_identical(cores, scenario_name, controller):
    py = closed_loop(scenario_name, controller, nc.PyTwin)
    c = closed_loop(scenario_name, controller,
                    lambda fmu, params: cores[fmu].instance(params))
    names = loop_names(controller)
    x = py[:, names.index("plant.x")]
    assert x.max() - x.min() > 0.004          # the fork moved: not a trace at rest
    assert_bit_identical(py, c, names, f"{scenario_name}/{controller}")


@pytest.mark.parametrize("scenario_name", first_fast(["bench", "square", "slope"]))
def test_reference_source_over_the_scenarios(cores, scenario_name):
    scen = scenario_mod.load(scenario_name)
    params = reference.to_parameters(scen.reference, scen.disturbance)
    n = steps_for(0.0, scen.stop_time, scen.step)
    rows, err = back_to_back(cores, "ReferenceSource", params, [[]] * n, [scen.step] * n,
                             label=scenario_name)
    assert err is None and len(rows) == n + 1
    assert len(set(rows[:, 0])) == 2 or scenario_name == "slope"


# ---- random sequences ----------------------------------------------------------
def _scale(rng, x, spread):
    return float(x * math.exp(rng.uniform(-spread, spread)))


def _steps(rng, n=RANDOM_STEPS):
    """Step sizes: a round one, or jittered in the last bits (libcosim's ns clock)."""
    h = float(rng.choice([1e-3, 1e-3, 5e-4, 2e-3, 1e-4]))
    if rng.random() < 0.5:
        return [h] * n
    return [h * (1.0 + 1e-12 * float(j)) for j in rng.integers(-50, 50, n)]


def _piecewise(rng, n, draw, longest=40):
    out = []
    while len(out) < n:
        out += [draw()] * int(rng.integers(1, longest))
    return out[:n]


def random_plant(rng):
    d = plant.INTERFACE.defaults()
    p = {k: _scale(rng, d[k], 0.7) for k in ("R_a", "L_a", "K_e", "K_t", "J_equ", "h", "V_bat",
                                              "F_c", "c_v", "v_eps", "k_stop", "c_stop")}
    for k in ("B_equ", "J_s", "m", "F_sync"):   # may be 0
        p[k] = 0.0 if rng.random() < 0.15 else _scale(rng, d[k], 0.7)
    p["eta"] = float(rng.uniform(0.5, 1.0))
    g1 = float(rng.uniform(0.01, 0.02))
    g2 = g1 + float(rng.uniform(0.02, 0.04))
    start = float(rng.uniform(0.003, 0.008))
    p.update(x_gear1=g1, x_gear2=g2, sync_start=start, sync_end=float(rng.uniform(0, 0.8 * start)),
             x_min=g1 - float(rng.uniform(0, 0.004)), x_max=g2 + float(rng.uniform(0, 0.004)),
             max_substep=float(10 ** rng.uniform(-4, -2.5)))
    p["x0"] = float(rng.uniform(p["x_min"] - 3e-4, p["x_max"] + 3e-4))   # may start in contact
    n = RANDOM_STEPS
    u = _piecewise(rng, n, lambda: float(rng.uniform(-1.5, 1.5)))
    F = _piecewise(rng, n, lambda: 0.0 if rng.random() < 0.3 else float(rng.uniform(-400, 400)))
    if rng.random() < 0.5:   # a motor off its reference temperature, of another magnet batch
        p.update(T_amb=float(rng.uniform(-40.0, 125.0)), K_factor=_scale(rng, 1.0, 0.2),
                 alpha_K=float(rng.uniform(-0.003, 0.0)), alpha_R=float(rng.uniform(0.003, 0.004)))
    return p, list(zip(u, F, strict=True)), _steps(rng)


def plant_branches(p, rows):
    """Counts of the rows in end-stop contact and in a synchroniser window."""
    x = rows[:, 0]
    stop = int(np.sum((x < p["x_min"]) | (x > p["x_max"])))
    sync = 0
    if p["F_sync"] > 0:
        for g, direc in ((p["x_gear1"], -1.0), (p["x_gear2"], 1.0)):
            dist = direc * (g - x)
            sync += int(np.sum((p["sync_end"] < dist) & (dist < p["sync_start"])))
    return {"stop contact": stop, "synchroniser": sync}


def random_law(rng, module):
    """Parameters and inputs of a backstepping law; the inputs put z1, z2, z3 inside
    the C1 patch of sig(z)^p now and then, and drive the duty into saturation."""
    names = set(module.INTERFACE.names("parameter"))
    d = module.INTERFACE.defaults()
    p = {}
    for j in (1, 2, 3):
        p[f"k{j}"], p[f"s{j}"] = _scale(rng, d[f"k{j}"], 1.0), _scale(rng, d[f"s{j}"], 1.0)
    for j in (4, 5, 6, 7):
        p[f"k{j}"] = 0.0 if rng.random() < 0.5 else float(10 ** rng.uniform(0, 3))
        p[f"s{j}"] = float(rng.uniform(0, 2))
    for j in (1, 2, 3, 4):
        p[f"gamma{j}"] = 0.0 if rng.random() < 0.1 else float(rng.uniform(0, 2))
    p.update(epsilon=float(10 ** rng.uniform(-1, 1)),
             u_max=1.0 if rng.random() < 0.3 else float(rng.uniform(0.2, 1.0)),
             theta_max=float(rng.uniform(0.1, 0.95)), kappa_min_ratio=float(rng.uniform(0.1, 0.9)),
             kappa_max_ratio=float(rng.uniform(1.0, 5.0)), D_max=float(10 ** rng.uniform(1, 4)))
    if "beta" in names:
        p["beta"] = 1.0 if rng.random() < 0.15 else float(rng.uniform(0.55, 1.0))
        p["delta"] = float(10 ** rng.uniform(-6, -2))
    for k in ("R_a", "L_a", "K_e", "K_t", "J_equ", "B_equ", "h", "V_bat", "J_s", "m"):
        p[k] = _scale(rng, d[k], 0.3)
    law = ftac.FTACLaw(dict(ftac.INTERFACE.parameters(), **p, **getattr(module, "FIXED", {})))
    delta = law.phi.delta
    n = RANDOM_STEPS
    xd = _piecewise(rng, n, lambda: float(rng.uniform(0.0, 0.05)))
    inputs = []
    for k in range(n):
        xd1 = 0.0 if rng.random() < 0.5 else float(rng.uniform(-0.05, 0.05))
        xd2 = 0.0 if rng.random() < 0.7 else float(rng.uniform(-1, 1))
        def near():
            return float(rng.uniform(-0.9, 0.9)) * delta * float(rng.choice([1.0, 1e-3]))
        e = rng.random()
        x1 = xd[k] + (0.0 if e < 0.1 else near() if e < 0.4 else float(rng.uniform(-0.02, 0.02)))
        x2 = float(rng.uniform(-0.2, 0.2))
        if rng.random() < 0.3:   # z2 (and then z3) near 0: aim at the virtual controls
            _, _, alpha1, _, _, _ = ftac.virtual_controls(law.params, law.phi, x1, 0.0, 0.0,
                                                          xd[k], xd1, xd2)
            x2 = alpha1 + near()
        x3 = float(rng.uniform(-30, 30))
        if rng.random() < 0.3:
            _, _, _, alpha2, _, _ = ftac.virtual_controls(law.params, law.phi, x1, x2, 0.0,
                                                          xd[k], xd1, xd2)
            x3 = alpha2 + near()
        inputs.append((xd[k], xd1, xd2, x1, x2, x3))
    return p, inputs, _steps(rng), delta


def law_branches(p, rows, delta):
    u, z = rows[:, 0], rows[:, 1:4]
    u_max = p["u_max"]
    return {f"|z{j + 1}| < delta": int(np.sum(np.abs(z[:, j]) < delta)) for j in range(3)} | {
        "saturated": int(np.sum(np.abs(u[1:]) == u_max)),
        "free": int(np.sum(np.abs(u[1:]) < u_max))}


def random_pid(rng):
    """Parameters and inputs of the PID: the error wanders in and out of the
    proportional band u_max/Kp, Ti down to 1 ms winds the integral past the
    limit so that the duty saturates on either side while the error pulls it back."""
    d = pid.INTERFACE.defaults()
    p = {k: _scale(rng, d[k], 1.0) for k in ("Kp", "N")}
    p["Ti"] = float(10 ** rng.uniform(-3, 0))
    p["Td"] = 0.0 if rng.random() < 0.2 else _scale(rng, d["Td"], 1.5)
    p["u_max"] = 1.0 if rng.random() < 0.3 else float(rng.uniform(0.2, 1.0))
    n = RANDOM_STEPS
    band = p["u_max"] / p["Kp"]
    xd = _piecewise(rng, n, lambda: float(rng.uniform(0.0, 0.05)))
    off = _piecewise(rng, n, lambda: float(rng.choice([-1.0, 1.0]) * band
                                           * 10 ** rng.uniform(-2, 0.5)))
    x = np.asarray(xd) + np.asarray(off) + np.cumsum(rng.normal(0, 0.02 * band, n))
    inputs = [(xd[k], 0.0, 0.0, float(x[k]), float(rng.normal()), float(rng.normal()))
              for k in range(n)]
    return p, inputs, _steps(rng)


def pid_branches(p, rows, inputs):
    """Counts of the rows of each branch of the PID law: duty saturated high and
    low, integral held (outside the band, or pushing into the limit), integrating
    while saturated (pulled back), and the derivative filter fed a moving x."""
    u, z1, ui = rows[1:, 0], rows[1:, 1], rows[1:, 2]
    integrating = ui != rows[:-1, 2]
    x = np.array([row[3] for row in inputs[:len(u)]])
    moving = np.concatenate([[False], np.diff(x) != 0])
    return {"u = u_max": int(np.sum(u == p["u_max"])), "u = -u_max": int(np.sum(u == -p["u_max"])),
            "held outside the band": int(np.sum(~integrating & (np.abs(p["Kp"] * z1)
                                                                >= p["u_max"]))),
            "held at the limit": int(np.sum(~integrating & (np.abs(u) == p["u_max"])
                                            & (np.abs(p["Kp"] * z1) < p["u_max"]))),
            "integrating at the limit": int(np.sum(integrating & (np.abs(u) == p["u_max"]))),
            "derivative filter": int(np.sum(moving & (p["Td"] > 0) & (np.abs(u) < p["u_max"])))}


def random_controller(rng, fmu):
    """Parameters and inputs of any controller, from its registry entry alone:
    its tunable gains drawn over their search ranges (MODEL["tunable"]), u_max
    below 1 now and then; the reference jumps between positions, the position
    wanders around it from far outside a millimetre to within a micrometre
    (the duty saturates on both sides and is free), the shared derivative inputs
    and the plant signals a controller may read besides (i_meas, ...) move."""
    model = registry().model(fmu)
    p = {}
    for name, (lo, hi, scale) in model.tunable.items():
        p[name] = float(10 ** rng.uniform(math.log10(lo), math.log10(hi)) if scale == "log"
                        else rng.uniform(lo, hi))
    if "u_max" in model.interface.by_name and rng.random() < 0.7:
        p["u_max"] = float(rng.uniform(0.2, 1.0))
    n = RANDOM_STEPS
    xd = _piecewise(rng, n, lambda: float(rng.uniform(0.0, 0.05)))
    off = _piecewise(rng, n, lambda: float(rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-6, -2)))
    x = np.asarray(xd) + np.asarray(off) + np.cumsum(rng.normal(0, 1e-5, n))
    vector, _ = controller_inputs(fmu)
    inputs = []
    for k in range(n):
        shared = [xd[k], 0.0 if rng.random() < 0.5 else float(rng.uniform(-0.3, 0.3)),
                  0.0 if rng.random() < 0.7 else float(rng.uniform(-10, 10)), float(x[k]),
                  float(rng.normal(0, 0.1)), float(rng.normal(0, 10))]
        inputs.append(vector(shared, rng.normal(0, 20, len(PLANT_OUT)).tolist()))
    return p, inputs, _steps(rng)


def controller_branches(fmu, p, rows):
    """Counts of the rows with the duty saturated high, low, and free."""
    itf = registry().model(fmu).interface
    u = rows[1:, itf.names("output").index("u")]
    u_max = p.get("u_max", itf.by_name["u_max"].start) if "u_max" in itf.by_name else 1.0
    return {"u = u_max": int(np.sum(u == u_max)), "u = -u_max": int(np.sum(u == -u_max)),
            "free": int(np.sum(np.abs(u) < u_max))}


def random_reference(rng):
    hs = _steps(rng)
    def on_grid(lo, hi):
        return hs[0] * int(rng.integers(round(lo / hs[0]), round(hi / hs[0])))
    span = RANDOM_STEPS * hs[0]
    p = {"shape": float(rng.choice([1.0, 2.0])), "low": float(rng.uniform(0, 0.02)),
         "high": float(rng.uniform(0.02, 0.05)), "period": float(rng.uniform(0.1, 1.0) * span),
         "first_edge": on_grid(-0.2 * span, 0.5 * span), "start": float(rng.uniform(0, 0.05)),
         "end": float(rng.uniform(0, 0.05)), "t_start": on_grid(-0.1 * span, 0.4 * span)}
    p["t_end"] = p["t_start"] + (on_grid(0.1 * span, 0.6 * span) if rng.random() < 0.5
                                 else float(rng.uniform(0.01, 0.6) * span))
    if rng.random() < 0.7:
        p.update(F_step=float(rng.uniform(-300, 300)), t_F=on_grid(-0.1 * span, 0.8 * span))
    t0 = 0.0 if rng.random() < 0.5 else on_grid(-0.1 * span, 0.1 * span)
    return p, [[]] * RANDOM_STEPS, hs, t0


def _accumulate(total, counts):
    for k, x in counts.items():
        total[k] = total.get(k, 0) + x


def test_random_plant_sequences(cores):
    reached, steps = {}, 0
    for seed in SEEDS:
        p, inputs, hs = random_plant(np.random.default_rng(seed))
        rows, err = back_to_back(cores, "ShiftActuatorPlant", p, inputs, hs, label=f"seed {seed}")
        assert err is None, f"seed {seed}: {err}"
        _accumulate(reached, plant_branches(p, rows))
        _accumulate(reached, {"duty beyond +-1": sum(abs(u) > 1.0 for u, _ in inputs)})
        steps += len(rows) - 1
    assert steps == len(SEEDS) * RANDOM_STEPS
    assert min(reached.values()) > 50, reached


@pytest.mark.parametrize("name", sorted(LAW_FMUS))
def test_random_law_sequences(cores, name):
    reached = {}
    for seed in SEEDS:
        p, inputs, hs, delta = random_law(np.random.default_rng(seed), LAW_FMUS[name])
        rows, err = back_to_back(cores, name, p, inputs, hs, label=f"seed {seed}")
        assert err is None, f"seed {seed}: {err}"
        _accumulate(reached, law_branches(p, rows, delta))
    assert min(reached.values()) > 50, reached


def test_random_pid_sequences(cores):
    reached = {}
    for seed in SEEDS:
        p, inputs, hs = random_pid(np.random.default_rng(seed))
        rows, err = back_to_back(cores, "PIDController", p, inputs, hs, label=f"seed {seed}")
        assert err is None, f"seed {seed}: {err}"
        _accumulate(reached, pid_branches(p, rows, inputs))
    assert min(reached.values()) > 50, reached


@pytest.mark.parametrize("fmu", [m.fmu for m in CONTROLLERS])
def test_random_controller_sequences(cores, fmu):
    """Every controller the registry knows, its sequences drawn from its entry:
    the same bits in both twins, the duty saturated on both sides and free."""
    reached = {}
    for seed in SEEDS:
        p, inputs, hs = random_controller(np.random.default_rng(seed), fmu)
        rows, err = back_to_back(cores, fmu, p, inputs, hs, label=f"seed {seed}")
        assert err is None, f"seed {seed}: {err}"
        _accumulate(reached, controller_branches(fmu, p, rows))
    assert min(reached.values()) > 50, reached


def test_random_reference_sequences(cores):
    shapes, switches = set(), 0
    for seed in SEEDS:
        p, inputs, hs, t0 = random_reference(np.random.default_rng(seed))
        rows, err = back_to_back(cores, "ReferenceSource", p, inputs, hs, t0, f"seed {seed}")
        assert err is None, f"seed {seed}: {err}"
        shapes.add(p["shape"])
        switches += int(np.sum(np.diff(rows[:, 0]) != 0) + np.sum(np.diff(rows[:, 3]) != 0))
    assert shapes == {1.0, 2.0} and switches > 50


# ---- the real actuator: loads, sensors, plausibility, estimator ----------------
def random_real_plant(rng, seed):
    """random_plant with a random subset of the real loads (at least one: the
    extended model), random sensors, and on some seeds plausibility limits that the
    run is likely to cross."""
    p, inputs, hs = random_plant(rng)
    on = [k for k in plant.LOAD_SWITCHES if rng.random() < 0.6] or [
        plant.LOAD_SWITCHES[seed % len(plant.LOAD_SWITCHES)]]
    on += [k for k in plant.MOTOR_SWITCHES + plant.SUPPLY_SWITCHES if rng.random() < 0.5]
    if "R_th" in on:   # a small heat capacity: the winding warms within the run
        p.update(R_th=_scale(rng, 1.93, 0.7), C_th=_scale(rng, 0.5, 0.7))
        # on every other such seed the housing as a second node, small enough to warm too
        # (a generator of its own: the other draws stay what they were)
        housing = np.random.default_rng(1000 + seed)
        if housing.random() < 0.5:
            p.update(R_th_ha=_scale(housing, 4.65, 0.7), C_th_h=_scale(housing, 2.0, 0.7))
    if "R_bat" in on:
        p["R_bat"] = _scale(rng, 0.05, 1.0)
    if "T_c" in on:
        p["T_c"] = _scale(rng, 4e-3, 0.7)
    if "V_drop" in on:
        p.update(V_drop=_scale(rng, 0.6, 0.7), i_drop=_scale(rng, 1.0, 0.7))
    if "F_s" in on:
        p.update(F_s=_scale(rng, 15.0, 0.7), v_s=_scale(rng, 5e-3, 0.7))
    if "F_det" in on:
        p.update(F_det=_scale(rng, 40.0, 0.7), w_det=_scale(rng, 1.5e-3, 0.5))
    if "backlash" in on:
        m = _scale(rng, 1.2, 0.3)
        p.update(backlash=_scale(rng, 2e-4, 0.7), m=m, m_fork=m * float(rng.uniform(0.3, 0.9)),
                 k_fork=_scale(rng, 2e6, 0.7), c_fork=_scale(rng, 600.0, 0.7))
    if "J_sync" in on:
        block_at = p["sync_end"] + float(rng.uniform(0.1, 0.9)) * (p["sync_start"] - p["sync_end"])
        p.update(J_sync=float(rng.uniform(0.5, 10.0)), block_at=block_at,
                 k_block=_scale(rng, 1e7, 0.7), c_block=_scale(rng, 1000.0, 0.7))
        # long pushes one way, then the other: shifts through the blockers
        u = _piecewise(rng, len(inputs), lambda: float(rng.choice([-1.0, 1.0])
                                                       * rng.uniform(0.3, 1.2)), 150)
        inputs = [(a, F) for a, (_, F) in zip(u, inputs, strict=True)]
    if "eta_back" in on:
        p["eta_back"] = float(rng.uniform(0.3, 0.95))
    if "I_max" in on:
        p["I_max"] = float(rng.uniform(8.0, 40.0))
    if "x_pre" in on:   # LuGre bristles on the fork (F_c) and, with T_c, on the motor
        p["x_pre"] = _scale(rng, 5e-6, 0.7)
    if rng.random() < 0.4:   # stiff stops
        p.update(k_stop=_scale(rng, 1e9, 0.5), c_stop=_scale(rng, 2e5, 0.5))
    p["stop_ramp"] = _scale(rng, 3e-5, 1.2)
    for k, typical in plant.REAL_SENSORS.items():
        if k != "sensor_delay" and rng.random() < 0.7:
            p[k] = _scale(rng, typical, 1.0)
    p.update(sensor_delay=float(rng.integers(0, 4)), seed=float(rng.integers(0, 2 ** 53)))
    if rng.random() < 0.5:   # the position sensor's options: gain error, latency
        p["sensor_fs_error"] = float(rng.uniform(-0.02, 0.02))
    if rng.random() < 0.5:
        p["sensor_latency"] = _scale(rng, plant.REAL_SENSOR_OPTIONS["sensor_latency"], 1.0)
    if seed % 5 == 3:
        p["x_margin"] = float(rng.uniform(1e-5, 5e-4))
    if seed % 5 == 4:
        p["i_ratio"] = float(rng.uniform(0.15, 0.5))
    return p, inputs, hs


def real_plant_probe(reached):
    """Counts, on the Python twin after each step, of the states where each real load acts."""
    last = {}

    def probe(twin):
        c = twin.core
        p, y = c.params, c.y
        x, v = y[2], c.lead * y[1]
        x_f, v_f = (y[5], y[6]) if c.two_mass else (x, v)
        dy, F = c._xend
        hits = {
            "stiction": p["F_s"] > 0 and abs(v_f) < p["v_s"],
            "sticking": p["x_pre"] > 0 and abs(v_f) < 1e-6,
            "bristle slip": p["x_pre"] > 0 and abs(v_f) > p["v_s"],
            "detent": p["F_det"] > 0 and any(abs(x_f - g) < p["w_det"] for g, _ in c.gears),
            "backlash +": c.two_mass and x - x_f > 0.5 * p["backlash"],
            "backlash -": c.two_mass and x - x_f < -0.5 * p["backlash"],
            "blocking": p["J_sync"] > 0 and any(not r and J > 0 for r, J in
                                                zip(c.released, y[3:5], strict=True)),
            "back-driving": p["eta_back"] > 0 and F * dy[2] < 0 and abs(dy[2]) > p["v_eps"],
            "current limit": p["I_max"] > 0 and abs(y[0]) > 0.95 * p["I_max"],
            "motor friction": p["T_c"] > 0 and abs(v) > p["v_eps"],
            "brush drop": p["V_drop"] > 0 and abs(y[0]) > p["i_drop"],
            "self-heating": p["R_th"] > 0 and y[c.i_T] > p["T_amb"] + 0.1,
            "housing warming": c.housing and y[c.i_T + 1] > p["T_amb"] + 0.01,
            "supply sag": p["R_bat"] > 0 and abs(c.u * y[0]) > 5.0,
            "release": p["J_sync"] > 0 and any(
                r and not was
                for r, was in zip(c.released, last.get(id(c), c.released), strict=True)),
            "re-arm": p["J_sync"] > 0 and any(
                was and not r
                for r, was in zip(c.released, last.get(id(c), c.released), strict=True)),
        }
        last[id(c)] = list(c.released)
        _accumulate(reached, {k: int(bool(h)) for k, h in hits.items()})

    return probe


def test_random_real_plant_sequences(cores):
    reached, failures = {}, []
    for seed in SEEDS:
        p, inputs, hs = random_real_plant(np.random.default_rng(100 + seed), seed)
        rows, err = back_to_back(cores, "ShiftActuatorPlant", p, inputs, hs, label=f"seed {seed}",
                                 probe=real_plant_probe(reached))
        if err is not None:
            assert err.startswith("ImplausibleState: "), f"seed {seed}: {err}"
            failures.append(err)
    # rows in each regime; blocking lasts a few samples, release and re-arm are events
    least = {"blocking": 20, "release": 5, "re-arm": 3}
    assert all(n >= least.get(k, 50) for k, n in reached.items()), reached
    assert any("fork position x =" in e for e in failures), failures
    assert any("armature current i =" in e for e in failures), failures


def test_sensor_latency_history_is_bounded_in_both_twins(cores):
    """10 ms of latency at 5 us steps would need 2000 samples: both twins keep
    sensors.HISTORY_MAX and drop the same oldest ones, so x_meas is the position
    HISTORY_MAX - 1 steps ago, the same double in both."""
    n = 600
    rows, err = back_to_back(cores, "ShiftActuatorPlant", {"sensor_latency": 0.01},
                             [(0.8, 0.0)] * n, [5e-6] * n, label="long latency")
    assert err is None
    x, x_meas = rows[:, PLANT_OUT.index("x_fork")], rows[:, X_MEAS]
    (then,) = np.flatnonzero(x == x_meas[-1])   # the fork moves on: one step matches
    assert len(x) - 1 - then == sensors.HISTORY_MAX - 1


def random_sync_plant(rng, seed):
    """random_real_plant with the synchroniser's driveline on (J_in > 0): random cone,
    inertia, speed difference, drag and dog teeth (or none), long pushes one way then
    the other through the blockers."""
    p, inputs, hs = random_real_plant(rng, seed)
    block_at = p["sync_end"] + float(rng.uniform(0.2, 0.9)) * (p["sync_start"] - p["sync_end"])
    dog_at = float(rng.uniform(0.2, 0.9)) * block_at
    p.update(J_in=_scale(rng, 0.01, 1.0), dw0=_scale(rng, 40.0, 0.7),
             dw_tol=_scale(rng, 0.1, 1.0), mu_cone=_scale(rng, 0.1, 0.3),
             R_cone=_scale(rng, 0.04, 0.3), alpha_cone=float(rng.uniform(0.1, 0.2)),
             T_drag=0.0 if rng.random() < 0.3 else _scale(rng, 1.0, 0.7),
             F_dog=0.0 if rng.random() < 0.3 else _scale(rng, 200.0, 0.7),
             dog_at=dog_at, dog_width=float(rng.uniform(0.2, 1.0)) * dog_at, block_at=block_at,
             k_block=_scale(rng, 1e7, 0.7), c_block=_scale(rng, 1000.0, 0.7),
             x_margin=0.01, i_ratio=3.0, upshift_gear=float(rng.integers(0, 3)),
             dw_clash=_scale(rng, 0.3, 1.5))
    u = _piecewise(rng, len(inputs), lambda: float(rng.choice([-1.0, 1.0])
                                                   * rng.uniform(0.5, 1.2)), 150)
    # the oil's temperature, its own stream so the draws above stay as they were: the
    # Walther line and the drag factor (T_oil = T_oil_ref in a third of the cases)
    oil = np.random.default_rng(seed + 9000)
    T_ref = float(oil.uniform(-40.0, 150.0))
    cold = T_ref if oil.random() < 0.3 else float(oil.uniform(-40.0, 150.0))
    p.update(T_oil_ref=T_ref, T_oil=cold, oil_nu_hot=_scale(oil, 1.35e-5, 0.5),
             oil_nu_cold=_scale(oil, 0.05, 1.0), drag_exp=float(oil.uniform(0.0, 0.5)))
    return p, [(a, 0.0) for a in u], hs


def sync_probe(reached):
    """Counts, on the Python twin after each step, of the synchroniser's phases."""
    last = {}

    def probe(twin):
        c = twin.core
        p, y = c.params, c.y
        dw = y[c.i_S]
        x_f = y[5] if c.two_mass else y[2]
        before = last.get(id(c), (list(c.released), dw, c.clashes))
        hits = {
            "free flight": any(r and p["dog_at"] < d * (g - x_f) < p["sync_start"]
                               for r, (g, d) in zip(c.released, c.gears, strict=True)),
            "clash": c.clashes > before[2],
            "cone slipping": any(not r and J > 0 for r, J in zip(c.released, y[3:5], strict=True))
            and dw > p["dw_tol"],
            "ring indexed": any(r and not was
                                for r, was in zip(c.released, before[0], strict=True)),
            "re-armed at dw0": dw == p["dw0"] and before[1] != p["dw0"],
            "dog teeth": p["F_dog"] > 0 and any(
                p["dog_at"] - p["dog_width"] < d * (g - x_f) < p["dog_at"] for g, d in c.gears),
        }
        last[id(c)] = (list(c.released), dw, c.clashes)
        _accumulate(reached, {k: int(bool(h)) for k, h in hits.items()})

    return probe


def test_random_sync_plant_sequences(cores):
    """The synchroniser with a driveline: dw_sync and W_sync bit for bit with the
    other real loads around it, through every phase of a shift."""
    reached = {}
    for seed in SEEDS:
        p, inputs, hs = random_sync_plant(np.random.default_rng(300 + seed), seed)
        rows, err = back_to_back(cores, "ShiftActuatorPlant", p, inputs, hs, label=f"seed {seed}",
                                 probe=sync_probe(reached))
        assert err is None or err.startswith("ImplausibleState: "), f"seed {seed}: {err}"
    least = {"cone slipping": 50, "ring indexed": 5, "re-armed at dw0": 5, "dog teeth": 20,
             "free flight": 20, "clash": 1}
    assert all(reached.get(k, 0) >= n for k, n in least.items()), reached


def test_every_extended_state_at_once(cores):
    """The backlash's fork states, both thermal nodes, the driveline and both LuGre
    bristles in one state vector (the most the plant has: NS_MAX in plant.c), so
    each state's index is the same in both twins whichever others are on."""
    for seed in SEEDS[:3]:
        rng = np.random.default_rng(700 + seed)
        p, inputs, hs = random_sync_plant(rng, seed)
        m = _scale(rng, 1.2, 0.3)
        p.update(R_th=_scale(rng, 1.93, 0.7), C_th=_scale(rng, 0.5, 0.7),
                 R_th_ha=_scale(rng, 4.65, 0.7), C_th_h=_scale(rng, 2.0, 0.7),
                 x_pre=_scale(rng, 5e-6, 0.7), T_c=_scale(rng, 4e-3, 0.7), F_c=10.0,
                 backlash=_scale(rng, 2e-4, 0.7), m=m, m_fork=0.5 * m,
                 k_fork=_scale(rng, 2e6, 0.7), c_fork=_scale(rng, 600.0, 0.7))
        sizes = []
        rows, err = back_to_back(cores, "ShiftActuatorPlant", p, inputs, hs,
                                 label=f"seed {seed}", probe=lambda twin, out=sizes: out.append(
                                     len(twin.core.y)))
        assert err is None or err.startswith("ImplausibleState: "), f"seed {seed}: {err}"
        assert sizes and max(sizes) == 13, sizes   # 5 + 2 + 2 + 2 + 2


@pytest.mark.slow   # the synchroniser's fast case: test_random_sync_plant_sequences
def test_sync_closed_loop_bit_identical(cores):
    """SYNC_LOADS on the real actuator, position sensing, FTAC: the bench's shifts."""
    params = dict(REAL_PLANT, **plant.SYNC_LOADS)
    est = sensing("bench", estimator.KALMAN)
    py = closed_loop("bench", "ftac", nc.PyTwin, params, est, REAL_STOP)
    c = closed_loop("bench", "ftac", lambda fmu, params: cores[fmu].instance(params), params,
                    est, REAL_STOP)
    names = loop_names("ftac", sensing=True)
    dw = py[:, names.index("plant.dw_sync")]
    assert dw.max() == plant.SYNC_LOADS["dw0"] and dw.min() <= plant.SYNC_LOADS["dw_tol"] + 1e-9
    assert py[-1, names.index("plant.W_sync")] > 10.0
    assert_bit_identical(py, c, names, "synchroniser bench")


def test_plausibility_and_sensor_messages(cores):
    """The step errors of the real plant: plausibility limits, math.floor's of a
    quantiser fed with a non-finite value, the current limit's division by a band
    that underflowed to 0. A resolution so fine that v/r overflows (5e-324, in the
    declared range) is no error: both twins read the value itself (issue 19)."""
    cases = [({"i_ratio": 0.2}, "ImplausibleState: armature current i = "),
             ({"x_margin": 1e-4, "x_max": 0.017}, "ImplausibleState: fork position x = "),
             ({"sensor_resolution": 1e-6, "F_s": 1.0}, "ValueError: cannot convert float NaN"),
             ({"I_max": 1e-323}, "ZeroDivisionError: float division by zero")]   # band = 0
    for params in ({"sensor_resolution": 5e-324}, {"current_resolution": 5e-324}):
        _, err = back_to_back(cores, "ShiftActuatorPlant", params, [(1.0, 0.0)] * 300,
                              [1e-3] * 300, label=str(params))
        assert err is None, (params, err)
    for params, text in cases:
        F = 1e308 if "F_s" in params else 0.0
        _, err = back_to_back(cores, "ShiftActuatorPlant", params, [(1.0, F)] * 300, [1e-3] * 300,
                              label=str(params))
        assert err is not None and err.startswith(text), (params, err)


def random_estimator(rng):
    """Parameters across the ranges, both designs, position (and current) samples
    from a quantised random walk, duties beyond +-1, a few jittered step sizes
    (the Kalman design of each is cached in Python, recomputed in C)."""
    d = estimator.INTERFACE.defaults()
    p = {"method": float(rng.integers(0, 2)), "use_current": float(rng.integers(0, 2)),
         "x0": float(rng.uniform(0.01, 0.05)), "L_jerk": _scale(rng, d["L_jerk"], 1.5),
         "sigma_x": _scale(rng, d["sigma_x"], 1.5), "sigma_i": _scale(rng, d["sigma_i"], 1.5),
         "q_voltage": 0.0 if rng.random() < 0.2 else _scale(rng, d["q_voltage"], 2.0),
         "q_load": _scale(rng, d["q_load"], 2.0), "eta": float(rng.uniform(0.5, 1.0))}
    for k in ("R_a", "L_a", "K_e", "K_t", "J_equ", "h", "V_bat"):
        p[k] = _scale(rng, d[k], 0.3)
    for k in ("B_equ", "J_s", "m"):
        p[k] = 0.0 if rng.random() < 0.15 else _scale(rng, d[k], 0.3)
    n = RANDOM_STEPS
    x = 0.02 + np.cumsum(_piecewise(rng, n, lambda: float(rng.normal(0.0, 3e-4)), 20))
    if rng.random() < 0.5:
        x = np.floor(x / 1e-5 + 0.5) * 1e-5
    i = np.array(_piecewise(rng, n, lambda: float(rng.uniform(-30, 30)))) + rng.normal(0, 0.05, n)
    u = _piecewise(rng, n, lambda: float(rng.uniform(-1.5, 1.5)))
    h = float(rng.choice([1e-3, 1e-3, 5e-4, 2e-3]))
    hs = [h] * n if rng.random() < 0.5 else [h * (1.0 + 1e-12 * float(j))
                                            for j in rng.integers(-1, 2, n)]
    return p, [(float(a), float(b), c) for a, b, c in zip(x, i, u, strict=True)], hs


def test_random_estimator_sequences(cores):
    designs = set()
    saturated = 0
    for seed in SEEDS:
        p, inputs, hs = random_estimator(np.random.default_rng(200 + seed))
        rows, err = back_to_back(cores, "StateEstimator", p, inputs, hs, label=f"seed {seed}")
        assert err is None, f"seed {seed}: {err}"
        designs.add((p["method"], p["use_current"] if p["method"] == 0.0 else None,
                     len(set(hs)) > 1))
        if p["method"] == 0.0:
            saturated += sum(abs(u) > 1.0 for _, _, u in inputs)
    assert {(0.0, 0.0), (0.0, 1.0), (1.0, None)} <= {d[:2] for d in designs}, designs
    assert (0.0, 1.0, True) in designs or (0.0, 0.0, True) in designs, designs
    assert saturated > 50


@pytest.mark.parametrize("params, steps, text", [
    ({"eta": 5e-324}, 0, "ZeroDivisionError: float division by zero"),      # eta J_t = 0
    ({"L_a": 1e-300, "h": 1e-30}, 0, "ZeroDivisionError: float division by zero"),  # lead L_a
    ({"sigma_x": 1e200}, 0, "OverflowError: (34, 'Numerical result out of range')"),
    ({"h": 1e300}, 0, "OverflowError: (34, 'Numerical result out of range')"),  # lead ** 2
    ({"sigma_x": 1e-170}, 2, "ZeroDivisionError: singular matrix"),          # R = 0
    ({"V_bat": 1e308, "L_a": 1e-10}, 2, "ArithmeticError: the matrix exponential needs a "
                                        "finite matrix"),
])
def test_estimator_errors(cores, params, steps, text):
    """Build errors, and the design's errors at the first predicting step."""
    _, err = back_to_back(cores, "StateEstimator", params, [(0.02, 0.0, 0.5)] * steps,
                          [1e-3] * steps, label=str(params))
    assert err == text


def test_estimator_check_messages(cores):
    for method in (0.0, 1.0, 0.5, -0.0, math.nan, 2.0):
        for use_current in (1.0, 0.0, 3.0):
            q = {"method": method, "use_current": use_current}
            expected = estimator.check_parameters(_full(estimator.INTERFACE, q))
            assert cores["StateEstimator"].check(q) == (len(expected), expected)


def test_real_plant_check_messages(cores):
    rng = np.random.default_rng(9)
    special = [math.nan, math.inf, -0.0, 0.0, 0.5, 1.0, 2.0 ** 53, 3.0]
    for _ in range(200):
        def pick():
            return float(rng.choice(special)) if rng.random() < 0.3 else float(
                rng.uniform(-0.01, 0.06))
        p = {k: pick() for k in ("x0", "x_min", "x_max", "sync_start", "sync_end", "block_at",
                                 "sensor_delay", "seed", "m", "m_fork", "backlash", "J_sync",
                                 "J_in", "dw0", "dw_tol", "dog_at", "oil_nu_hot",
                                 "oil_nu_cold")}
        expected = plant.check_geometry(_full(plant.INTERFACE, p))
        assert cores["ShiftActuatorPlant"].check(p) == (len(expected), expected)


REAL_PLANT = dict(plant.REAL_LOADS, **plant.REAL_SENSORS, seed=1.0)
REAL_STOP = 6.5   # s: the bench's shift and the hold after it, the square's edge and
#                   disturbance, the slope's ramp; the real plant costs ~ 0.2 s CPU a second


def sensing(scenario_name, method):
    """StateEstimator parameters for a scenario: its start position, the chosen design."""
    x0 = scenario_mod.load(scenario_name).parameters.get("plant", {}).get("x0")
    return {"method": method} | ({} if x0 is None else {"x0": x0})


# the fast case of this loop: test_deenergised_hold_closed_loop_bit_identical[ftac], the same
# plant, sensors, estimator and law on the bench, energised but for part of a hold
@pytest.mark.slow
@pytest.mark.parametrize("method", [estimator.KALMAN, estimator.LEVANT])
@pytest.mark.parametrize("scenario_name", ["bench", "square", "slope"])
def test_real_closed_loop_bit_identical(cores, scenario_name, method):
    """REAL_LOADS and REAL_SENSORS, position sensing through the estimator, FTAC."""
    est = sensing(scenario_name, method)
    py = closed_loop(scenario_name, "ftac", nc.PyTwin, REAL_PLANT, est, REAL_STOP)
    c = closed_loop(scenario_name, "ftac", lambda fmu, params: cores[fmu].instance(params),
                    REAL_PLANT, est, REAL_STOP)
    names = loop_names("ftac", sensing=True)
    x = py[:, names.index("plant.x_fork")]
    assert x.max() - x.min() > 0.004
    assert np.any(py[:, names.index("plant.x_meas")] != x)   # the sensor is not exact
    assert_bit_identical(py, c, names, f"real {scenario_name}/method {method}")


def early_bench(tmp_path):
    """The bench's gears and step with its shifts 3 s apart: one up-shift at 0.5 s,
    the next (down) at 3.5 s (the bench waits 5 s in gear first)."""
    path = tmp_path / "early_bench.toml"
    path.write_text((scenario_mod.SCENARIO_DIR / "bench.toml").read_text().replace(
        "period = 10.0", "period = 6.0").replace("first_edge = 5.0", "first_edge = 0.5"))
    scen = scenario_mod.load(path)
    for edge in (0.5, 3.5):
        assert scen.reference(edge - 0.01)[0] != scen.reference(edge + 0.01)[0]
    return path


# the longest b2b case; the fast one of the real closed loops:
# test_deenergised_hold_closed_loop_bit_identical[ftac]
@pytest.mark.slow
def test_catalogue_closed_loop_bit_identical(cores, tmp_path):
    """The catalogue plant (CATALOGUE, CATALOGUE_LOADS) under the real loads and sensors:
    a shift and the 1.5 s of hold after it (its stiff motor costs the Python twin about
    10 s of CPU a simulated second)."""
    params = dict(REAL_PLANT, **plant.CATALOGUE, **plant.CATALOGUE_LOADS)
    scen = early_bench(tmp_path)
    est = sensing(scen, estimator.KALMAN)
    py = closed_loop(scen, "ftac", nc.PyTwin, params, est, 2.0)
    c = closed_loop(scen, "ftac", lambda fmu, params: cores[fmu].instance(params), params,
                    est, 2.0)
    names = loop_names("ftac", sensing=True)
    x = py[:, names.index("plant.x_fork")]
    assert x.max() - x.min() > 0.004
    assert_bit_identical(py, c, names, "catalogue bench")


HOLD_OFF = {"hold_off": 1.0, "hold_band": 2e-4, "hold_settle": 0.02}


@pytest.mark.parametrize("controller", first_fast(HOLDING))
def test_deenergised_hold_closed_loop_bit_identical(cores, controller, tmp_path):
    """De-energised holding (shiftact.hold, native/hold_gate.h) on the real
    actuator with position sensing: a bench shift, the bridge off once the
    gear is in, the next shift energising it again."""
    scen = early_bench(tmp_path)
    est = sensing(scen, estimator.KALMAN)
    run = [closed_loop(scen, controller, twin, REAL_PLANT, est, 3.8, HOLD_OFF)
           for twin in (nc.PyTwin, lambda fmu, params: cores[fmu].instance(params))]
    names = loop_names(controller, sensing=True)
    u = run[0][:, names.index("controller.u")]
    x = run[0][:, names.index("plant.x_fork")]
    assert x.max() - x.min() > 0.004 and np.any(run[0][:, names.index("plant.x_meas")] != x)
    t = np.arange(len(u)) * 1e-3
    off = (t > 0.5) & (t < 3.5) & (u == 0.0)
    assert 1.0 < off.sum() * 1e-3 < 2.9             # de-energised for part of the hold
    assert np.all(u[(t > 3.0) & (t < 3.5)] == 0.0)  # until the next shift ...
    assert np.any(u[(t > 3.5) & (t < 3.8)] != 0.0)  # ... energises it again
    assert_bit_identical(run[0], run[1], names, f"hold_off/{controller}")


# ---- messages ------------------------------------------------------------------
@pytest.mark.parametrize("name, inputs", [
    ("ShiftActuatorPlant", (0.5, 1e308)),                      # F_fork overflows: NaN state
    ("FiniteTimeAdaptiveController", (0.02, 0, 0, 1e308, 1e308, 1e308)),
    ("AdaptiveController", (0.02, 0, 0, -1e308, 1e308, -1e308)),
    ("PIDController", (1e308, 0, 0, -1e308, 0, 0)),
])
def test_overflow_to_non_finite_outputs(cores, name, inputs):
    """Finite inputs that overflow: the same inf and NaN bits at the same step."""
    rows, err = back_to_back(cores, name, {}, [inputs] * 3, [1e-3] * 3, label="overflow")
    assert err == "non-finite" and not np.isfinite(rows[-1]).all()


def test_plant_step_budget_message(cores):
    """A stiff plant (tiny inductance) exhausts MAX_STEPS: same exception text."""
    p = {"L_a": 1e-12}
    _, err = back_to_back(cores, "ShiftActuatorPlant", p, [(1.0, 0.0)], [1e-3], label="stiff")
    assert err.startswith("StepBudgetExceeded: the plant needed more than 20000 internal steps")


@pytest.mark.parametrize("name, params", [
    ("FiniteTimeAdaptiveController", {"delta": 1e-200}),          # delta ** (p - 3) overflows
    ("FiniteTimeAdaptiveController", {"delta": 5e-324, "beta": 0.5001}),   # delta ** (p - 1)
    ("FiniteTimeAdaptiveController", {"J_equ": 1e-200, "J_s": 0.0, "m": 0.0, "L_a": 1e-200}),
    ("AdaptiveController", {"h": 5e-324}),                         # b_0 = 0: kappa_0 = 1 / 0
    ("ShiftActuatorPlant", {"h": 1e300}),                          # lead ** 2 overflows
])
def test_build_errors(cores, name, params):
    _, err = back_to_back(cores, name, params, [], [], label=str(params))
    assert err.split(":")[0] in ("OverflowError", "ZeroDivisionError")


def test_step_errors(cores):
    _, err = back_to_back(cores, "PIDController", {"Td": 0.0, "N": 5e-324},
                          [(0.02, 0, 0, 0.01, 0, 0)], [1e-3], label="Td = 0, N h = 0")
    assert err == "ZeroDivisionError: float division by zero"
    # math.fmod(inf, period), in a step and when building at t0
    _, err = back_to_back(cores, "ReferenceSource", {"first_edge": -1.7e308}, [[]], [1.7e308],
                          label="fmod(inf) in a step")
    assert err == "ValueError: math domain error"
    _, err = back_to_back(cores, "ReferenceSource", {"first_edge": -1e308}, [], [], t0=1e308,
                          label="fmod(inf) at t0")
    assert err == "ValueError: math domain error"


def _full(itf, p):
    return dict(itf.parameters(), **p)


def test_check_messages(cores):
    rng = np.random.default_rng(7)
    special = [math.nan, math.inf, -0.0, 0.0, 1e-5, 1e16, 0.1 + 0.2]
    for _ in range(200):
        def pick():
            return float(rng.choice(special)) if rng.random() < 0.2 else float(
                rng.uniform(-0.05, 0.05))
        p = {k: pick() for k in ("sync_start", "sync_end", "x_min", "x_max", "x_gear1", "x_gear2")}
        expected = plant.check_geometry(_full(plant.INTERFACE, p))
        assert cores["ShiftActuatorPlant"].check(p) == (len(expected), expected)
        q = {"shape": float(rng.choice([1.0, 2.0, 2.0, 0.0, 3.0, 1.5, math.nan, -0.0])),
             "t_start": pick(), "t_end": pick()}
        expected = reference.check_parameters(_full(reference.INTERFACE, q))
        assert cores["ReferenceSource"].check(q) == (len(expected), expected)
    for model in CONTROLLERS:
        assert cores[model.fmu].check({}) == (0, [])


@pytest.fixture(scope="module")
def pyfloat(tmp_path_factory):
    lib = nc.build_pyfloat(tmp_path_factory.mktemp("pyfloat"))
    lib.shim_repr.argtypes = [ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t]
    lib.shim_repr.restype = ctypes.c_size_t
    lib.shim_pow.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.POINTER(ctypes.c_int)]
    lib.shim_pow.restype = ctypes.c_double
    return lib


def test_py_repr_is_pythons_repr(pyfloat):
    rng = np.random.default_rng(3)
    doubles = [struct.unpack("<d", struct.pack("<Q", int(b)))[0]
               for b in rng.integers(0, 2 ** 63, 20000, dtype=np.uint64)]
    doubles += [2.0 ** e for e in range(-1074, 1024)] + [-(2.0 ** e) for e in range(-30, 30)]
    doubles += [float(k) * 10.0 ** e for k in (1, 3, 9, 123456789) for e in range(-12, 24)]
    doubles += [0.1 + 0.2, 1e16, 1e15 + 0.5, 9999999999999998.0, 5e-324, 1.7976931348623157e308,
                0.0001, 0.00011, 1e-05, 123.0, -0.0, 0.0, math.inf, -math.inf, math.nan]
    buf = ctypes.create_string_buffer(64)
    bad = []
    for x in doubles:
        n = pyfloat.shim_repr(x, buf, 64)
        if buf.value.decode() != repr(x) or n != len(repr(x)):
            bad.append((repr(x), buf.value.decode()))
    assert not bad, bad[:10]


def test_py_pow_is_pythons_pow(pyfloat):
    """libm pow for every exponent (also 2.0, which compilers turn into x * x), and
    Python's OverflowError."""
    rng = np.random.default_rng(5)
    flag = ctypes.c_int(0)
    for x in list(rng.uniform(0, 3, 2000)) + list(10 ** rng.uniform(-300, 300, 2000)):
        for y in (2.0, -0.2, 5.0, float(rng.uniform(-3, 1))):
            flag.value = 0
            r = pyfloat.shim_pow(float(x), y, ctypes.byref(flag))
            try:
                expected = float(x) ** y
            except OverflowError:
                assert flag.value == 1 and math.isinf(r)
                continue
            assert flag.value == 0 and struct.pack("<d", r) == struct.pack("<d", expected), (x, y)


# ---- the FMUs themselves: native (build/fmus/native) against Python (build/fmus) ----
FMU_STOP = 7.0     # s: the bench's first shift, the square's edges and disturbance, the ramp
FMU_SEEDS = range(3)
FMU_STEPS = 150


@pytest.fixture(scope="module")
def both_flavours(fmu_paths):
    from cosim.setup import native_fmus
    return {"python": fmu_paths, "native": native_fmus.ensure()}


def master_trace(paths, scenario_name, controller, stop_time=FMU_STOP, **options):
    exp = prepare(scenario_name, controller, fmu_paths=paths, stop_time=stop_time, **options)
    sim = exp.simulation()
    try:
        rec = Recorder(sim.columns, None, keep=True)
        res = sim.run(stop_time, exp.step, [rec])
    finally:
        sim.close()
    assert res.status == "ok", res.reason
    return rec.frame()


@pytest.mark.parametrize("controller", first_fast(BASES))
@pytest.mark.parametrize("scenario_name", first_fast(["bench", "square", "slope"]))
def test_fmus_closed_loop_bit_identical(both_flavours, scenario_name, controller):
    """The master over the native pair gives the trace of the Python pair, every column."""
    py = master_trace(both_flavours["python"], scenario_name, controller)
    c = master_trace(both_flavours["native"], scenario_name, controller)
    assert list(c.columns) == list(py.columns)
    assert len(py) == round(FMU_STOP / 1e-3) + 1
    assert_bit_identical(py.to_numpy(), c.to_numpy(), list(py.columns),
                         f"FMUs {scenario_name}/{controller}")


RANDOM = {"ShiftActuatorPlant": lambda rng: random_plant(rng) + (0.0,),
          "FiniteTimeAdaptiveController": lambda rng: random_law(rng, ftac)[:3] + (0.0,),
          "AdaptiveController": lambda rng: random_law(rng, adaptive)[:3] + (0.0,),
          "PIDController": lambda rng: random_pid(rng) + (0.0,),
          "ReferenceSource": random_reference,
          "StateEstimator": lambda rng: random_estimator(rng) + (0.0,)}
# any other controller: the sequences drawn from its registry entry
RANDOM.update({m.fmu: lambda rng, fmu=m.fmu: random_controller(rng, fmu)[:3] + (0.0,)
               for m in CONTROLLERS if m.fmu not in RANDOM})


def fmus_back_to_back(both_flavours, name, p, inputs, hs, t0, label):
    traces = {}
    for flavour, paths in both_flavours.items():
        twin = nc.FmuTwin(paths[name], p, t0)
        try:
            traces[flavour] = run(twin, inputs, hs, t0)
        finally:
            twin.close()
    (py_rows, py_err), (c_rows, c_err) = traces["python"], traces["native"]
    assert py_err is None and c_err is None, (py_err, c_err)
    names = nc.native_header.interfaces()[name][1].names("output")
    assert_bit_identical(py_rows, c_rows, names, f"FMU {name} {label}")


@pytest.mark.parametrize("name", FMUS)
def test_fmus_random_sequences(both_flavours, name):
    for seed in FMU_SEEDS:
        p, inputs, hs, t0 = RANDOM[name](np.random.default_rng(seed))
        fmus_back_to_back(both_flavours, name, p, inputs[:FMU_STEPS], hs[:FMU_STEPS], t0,
                          f"seed {seed}")


def test_fmus_real_plant_random_sequences(both_flavours):
    for seed in FMU_SEEDS:
        p, inputs, hs = random_real_plant(np.random.default_rng(100 + seed), seed)
        p.pop("i_ratio", None), p.pop("x_margin", None)   # no plausibility failure here
        fmus_back_to_back(both_flavours, "ShiftActuatorPlant", p, inputs[:FMU_STEPS],
                          hs[:FMU_STEPS], 0.0, f"real seed {seed}")


POSITION_SENSING = """
connections = [
    ["reference.x_ref", "controller.x_ref"],
    ["reference.x_ref_dot", "controller.x_ref_dot"],
    ["reference.x_ref_ddot", "controller.x_ref_ddot"],
    ["plant.x_meas", "estimator.x_meas"],
    ["plant.i_meas", "estimator.i_meas"],
    ["controller.u", "estimator.u"],
    ["estimator.x_hat", "controller.x"],
    ["estimator.v_hat", "controller.v"],
    ["estimator.a_hat", "controller.a"],
    ["controller.u", "plant.u"],
    ["disturbance.F", "plant.F_dist"],
]
[components.estimator]
fmu = "StateEstimator"
[components.controller]
fmu = "{controller}"
[components.plant]
fmu = "ShiftActuatorPlant"
"""


@pytest.mark.slow
def test_fmus_real_position_sensing_loop(both_flavours, tmp_path):
    """The master over plant, StateEstimator (Kalman) and FTAC, REAL_LOADS and
    REAL_SENSORS, in either flavour: every column of the trace, bit for bit."""
    system = tmp_path / "position.toml"
    system.write_text(POSITION_SENSING)
    py, c = (master_trace(both_flavours[f], "bench", "ftac", REAL_STOP, system_file=system,
                          overrides={"plant": REAL_PLANT}) for f in ("python", "native"))
    assert list(c.columns) == list(py.columns) and "estimator.x_hat" in py.columns
    x = py["plant.x_fork"].to_numpy()
    assert x.max() - x.min() > 0.03 and len(py) == round(REAL_STOP / 1e-3) + 1
    assert_bit_identical(py.to_numpy(), c.to_numpy(), list(py.columns), "FMUs real/position")


def test_fmus_lead_squared_is_libms_pow(both_flavours):
    """As test_lead_squared_is_libms_pow, for the zig-built binaries."""
    for h in _leads_where_pow_is_not_a_product():
        p = {"h": h, "J_equ": 1e-300, "J_s": 0.0, "m": 1.0}
        fmus_back_to_back(both_flavours, "ShiftActuatorPlant", p, [(0.5, 0.0)] * 3, [1e-3] * 3,
                          0.0, f"h {h}")
        for name in LAW_FMUS:
            fmus_back_to_back(both_flavours, name, p, [(0.02, 0, 0, 0.01, 0, 0)] * 3,
                              [1e-3] * 3, 0.0, f"h {h}")


@pytest.mark.parametrize("name, params, steps", [
    ("ShiftActuatorPlant", {"L_a": 1e-12}, 1),
    ("ShiftActuatorPlant", {"x_min": 0.05, "sync_end": 0.01, "x_gear2": 0.0}, 0),
    ("FiniteTimeAdaptiveController", {"J_equ": 5e-324, "J_s": 0.0, "m": 0.0}, 0),   # J_t L_a = 0
    ("ReferenceSource", {"shape": 2.0, "t_end": 0.5}, 0),
])
def test_fmus_log_the_same_errors(both_flavours, name, params, steps):
    """A failed check, build or step logs the Python FMU's messages."""
    from cosim.engine.instance import FmuError, FmuInstance
    logged = {}
    for flavour, paths in both_flavours.items():
        fi = FmuInstance(name, paths[name])
        try:
            fi.initialize(0.0, None, params)
            fi.port(fi.names("input")).set([1.0] * len(fi.names("input")))
            for k in range(steps):
                fi.do_step(k * 1e-3, 1e-3)
        except FmuError:
            pass
        finally:   # what the model's failure logged, before the teardown calls
            logged[flavour] = [text for label, text in fi.messages if label == "error"]
            fi.close()
    assert logged["python"] and logged["native"] == logged["python"]


def _leads_where_pow_is_not_a_product(count=3):
    """Screw leads h for which libm's (h/2pi) ** 2 is not (h/2pi) * (h/2pi): there a
    compiler that rewrites pow(x, 2.0) into x * x (GCC and clang do) would differ."""
    rng, found = np.random.default_rng(11), []
    while len(found) < count:
        h = float(rng.uniform(0.002, 0.008))
        lead = h / plant.TWO_PI
        if lead ** 2 != lead * lead:
            found.append(h)
    return found


@pytest.mark.parametrize("h", _leads_where_pow_is_not_a_product())
def test_lead_squared_is_libms_pow(cores, h):
    """With J_equ tiny and J_s = 0 the inertia is m (h/2pi) ** 2 itself, so its last bit
    shows in the plant's acceleration and in the FTAC priors a1_0, a2_0, kappa_0."""
    p = {"h": h, "J_equ": 1e-300, "J_s": 0.0, "m": 1.0}
    back_to_back(cores, "ShiftActuatorPlant", p, [(0.5, 0.0)] * 3, [1e-3] * 3, label=f"h {h}")
    for name in LAW_FMUS:
        back_to_back(cores, name, p, [(0.02, 0, 0, 0.01, 0, 0)] * 3, [1e-3] * 3, label=f"h {h}")


def _fma_compilers():
    """Compilers that fuse a * b + c unless told not to: clang for arm64 (zig), and
    GCC in its GNU mode for an x86-64 with FMA."""
    import importlib.util
    import platform
    import sys
    out = []
    if importlib.util.find_spec("ziglang"):
        out.append(("zig cc arm64", [sys.executable, "-m", "ziglang", "cc", "-target",
                                     "aarch64-macos", "-O2"]))
    if platform.machine() == "x86_64" and nc.compiler():
        out.append(("cc haswell", [nc.compiler(), "-O2", "-march=haswell"]))
    return out


@pytest.mark.parametrize("label, command", first_fast(_fma_compilers(), unpack=True))
def test_sources_fuse_no_multiply_add(tmp_path, label, command):
    """model.h turns contraction off in the source, so the FMU's sources/ keep the
    operation order even when a host compiles them without -ffp-contract=off.
    The probe shows the compiler would fuse: a * b + c outside the cores."""
    probe = tmp_path / "probe.c"
    probe.write_text("double f(double a, double b, double c) { return a * b + c; }\n")
    subprocess.run([*command, "-S", str(probe), "-o", str(tmp_path / "probe.s")], check=True,
                   capture_output=True)
    asm = (tmp_path / "probe.s").read_text(errors="replace").lower().split()
    assert any(w.startswith(nc.FMA) for w in asm)
    for name in FMUS:
        assert nc.fused_multiply_adds(name, tmp_path, command) == 0, f"{label}: {name}"


def test_adaptive_law_ignores_delta():
    """adaptive.c fixes delta at 1e-4 (its interface has none, the Python law takes
    the FTAC default): at beta = 1 the C1 patch is the identity, so any delta gives
    the same bits, and a changed FTAC default cannot split the twins."""
    assert ftac.INTERFACE.by_name["delta"].start == 1e-4
    p, inputs, hs, _ = random_law(np.random.default_rng(0), adaptive)
    traces = []
    for delta in (1e-4, 1e-2, 1e-150, 10.0):
        twin = nc.PyTwin("FiniteTimeAdaptiveController", dict(p, beta=1.0, delta=delta))
        traces.append(bits(run(twin, inputs, hs)[0]))
    assert all(np.array_equal(traces[0], t) for t in traces[1:])
