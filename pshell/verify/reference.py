"""The independent reference for a bonded pair: no pshell code is used here.

Two atoms of masses m1, m2 joined by one enabled rheo/shell bond move along a line.  Their separation
``r = r0 + u`` obeys (SPEC 3, force positive = repulsive, reduced mass mu = m1 m2 / (m1 + m2))::

    mu u'' = 2 k (-u + s u^3 / (r0^2 eps_c^2)) - gamma u'      s = +1 (law soften), -1 (law stiffen)

until ``|u| > r0 eps_c`` (the bond breaks; afterwards u'' = 0).  The centre of mass moves uniformly.

* :func:`integrate` -- classical fourth-order Runge-Kutta at a tiny step ``h``, in plain Python floats,
  with the break located by bisection inside the step where ``|u|`` crosses ``r0 eps_c``;
* :func:`linear_exact` -- the analytic solution of the linear regime (the cubic term dropped):
  under-, critically and over-damped.
"""

import math


class PairModel:
    """Parameters of the relative coordinate (see the module docstring)."""

    def __init__(self, k=1.0, ec=0.15, gamma=0.0, m1=1.0, m2=1.0, r0=1.0, law="soften", breakable=True):
        self.k, self.ec, self.gamma, self.r0 = float(k), float(ec), float(gamma), float(r0)
        self.mu = m1 * m2 / (m1 + m2)
        self.sign = 1.0 if law == "soften" else -1.0
        self.breakable = breakable
        self.limit = self.r0 * self.ec

    def accel(self, u, w):
        f = 2.0 * self.k * (-u + self.sign * u * u * u / (self.r0 * self.r0 * self.ec * self.ec)) - self.gamma * w
        return f / self.mu

    @property
    def omega(self):
        """Small-strain angular frequency sqrt(2k/mu)."""
        return math.sqrt(2.0 * self.k / self.mu)


def _rk4(model, u, w, h):
    a = model.accel
    k1u, k1w = w, a(u, w)
    k2u, k2w = w + 0.5 * h * k1w, a(u + 0.5 * h * k1u, w + 0.5 * h * k1w)
    k3u, k3w = w + 0.5 * h * k2w, a(u + 0.5 * h * k2u, w + 0.5 * h * k2w)
    k4u, k4w = w + h * k3w, a(u + h * k3u, w + h * k3w)
    return (u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u),
            w + h / 6.0 * (k1w + 2 * k2w + 2 * k3w + k4w))


def integrate(model, t_end, u0=0.0, w0=0.0, h=1e-4):
    """RK4 from t = 0 to ``t_end`` with step <= ``h``.  Returns a dict: ``u``, ``w`` at t_end, and
    ``t_break``, ``u_break``, ``w_break`` (None if the bond holds).  After the break u moves freely."""
    n = max(1, int(math.ceil(t_end / h - 1e-9)))
    h = t_end / n
    u, w, t = float(u0), float(w0), 0.0
    for i in range(n):
        un, wn = _rk4(model, u, w, h)
        if model.breakable and abs(un) > model.limit:
            lo, hi = 0.0, h                       # bisection on the sub-step length
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                um, _ = _rk4(model, u, w, mid)
                if abs(um) > model.limit:
                    hi = mid
                else:
                    lo = mid
                if hi - lo < 1e-17:
                    break
            tb = t + hi
            ub, wb = _rk4(model, u, w, hi)
            return dict(u=ub + wb * (t_end - tb), w=wb, t_break=tb, u_break=ub, w_break=wb)
        u, w = un, wn
        t = (i + 1) * h
    return dict(u=u, w=w, t_break=None, u_break=None, w_break=None)


def linear_exact(t, omega0, c, u0=0.0, w0=0.0):
    """u(t), u'(t) of u'' + c u' + omega0^2 u = 0 with u(0) = u0, u'(0) = w0 (c >= 0)."""
    a = 0.5 * c
    disc = a * a - omega0 * omega0
    if abs(disc) < 1e-14 * omega0 * omega0:                      # critical
        A, B = u0, w0 + a * u0
        e = math.exp(-a * t)
        return (A + B * t) * e, (B - a * (A + B * t)) * e
    if disc < 0:                                                   # under-damped
        wd = math.sqrt(-disc)
        A, B = u0, (w0 + a * u0) / wd
        e = math.exp(-a * t)
        cs, sn = math.cos(wd * t), math.sin(wd * t)
        u = e * (A * cs + B * sn)
        du = e * (-a * (A * cs + B * sn) + wd * (-A * sn + B * cs))
        return u, du
    s = math.sqrt(disc)                                            # over-damped
    l1, l2 = -a + s, -a - s
    B = (w0 - l1 * u0) / (l2 - l1)
    A = u0 - B
    return A * math.exp(l1 * t) + B * math.exp(l2 * t), A * l1 * math.exp(l1 * t) + B * l2 * math.exp(l2 * t)
