"""Step-response and chatter metrics of a recorded trace."""

import numpy as np

BAND = 0.02          # settling band, fraction of the step size
HOLD_DELAY = 1.0     # s after a shift before its hold phase starts


def _segments(t, xr, edges, stop):
    bounds = list(edges) + [stop + 1e-9]
    for k, t0 in enumerate(edges):
        i0 = int(np.searchsorted(t, t0 - 1e-9))
        i1 = int(np.searchsorted(t, bounds[k + 1] - 1e-9))
        if i1 - i0 < 2:
            continue
        before = xr[i0 - 1] if i0 > 0 else None
        yield k, t0, bounds[k + 1], i0, i1, before


def step_metrics(t, x, xr, edges, x_initial=None):
    """Per reference step: settling time (2 % band), overshoot, final error.

    ``edges`` are the switching instants; the step size is the reference jump
    at the edge (from ``x_initial`` for a step at the first sample).
    """
    out = []
    for k, t0, t1, i0, i1, before in _segments(t, xr, edges, t[-1]):
        target = xr[i0 + 1] if i0 + 1 < len(xr) else xr[i0]
        start = before if before is not None else (x_initial if x_initial is not None else x[i0])
        size = target - start
        if abs(size) < 1e-12:
            continue
        err = x[i0:i1] - target
        band = BAND * abs(size)
        outside = np.nonzero(np.abs(err) > band)[0]
        settled = outside.size == 0 or outside[-1] + 1 < err.size
        t_settle = (t[i0 + outside[-1] + 1] - t0) if outside.size else 0.0
        over = max(0.0, float(np.max(err * np.sign(size))))
        out.append({
            "index": k, "t_edge": float(t0), "from": float(start), "to": float(target),
            "settling_time": float(t_settle) if settled else float("nan"),
            "overshoot": over, "overshoot_pct": 100.0 * over / abs(size),
            "final_error": float(err[-1]),
            "max_error_after_0.5s": float(np.max(np.abs(err[t[i0:i1] >= t0 + 0.5])))
            if np.any(t[i0:i1] >= t0 + 0.5) else float("nan"),
        })
    return out


def hold_metrics(t, u, edges, stop, u_max=1.0, delay=HOLD_DELAY):
    """Duty statistics while holding a gear: from ``delay`` after each shift to
    the next one. Share of samples at the limit, standard deviation, total
    variation per second."""
    out = []
    for k, t0, t1, i0, i1, _ in _segments(t, u, edges, stop):
        mask = (t >= t0 + delay) & (t < t1 - 1e-9)
        seg = u[mask]
        if seg.size < 2:
            continue
        dur = seg.size * (t[1] - t[0])
        out.append({
            "index": k, "from": float(t0 + delay), "to": float(t1),
            "at_limit_share": float(np.mean(np.abs(seg) >= u_max * (1 - 1e-9))),
            "u_std": float(np.std(seg)),
            "u_tv_per_s": float(np.sum(np.abs(np.diff(seg))) / dur),
        })
    return out
