"""fix rheo/pressure and fix rheo/viscosity laws (pshell.kernels.sph.eos, .viscosity) and their parsers."""

import math
import os

import numpy as np
import pytest

from pshell.errors import DeckError
from pshell.kernels.sph import eos, viscosity

DATA = os.path.join(os.path.dirname(__file__), "data", "sph")

# The LAMMPS deck tests/data/sph/eos_lammps.in: one atom per type, each type its own law
RHO0 = np.array([0.0, 1.0, 1.1, 0.9, 1.2, 1.0, 1.3])
CS = np.array([0.0, 1.0, 2.0, 3.0, 1.5, 2.5, 1.2])
CSQ = CS * CS
MASS = np.array([1.0, 1.0, 1.0, 1.0, 2.5, 1.0])
RHO = np.array([1.0625, 1.17, 0.93, 1.05, 1.3, 1.4])
E = np.array([1.5, 1.5, 1.5, 1.5, 2.75, 1.5])
TYPES = np.arange(1, 7, dtype=np.int32)
DECK = "1 linear 2 tait/water 3 tait/general 3.5 4 cubic 2.0 5 ideal/gas 1.4 6 linear 2*3 background 0.3"


def _pressure(table, rho=RHO, esph=E):
    out = np.zeros(len(rho))
    eos.pressure(rho=rho, esph=esph, mass=MASS, atype=TYPES, n=len(rho), table=table, rho0=RHO0, csq=CSQ, out=out)
    return out


def _formula(t, rho, e, m, pb):
    """RHEO_SPEC 3.5, written independently of the kernel (plain ** powers)."""
    r0, c2 = RHO0[t], CSQ[t]
    law = {1: lambda: c2 * (rho - r0), 2: lambda: c2 * r0 / 7 * ((rho / r0) ** 7 - 1),
           3: lambda: c2 * r0 * ((rho / r0) ** 3.5 - 1) / 3.5, 4: lambda: c2 * ((rho - r0) + 2.0 * (rho - r0) ** 3),
           5: lambda: 0.4 * rho * e / m, 6: lambda: c2 * (rho - r0)}[t]
    return law() + pb


def test_every_law_against_lammps_and_formula():
    table = eos.parse_pressure(DECK.split(), 6, has_esph=True)
    p = _pressure(table)
    ref = np.loadtxt(os.path.join(DATA, "eos_lammps.txt"))
    assert (ref[:, 1] == TYPES).all()
    # same operation order as fix_rheo_pressure.cpp: a few ulps at most (pow of libm vs numba's)
    np.testing.assert_allclose(p, ref[:, 2], rtol=4e-15, atol=1e-16)
    pb = [0.0, 0.3, 0.3, 0.0, 0.0, 0.0]
    form = [_formula(t, RHO[t - 1], E[t - 1], MASS[t - 1], pb[t - 1]) for t in TYPES]
    # the formula's different rounding ((r/r0)**7 vs r^3 r^3 r): round-off only
    np.testing.assert_allclose(p, form, rtol=1e-13)
    assert not table.invertible and table.variable_csq and table.background == 1


@pytest.mark.parametrize("law", ["linear", "tait/water", "tait/general 3.5", "cubic 2.0", "ideal/gas 1.4",
                                 "linear * background 0.3"])
def test_one_law_variant_equals_the_per_type_law(law):
    """A table whose types share one law runs a kernel compiled for that law alone (table.law); it
    gives bit for bit what the kernel that reads each atom's law (law -1) gives."""
    table = eos.parse_pressure(("* " + law).split(), 6, has_esph=True)
    assert table.law == eos.STYLES[law.split()[0]]
    names = ("style", "c_cubic", "tpower", "gamma", "pbackground", "background")
    p_one, p_any = _pressure(table), np.zeros(6)
    eos._pressure_for(-1)(rho=RHO, esph=E, mass=MASS, atype=TYPES, n=6, rho0=RHO0, csq=CSQ, pressure=p_any,
                          **{k: getattr(table, k) for k in names})
    assert p_one.tobytes() == p_any.tobytes()
    if table.invertible:
        back_one, back_any = np.zeros(6), np.zeros(6)
        eos.density(pressure=p_one, esph=E, mass=MASS, atype=TYPES, n=6, table=table, rho0=RHO0, csq=CSQ,
                    out=back_one)
        eos._density_for(-1)(pressure=p_one, esph=E, mass=MASS, atype=TYPES, n=6, rho0=RHO0, csq=CSQ, rho=back_any,
                             **{k: getattr(table, k) for k in names if k != "c_cubic"})
        assert back_one.tobytes() == back_any.tobytes()


def test_inverse_and_sound_speed():
    table = eos.parse_pressure("1 linear 2 tait/water 3 tait/general 3.5 4 linear 5 ideal/gas 1.4 6 linear "
                               "* background -0.2".split(), 6, has_esph=True)
    assert table.invertible
    p = _pressure(table)
    back = np.zeros(6)
    eos.density(pressure=p, esph=E, mass=MASS, atype=TYPES, n=6, table=table, rho0=RHO0, csq=CSQ, out=back)
    # inverse through pow(x, 1/7) etc.: a few ulps of rho
    np.testing.assert_allclose(back, RHO, rtol=1e-14)
    c2 = np.zeros(6)
    eos.sound_speed_sq(esph=E, mass=MASS, atype=TYPES, n=6, table=table, csq=CSQ, out=c2)
    expect = CSQ[1:].copy()
    expect[4] = 0.4 * E[4] / MASS[4]
    np.testing.assert_allclose(c2, expect, rtol=1e-15)  # one product and division: 1 ulp
    cubic = eos.parse_pressure(["*", "cubic", "1.0"], 6, True)
    with pytest.raises(DeckError, match="cubic has no inverse"):
        eos.density(pressure=p, esph=E, mass=MASS, atype=TYPES, n=6, table=cubic, rho0=RHO0, csq=CSQ, out=back)


def test_type_ranges():
    t = eos.parse_pressure(["*", "linear", "2*", "tait/water", "3*4", "cubic", "0.5"], 5, False)
    assert list(t.style) == [0, eos.LINEAR, eos.TAIT_WATER, eos.CUBIC, eos.CUBIC, eos.TAIT_WATER]
    assert list(t.c_cubic) == [0, 0, 0, 0.5, 0.5, 0]
    assert t.background == 0


@pytest.mark.parametrize("args, msg", [
    ([], "expected <types> <style>"),
    (["1"], "expected a pressure style after types '1'"),
    (["1", "water"], "unknown pressure style 'water'"),
    (["0", "linear"], "out of range 1..2"),
    (["1*3", "linear"], "out of range 1..2"),
    (["x", "linear"], "expected an integer"),
    (["*", "cubic"], "expected a value after 'cubic'"),
    (["*", "cubic", "nan"], "finite number"),
    (["*", "tait/general"], "expected a value after 'tait/general'"),
    (["*", "tait/general", "0"], "exponent must be > 0"),
    (["*", "tait/general", "-7"], "exponent must be > 0"),
    (["*", "ideal/gas", "1.0"], "gamma must be > 1"),
    (["*", "ideal/gas", "abc"], "expected a number"),
    (["*", "linear", "1", "background"], "expected a value after 'background'"),
    (["*", "linear", "1", "background", "inf"], "finite"),
    (["1", "linear"], "no pressure style for atom type 2"),
    (["*", "background", "1.0"], "no pressure style for atom type 1"),
])
def test_pressure_parser_errors(args, msg):
    with pytest.raises(DeckError, match=msg) as e:
        eos.parse_pressure(args, 2, has_esph=True)
    assert "\n" not in str(e.value)


def test_ideal_gas_needs_esph():
    with pytest.raises(DeckError, match="needs atom property esph"):
        eos.parse_pressure(["*", "ideal/gas", "1.4"], 1, has_esph=False)


def _gdot(g, dim):
    """Independent shear rate: sqrt(2 D:D - sum of diagonal of D^2 halves), written as RHEO_SPEC 3.6."""
    s = 0.0
    for a in range(dim):
        for b in range(a, dim):
            term = (g[a, b] + g[b, a]) ** 2
            s += 0.5 * term if a == b else term
    return math.sqrt(s)


@pytest.mark.parametrize("dim", [2, 3])
def test_power_and_constant_viscosity(dim):
    rng = np.random.default_rng(7 + dim)
    table = viscosity.parse_viscosity(["1", "constant", "0.25", "2*3", "power", "0.5", "0.8", "0.3", "0.6"], 3)
    n = 40
    atype = rng.integers(1, 4, n).astype(np.int32)
    grads = rng.normal(0.0, 0.8, (n, dim, dim)) * rng.uniform(0.0, 1.0, (n, 1, 1))  # rates on both sides of gd0
    gradv = np.ascontiguousarray(grads.reshape(n, dim * dim))
    visc = np.full(n, -1.0)
    viscosity.set_constant(atype=atype, nall=n, table=table, viscosity=visc)
    # post_neighbor writes eta[type] for every type (power types included) when a constant type exists
    assert np.array_equal(visc, np.where(atype == 1, 0.25, 0.5))
    viscosity.power_update(gradv=gradv, atype=atype, n=n - 5, dim=dim, table=table, viscosity=visc)
    tau0 = 0.5 * 0.8 - 0.3 * 0.8 ** 0.6
    seen_low = seen_high = False
    for i in range(n):
        if atype[i] == 1 or i >= n - 5:
            expect = 0.25 if atype[i] == 1 else 0.5
        else:
            gd = _gdot(grads[i], dim)
            if gd <= 0.8:
                expect, seen_low = 0.5, True
            else:
                expect, seen_high = 0.3 * gd ** (0.6 - 1) + tau0 / gd, True
        # a sum of dim(dim+1)/2 squares, a sqrt and a pow: a few ulps
        assert visc[i] == pytest.approx(expect, rel=1e-14), i
    assert seen_low and seen_high  # both branches of the law were exercised


@pytest.mark.parametrize("args, msg", [
    ([], "expected <types> constant"),
    (["1"], "expected a viscosity law"),
    (["1", "newtonian", "1"], "unknown viscosity law 'newtonian'"),
    (["*", "constant"], "expected <eta> after 'constant'"),
    (["*", "constant", "-1"], "viscosity must be >= 0"),
    (["*", "constant", "nan"], "finite"),
    (["*", "power", "1", "1", "1"], "expected <eta> <gd0> <K> <n>"),
    (["*", "power", "-1", "1", "1", "1"], "eta must be >= 0"),
    (["*", "power", "1", "0", "1", "1"], "gd0 must be > 0"),
    (["*", "power", "1", "1", "-1", "1"], "K must be >= 0"),
    (["*", "power", "1", "1", "1", "0"], "exponent n must be > 0"),
    (["3", "constant", "1"], "out of range 1..2"),
    (["1", "constant", "1"], "no viscosity law for atom type 2"),
])
def test_viscosity_parser_errors(args, msg):
    with pytest.raises(DeckError, match=msg) as e:
        viscosity.parse_viscosity(args, 2)
    assert "\n" not in str(e.value)


def test_calls_by_name_only():
    table = viscosity.parse_viscosity(["*", "constant", "1"], 1)
    with pytest.raises(TypeError):
        viscosity.set_constant(np.ones(1, np.int32), 1, table, np.zeros(1))
    with pytest.raises(TypeError, match="missing"):
        eos._pressure_for(-1)(rho=RHO)
