"""Smoothing functions W(r) and W'(r) = dW/dr of ``fix rheo`` (RHEO_SPEC 3.2), as numba device functions.

``h`` is the kernel cutoff (length); W has units of 1/length^dim, W' of 1/length^(dim+1).  The quintic
spline is evaluated in LAMMPS's operation order (terms 3, 2, 1 accumulated, then scaled), so values
agree with LAMMPS to the last bit.  Kernel ids: :data:`QUINTIC`, :data:`WENDLAND_C4`, :data:`RK0`,
:data:`RK1`, :data:`RK2` (the RK ids use the quintic W and W' and add corrections elsewhere).
"""

import math

import numba

QUINTIC = 0
RK0 = 1
RK1 = 2
RK2 = 3
WENDLAND_C4 = 4

KERNEL_IDS = {"quintic": QUINTIC, "RK0": RK0, "RK1": RK1, "RK2": RK2, "wendland/c4": WENDLAND_C4}

THIRD = 1.0 / 3.0


def prefactors(kernel_id, h, dim):
    """(pre_w, pre_wp) of the kernel for cutoff ``h`` in ``dim`` dimensions (plain Python floats)."""
    if kernel_id == WENDLAND_C4:
        pre_w = 9.0 / (math.pi * h * h) if dim == 2 else 495.0 / (32.0 * math.pi * h * h * h)
        return pre_w, pre_w / h
    cutinv = 1.0 / h
    cutsqinv = cutinv * cutinv
    if dim == 3:
        pre_w = 1.0 / (120.0 * math.pi) * 27.0 * cutsqinv * cutinv
    else:
        pre_w = 7.0 / (478.0 * math.pi) * 9 * cutsqinv
    return pre_w, pre_w * 3.0 * cutinv


@numba.njit(inline="always", fastmath=False)
def w_quintic(r, h, pre_w):
    """Quintic W(r) for cutoff h; ``pre_w`` from :func:`prefactors`.

    Each of LAMMPS's three terms is selected (``term if s <= edge else 0``) instead of branched on:
    the compiled loop then has no branch that depends on r, which in a disordered fluid the CPU
    mispredicts often (the pair-table fill of the ice-cube state: 0.87 -> 0.61 ms).  Every term is
    subtracted, LAMMPS's additions as subtractions of the negated term, so an unselected term
    (``w - 0.0``) leaves w, signed zeros included, exactly as the branch did: bitwise LAMMPS."""
    s = r * 3.0 * (1.0 / h)
    t = 3.0 - s
    t2 = t * t
    w = t2 * t2 * t if s <= 3.0 else 0.0
    t = 2.0 - s
    t2 = t * t
    a = 6.0 * t2 * t2 * t
    w -= a if s <= 2.0 else 0.0
    t = 1.0 - s
    t2 = t * t
    b = -15.0 * t2 * t2 * t
    w -= b if s <= 1.0 else 0.0
    return w * pre_w


@numba.njit(inline="always", fastmath=False)
def wp_quintic(r, h, pre_wp):
    """Quintic W'(r) = dW/dr for cutoff h; ``pre_wp`` from :func:`prefactors` (selected terms, as
    :func:`w_quintic`)."""
    s = r * 3.0 * (1.0 / h)
    t = 3.0 - s
    t2 = t * t
    wp = -5.0 * t2 * t2 if s <= 3.0 else 0.0
    t = 2.0 - s
    t2 = t * t
    a = -30.0 * t2 * t2
    wp -= a if s <= 2.0 else 0.0
    t = 1.0 - s
    t2 = t * t
    b = 75.0 * t2 * t2
    wp -= b if s <= 1.0 else 0.0
    return wp * pre_wp


@numba.njit(inline="always", fastmath=False)
def w_wendland_c4(r, h, pre_w):
    """Wendland C4 W(r) for cutoff h (0 beyond h)."""
    s = r / h
    if s >= 1.0:
        return 0.0
    t6 = (1.0 - s) * (1.0 - s)
    t6 *= t6 * t6
    return pre_w * t6 * (1.0 + 6.0 * s + 35.0 * THIRD * s * s)


@numba.njit(inline="always", fastmath=False)
def wp_wendland_c4(r, h, pre_wp):
    """Wendland C4 W'(r) for cutoff h (0 beyond h)."""
    s = r / h
    if s >= 1.0:
        return 0.0
    t = 1.0 - s
    t2 = t * t
    t5 = t2 * t2 * t
    return pre_wp * (t5 * t * (6.0 + 70.0 * THIRD * s) - 6.0 * t5 * (1.0 + 6.0 * s + 35.0 * THIRD * s * s))


@numba.njit(inline="always", fastmath=False)
def w_of(kernel_id, r, h, pre_w):
    """W(r) of any kernel id (the RK ids use the quintic; LAMMPS's calc_w never corrects)."""
    if kernel_id == WENDLAND_C4:
        return w_wendland_c4(r, h, pre_w)
    return w_quintic(r, h, pre_w)


@numba.njit(inline="always", fastmath=False)
def wp_of(kernel_id, r, h, pre_wp):
    """The uncorrected W'(r) of any kernel id (what LAMMPS's calc_dw returns)."""
    if kernel_id == WENDLAND_C4:
        return wp_wendland_c4(r, h, pre_wp)
    return wp_quintic(r, h, pre_wp)
