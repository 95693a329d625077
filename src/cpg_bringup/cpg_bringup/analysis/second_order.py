"""The general second-order response fitted to a slow signal (paper Section IV, Fig. 8
and 9). Part of `slow_dynamics`.

Fit model (`fit_second_order`), for t >= t0, tau = t - t0:

    y(t) = y_ss + exp(sigma tau) (a C(tau) + b S(tau))

    C = cos(w tau),  S = sin(w tau) / w       if q = w**2 > 0 (underdamped, l = sigma +- i w)
    C = cosh(k tau), S = sinh(k tau) / k      if q = -k**2 < 0 (overdamped, l = sigma +- k)
    C = 1,           S = tau                  if q = 0 (critically damped, double root sigma)

This is the general solution y_ss + c1 exp(l1 tau) + c2 exp(l2 tau) of a
second-order linear system after an impulse, or after a step (or the end of a
ramp) at t0: from t0 on the input is constant, so the output is its steady
state plus a free response. The parametrization by (sigma, q) covers the real
and the complex-conjugate eigenvalue pairs with one smooth model, continuous
through critical damping (where c1 and c2 of the exponential form diverge).
y_ss, a and b enter linearly, so they are eliminated by linear least squares
for each (sigma, q) (variable projection, Golub and Pereyra 1973) and
`scipy.optimize.least_squares` searches only the two nonlinear parameters, from
several starts (the best points of a coarse grid plus an FFT guess); the best
minimum is kept.

Failures of the fit are reported, never hidden: `SecondOrderFit.success` is
False with `reason` saying why (solver failure, poor R^2, eigenvalues at the
edge of what the sampling can resolve or poorly determined, record too short
to reach the steady state, too few points).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from scipy import optimize

from .wingbeats import WingbeatStats, dominant_frequency


@dataclass
class SecondOrderFit:
    """Result of `fit_second_order`. See the module docstring for the model.

    eigenvalues: complex (2,) [1/s], sorted by real part (slowest last) for real
    pairs, (sigma + i w, sigma - i w) for complex ones. y_ss: steady-state value.
    coefficients: (c1, c2) of y_ss + c1 e^{l1 tau} + c2 e^{l2 tau} (complex;
    NaN at exact critical damping, where that form does not exist).
    kind: 'underdamped', 'overdamped' or 'critical'. wn_rad_s, zeta: natural
    frequency and damping ratio (|l1 l2|^(1/2), -(l1 + l2) / (2 wn)).
    r2: coefficient of determination on the fitted samples; nrmse: RMS residual
    divided by the range of y. eig_rel_std: relative 1-sigma uncertainty of each
    eigenvalue from the Jacobian (inf if singular). success: False when the fit
    failed or is not to be trusted; reason says why ('' if success); notes: warnings.
    """

    eigenvalues: np.ndarray
    y_ss: float
    coefficients: np.ndarray
    kind: str
    wn_rad_s: float
    zeta: float
    r2: float
    nrmse: float
    eig_rel_std: np.ndarray
    success: bool
    reason: str
    t0: float
    n_points: int
    sigma: float = math.nan
    q: float = math.nan
    a: float = math.nan
    b: float = math.nan
    cost: float = math.nan
    n_starts: int = 0
    notes: list = field(default_factory=list)

    def predict(self, t) -> np.ndarray:
        """The fitted curve at times t (y_ss + free response for t >= t0; NaN before t0)."""
        t = np.asarray(t, float)
        tau = t - self.t0
        if not np.isfinite(self.sigma):
            return np.full(t.shape, np.nan)
        with np.errstate(over='ignore', invalid='ignore'):
            c, s, _ = _columns(np.maximum(tau, 0.0), self.sigma, self.q, shift=False)
            y = self.y_ss + self.a * c + self.b * s
        return np.where(tau >= 0, y, np.nan)

    def to_dict(self) -> dict:
        """JSON-serializable form (complex numbers as [re, im]) for sweep results."""
        def cplx(z):
            return [[float(np.real(v)), float(np.imag(v))] for v in np.atleast_1d(z)]
        return {'eigenvalues': cplx(self.eigenvalues), 'y_ss': float(self.y_ss),
                'coefficients': cplx(self.coefficients), 'kind': self.kind,
                'wn_rad_s': float(self.wn_rad_s), 'zeta': float(self.zeta),
                'r2': float(self.r2), 'nrmse': float(self.nrmse),
                'eig_rel_std': [float(v) for v in self.eig_rel_std],
                'success': bool(self.success), 'reason': self.reason, 't0': float(self.t0),
                'n_points': int(self.n_points), 'sigma': float(self.sigma),
                'q': float(self.q), 'a': float(self.a), 'b': float(self.b),
                'cost': float(self.cost), 'n_starts': int(self.n_starts),
                'notes': list(self.notes)}

    @classmethod
    def from_dict(cls, d: dict) -> 'SecondOrderFit':
        """Inverse of `to_dict`."""
        def cplx(v):
            return np.array([complex(re, im) for re, im in v])
        kw = dict(d)
        kw['eigenvalues'] = cplx(d['eigenvalues'])
        kw['coefficients'] = cplx(d['coefficients'])
        kw['eig_rel_std'] = np.asarray(d['eig_rel_std'], float)
        return cls(**kw)


def _columns(tau, sigma, q, shift: bool = True):
    """e^{sigma tau - M} C(tau) and e^{sigma tau - M} S(tau), and M.

    q = w^2 (> 0, underdamped) or -k^2 (< 0, overdamped); a series near q = 0.
    With shift, M = max over tau of the largest exponent, so that no column
    overflows whatever (sigma, q) the optimizer tries; without, M = 0.
    """
    tau = np.asarray(tau, float)
    tmax = float(tau.max()) if tau.size else 0.0
    k = math.sqrt(-q) if q < 0 else 0.0
    top = max(sigma + k, 0.0) * tmax if shift else 0.0
    if abs(q) * tmax * tmax < 1e-6:
        # cos(w t) = 1 - x/2 + x^2/24, sin(w t)/w = t (1 - x/6 + x^2/120), x = q t^2
        e = np.exp(sigma * tau - top)
        x = q * tau * tau
        return e * (1 - x / 2 + x * x / 24), e * tau * (1 - x / 6 + x * x / 120), top
    if q > 0:
        w = math.sqrt(q)
        e = np.exp(sigma * tau - top)
        return e * np.cos(w * tau), e * np.sin(w * tau) / w, top
    ep = np.exp((sigma + k) * tau - top)
    em = np.exp((sigma - k) * tau - top)
    return 0.5 * (ep + em), 0.5 * (ep - em) / k, top


def _projected(theta, tau, y, wts):
    """Linear parameters (y_ss, a e^M, b e^M), M and the weighted residual for (sigma, w)."""
    sigma, w = theta
    c, s, top = _columns(tau, sigma, w * abs(w))
    A = np.column_stack([np.ones_like(tau), c, s])
    Aw = A * wts[:, None]
    if not np.all(np.isfinite(Aw)):
        return np.full(3, np.nan), top, np.full(len(y), 1e6)
    norms = np.linalg.norm(Aw, axis=0)
    norms[norms == 0] = 1.0
    coef, *_ = np.linalg.lstsq(Aw / norms, y * wts, rcond=None)
    coef = coef / norms
    return coef, top, (Aw @ coef - y * wts)


def fit_second_order(t, y, t0: float, *, r2_min: float = 0.9, max_rel_std: float = 0.25,
                     n_starts: int = 6, weights=None, t1: float | None = None,
                     min_points: int = 8, allow_unstable: bool = False) -> SecondOrderFit:
    """Nonlinear least-squares fit of a second-order response after an impulse/step at t0.

    Args:
        t (n,) [s], y (n,): the (slow) signal, e.g. a per-wingbeat max, min or mean.
            Samples before t0 (and after t1 if given) are not used.
        t0: time of the impulse, the step, or the end of a ramp [s].
        r2_min: a fit with a smaller R^2 is reported as failed.
        max_rel_std: an eigenvalue with a larger relative 1-sigma uncertainty
            makes the fit fail ("poorly determined").
        n_starts: number of local optimizations (best grid points + FFT guess).
        weights: optional (n,) weights of the residuals.
        min_points: fewer samples than this is a failure.
        allow_unstable: accept a growing response (Re l > 0; only a note then).
            By default it is a failure: the model is a convergence to y_ss.

    Returns:
        SecondOrderFit (eigenvalues in 1/s, y_ss in the units of y). Never raises
        for bad data: the failure is in `success` and `reason`.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f't and y must be 1-D of the same shape, got {t.shape} and {y.shape}')
    m = (t >= t0) & np.isfinite(y) & np.isfinite(t)
    if t1 is not None:
        m &= t <= t1
    wts_all = np.ones_like(t) if weights is None else np.asarray(weights, float)
    tt, yy, ww = t[m], y[m], wts_all[m]
    n = len(tt)

    def failed(reason, **kw):
        nan2 = np.array([complex(np.nan, np.nan)] * 2)
        base = dict(eigenvalues=nan2, y_ss=math.nan, coefficients=nan2.copy(), kind='',
                    wn_rad_s=math.nan, zeta=math.nan, r2=math.nan, nrmse=math.nan,
                    eig_rel_std=np.array([np.inf, np.inf]), success=False, reason=reason,
                    t0=float(t0), n_points=n)
        base.update(kw)
        return SecondOrderFit(**base)

    if n < min_points:
        return failed(f'too few points after t0: {n} < {min_points}')
    span = tt[-1] - t0
    if not span > 0:
        return failed('no time span after t0')
    if float(np.ptp(yy)) <= 1e-9 * max(1.0, float(np.abs(yy).max())):
        return failed(f'the signal does not change after t0 (range {float(np.ptp(yy)):.3g})')
    tau = (tt - t0) / span          # scaled time in [0, 1]
    scale = float(np.ptp(yy)) or 1.0
    ys = (yy - yy.mean()) / scale
    dtau = float(np.median(np.diff(tau)))
    # what the sampling can resolve: oscillation below Nyquist, decay not faster than ~1 sample
    w_max = 0.95 * math.pi / dtau
    s_min, s_max = -3.0 / dtau, 8.0
    lb, ub = np.array([s_min, -3.0 / dtau]), np.array([s_max, w_max])

    def resid(theta):
        return _projected(theta, tau, ys, ww)[2]

    # coarse grid for starting points
    sig_grid = np.concatenate([-np.geomspace(0.3, -s_min * 0.8, 16), [0.0, 2.0]])
    w_grid = np.concatenate([-np.geomspace(0.3, 2.5 / dtau, 8), [0.0],
                             np.geomspace(0.5, 0.8 * w_max, 20)])
    costs = []
    for sg in sig_grid:
        for wg in w_grid:
            r = resid((sg, wg))
            costs.append((float(r @ r), sg, wg))
    costs.sort()
    starts = []
    for c, sg, wg in costs:
        if all(abs(sg - s2) > 0.2 * max(abs(sg), 1) or abs(wg - w2) > 0.2 * max(abs(wg), 1)
               for s2, w2 in starts):
            starts.append((sg, wg))
        if len(starts) >= max(n_starts - 1, 1):
            break
    try:  # FFT guess of the damped frequency
        f_dom = dominant_frequency(tau, ys)
        starts.append((-1.0, min(2 * math.pi * f_dom, 0.8 * w_max)))
    except ValueError:
        pass

    best = None
    n_tried = 0
    errors = []
    for th0 in starts:
        th0 = np.clip(np.asarray(th0, float), lb + 1e-9, ub - 1e-9)
        try:
            sol = optimize.least_squares(resid, th0, bounds=(lb, ub), x_scale='jac',
                                         xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            errors.append(f'{type(exc).__name__}: {exc}')
            continue
        n_tried += 1
        if best is None or sol.cost < best.cost:
            best = sol
    if best is None:
        return failed('least_squares failed from every start: ' + '; '.join(errors[:3]))

    sig_s, w_s = best.x
    coef, top, r = _projected(best.x, tau, ys, ww)
    coef = coef.copy()
    coef[1:] *= math.exp(-top) if top < 700 else 0.0
    # back to physical units
    sigma = sig_s / span
    w_phys = w_s / span
    q = w_phys * abs(w_phys)
    y_ss = coef[0] * scale + yy.mean()
    a = coef[1] * scale
    b = coef[2] * scale / span   # S scales with time: S(tau / span; w span) = S(tau; w) / span
    resid_phys = (r / np.where(ww == 0, 1, ww)) * scale
    ss_res = float(resid_phys @ resid_phys)
    ss_tot = float(((yy - yy.mean()) ** 2).sum())
    r2 = 1 - ss_res / ss_tot if ss_tot > 0 else math.nan
    nrmse = math.sqrt(ss_res / n) / (float(np.ptp(yy)) or 1.0)

    if w_phys > 0:
        kind = 'underdamped'
        eig = np.array([complex(sigma, w_phys), complex(sigma, -w_phys)])
        c1 = 0.5 * (a - 1j * b / w_phys)
        coeffs = np.array([c1, np.conj(c1)])
    elif w_phys < 0:
        kind = 'overdamped'
        k = -w_phys
        eig = np.array([complex(sigma - k), complex(sigma + k)])  # fast first, slow last
        coeffs = np.array([0.5 * (a - b / k), 0.5 * (a + b / k)], complex)
    else:
        kind = 'critical'
        eig = np.array([complex(sigma), complex(sigma)])
        coeffs = np.array([complex(np.nan), complex(np.nan)])
    wn = math.sqrt(abs((eig[0] * eig[1]).real))
    zeta = -(eig[0] + eig[1]).real / (2 * wn) if wn > 0 else math.nan

    # uncertainty of (sigma_s, w_s) from the projected Jacobian (Golub-Pereyra)
    dof = max(n - 5, 1)
    s2 = float(r @ r) / dof
    J = best.jac
    try:
        cov = np.linalg.inv(J.T @ J) * s2 / span ** 2     # in physical 1/s units
        if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) < 0):
            raise np.linalg.LinAlgError('non-finite covariance')
        # d eig / d(sigma, w): underdamped (1, +-i), overdamped (1, -+1)
        if kind == 'underdamped':
            grads = [(1, 1j), (1, -1j)]
        else:
            grads = [(1, 1), (1, -1)]
        rel = []
        for lam, (gs, gw) in zip(eig, grads):
            g_re = np.array([np.real(gs), np.real(gw)])
            g_im = np.array([np.imag(gs), np.imag(gw)])
            var = g_re @ cov @ g_re + g_im @ cov @ g_im
            rel.append(math.sqrt(max(var, 0.0)) / max(abs(lam), 1e-300))
        rel = np.array(rel)
    except np.linalg.LinAlgError:
        rel = np.array([np.inf, np.inf])

    reasons, notes = [], []
    if best.status <= 0:
        reasons.append(f'least_squares did not converge (status {best.status}: {best.message})')
    if not (r2 >= r2_min):
        reasons.append(f'poor fit: R^2 = {r2:.3f} < {r2_min}')
    if np.isclose(sig_s, lb[0], rtol=1e-3) or np.isclose(sig_s, ub[0], rtol=1e-3) \
            or np.isclose(w_s, lb[1], rtol=1e-3) or np.isclose(w_s, ub[1], rtol=1e-3):
        reasons.append('eigenvalues at the edge of what the sampling resolves '
                       f'(sigma = {sigma:.3g} 1/s, w = {w_phys:.3g} rad/s)')
    if np.any(~(rel <= max_rel_std)):
        reasons.append('eigenvalues poorly determined: relative 1-sigma uncertainty '
                       + ', '.join(f'{v:.2g}' for v in rel) + f' > {max_rel_std}')
    slow_re = float(np.max(eig.real))
    if slow_re > 0:
        msg = f'unstable fit: an eigenvalue has real part {slow_re:.3g} 1/s > 0, no steady state'
        (notes if allow_unstable else reasons).append(msg)
    elif math.exp(slow_re * span) > 0.5:
        reasons.append('record too short to reach the steady state: the slowest mode decays '
                       f'only to {math.exp(slow_re * span):.2f} of its start within the fit')
    if n_tried < len(starts):
        notes.append(f'{len(starts) - n_tried} of {len(starts)} starts raised: '
                     + '; '.join(errors[:2]))
    return SecondOrderFit(eigenvalues=eig, y_ss=float(y_ss), coefficients=coeffs, kind=kind,
                          wn_rad_s=wn, zeta=float(zeta), r2=float(r2), nrmse=float(nrmse),
                          eig_rel_std=rel, success=not reasons, reason='; '.join(reasons),
                          t0=float(t0), n_points=n, sigma=float(sigma), q=float(q),
                          a=float(a), b=float(b), cost=float(best.cost), n_starts=n_tried,
                          notes=notes)


def fit_wingbeat_sets(stats: WingbeatStats, t0: float, **kw) -> dict:
    """`fit_second_order` of the per-beat max, min and mean: {'max': fit, 'min': fit, 'mean': fit}.

    Only the beats that start at or after t0 are used (a beat straddling t0
    mixes the response with the state before the change).
    """
    full = stats.t_start >= t0 - 1e-9
    out = {}
    for k in ('max', 'min', 'mean'):
        tt, yy = stats.series(k)
        out[k] = fit_second_order(tt[full], yy[full], t0, **kw)
    return out


def second_order_response(t, t0, y_ss, eigenvalues, coefficients) -> np.ndarray:
    """y_ss + sum c_i exp(l_i (t - t0)) for t >= t0 (real part), y_ss + sum c_i before."""
    t = np.asarray(t, float)
    tau = np.maximum(t - t0, 0.0)
    out = np.full(t.shape, complex(y_ss))
    for lam, c in zip(eigenvalues, coefficients):
        out = out + c * np.exp(lam * tau)
    return out.real
