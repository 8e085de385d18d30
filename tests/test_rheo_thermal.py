"""fix rheo/thermal, the thermal keyword of fix rheo, and fix add/heat (RHEO_SPEC 3.12, 2.1, 2.2).

References: Python versions of the 3.12 formulas written here (temperature and phase change, the
conduction sum of a bar, add/heat), the quintic kernel of tests/sph_kernel_reference.py, and
LAMMPS 22Jul2025u4's own dumps of the official oxidation and ice-cubes decks
(tests/data/lammps_shared/rheo/EX/ref.np1.dump.gz, and tests/data/rheo_thermal/README.md for the
step-69 oxidation dump made for this file).
"""

import math
import os
import shutil

import numpy as np
import pytest
from mpi4py import MPI

from lammps_refs import SHARED_REF, run_deck
from pshell import Simulation
from pshell.errors import PshellError
from pshell.io.dumpfile import read_dump
from pshell.parallel.comm import Parallel
from pshell.session import Session
from sph_kernel_reference import QUINTIC, w_wp

COMM = MPI.COMM_WORLD
HERE = os.path.dirname(os.path.abspath(__file__))
RHEO_REF = os.path.join(SHARED_REF, "rheo")
THERMAL_REF = os.path.join(HERE, "data", "rheo_thermal")

# a 2D row of atoms (types 1 and 2), solid so they stay at rest: only the energy equation acts
HEAD = """dimension 2
units lj
atom_style {style}
boundary f f p
comm_modify vel yes
newton off
region box block -2 {xhi} -6 6 -0.01 0.01 units box
create_box 2 box{box_extra}
"""


def bar(n=12, spacing=1.0, style="rheo/thermal", box_extra=""):
    lines = [HEAD.format(style=style, xhi=n * spacing + 2, box_extra=box_extra)]
    for k in range(n):
        lines.append(f"create_atoms {1 if k < n // 2 else 2} single {k * spacing} 0 0 units box")
    lines.append("mass 1 1.0\nmass 2 2.0")
    return "\n".join(lines) + "\n"


SOLVER = """pair_style rheo 3.0
pair_coeff * *
fix 1 all rheo 3.0 quintic 0 thermal
fix 2 all rheo/viscosity * constant 0.1
fix 3 all rheo/pressure * linear
"""
THERMAL = ("fix 4 all rheo/thermal conductivity 1 constant 0.3 conductivity 2 constant 0.1 "
           "specific/heat * constant 1.5\n")


def session(check=False):
    return Session(Parallel(COMM), logfile="none", echo="none", screen=False, check=check)


def deck_error(text, rundir):
    """Run ``text`` as in.deck; the one-line error it stops with (raised on every rank)."""
    if COMM.rank == 0:
        with open("in.deck", "w") as fh:
            fh.write(text)
    COMM.Barrier()
    s = session()
    with pytest.raises(PshellError) as e:
        s.run_file("in.deck")
    s.close()
    return str(e.value), text.count("\n")


# ---- keywords and their one-line errors -------------------------------------------------------------------
BASE = bar() + "set group all rheo/status 1\n" + SOLVER
# (the bad line, fragment of the message); the line is the deck's last, so its number is the line count
CONSTRUCTION_ERRORS = {
    "negative conductivity": ("fix 4 all rheo/thermal conductivity * constant -1 specific/heat * constant 1",
                              "conductivity must be >= 0, got -1"),
    "zero specific heat": ("fix 4 all rheo/thermal conductivity * constant 1 specific/heat * constant 0",
                           "specific/heat must be > 0, got 0"),
    "negative latent heat": ("fix 4 all rheo/thermal conductivity * constant 1 specific/heat * constant 1 "
                             "Tfreeze * constant 1 latent/heat * constant -0.5", "latent/heat must be >= 0"),
    "style not constant": ("fix 4 all rheo/thermal conductivity * linear 1 specific/heat * constant 1",
                           "conductivity style must be constant"),
    "type out of range": ("fix 4 all rheo/thermal conductivity 3 constant 1 specific/heat * constant 1",
                          "out of range 1..2"),
    "missing value": ("fix 4 all rheo/thermal conductivity * constant", "expected conductivity TYPES constant VALUE"),
    "bad number": ("fix 4 all rheo/thermal conductivity * constant abc specific/heat * constant 1", "abc"),
    "a type without cv": ("fix 4 all rheo/thermal conductivity * constant 1 specific/heat 1 constant 1",
                          "no specific/heat for atom type 2"),
    "a type without kappa": ("fix 4 all rheo/thermal conductivity 2 constant 1 specific/heat * constant 1",
                             "no conductivity for atom type 1"),
    "latent heat without Tfreeze": ("fix 4 all rheo/thermal conductivity * constant 1 specific/heat * constant 1 "
                                    "latent/heat 2 constant 1", "latent/heat of atom type 2 needs a Tfreeze"),
    "react cut zero": ("fix 4 all rheo/thermal conductivity * constant 1 specific/heat * constant 1 react 0 1",
                       "react cut must be > 0"),
    "react without bonds": ("fix 4 all rheo/thermal conductivity * constant 1 specific/heat * constant 1 react 1.5 1",
                            "out of range 1..0"),
    "react missing btype": ("fix 4 all rheo/thermal conductivity * constant 1 specific/heat * constant 1 react 1.5",
                            "expected react cut btype"),
    "unknown keyword": ("fix 4 all rheo/thermal conductivity * constant 1 specific/heat * constant 1 "
                        "Tmelt * constant 1",
                        "unknown keyword 'Tmelt'"),
    "group not all": ("group some id 1 2\nfix 4 some rheo/thermal conductivity * constant 1 specific/heat * constant 1",
                      "the group must be all"),
    "add/heat style": ("fix 5 all add/heat square 1.0", "expected constant Q | linear Ttarget prefactor"),
    "add/heat missing prefactor": ("fix 5 all add/heat linear 1.1",
                                   "linear expects Ttarget prefactor (got 1 value(s))"),
    "add/heat overwrite value": ("fix 5 all add/heat constant 1.0 overwrite maybe", "expected yes or no"),
    "add/heat overwrite missing": ("fix 5 all add/heat constant 1.0 overwrite", "overwrite expects yes or no"),
    "add/heat unknown keyword": ("fix 5 all add/heat constant 1.0 every 2", "unknown keyword 'every'"),
}


@pytest.mark.parametrize("case", sorted(CONSTRUCTION_ERRORS))
def test_bad_keyword_is_one_line_error_naming_file_line_and_command(case, rundir):
    line, fragment = CONSTRUCTION_ERRORS[case]
    msg, nlines = deck_error(BASE + line + "\n", rundir)
    assert msg.startswith(f"in.deck:{nlines}: fix"), msg
    assert fragment in msg and "\n" not in msg, msg


def test_thermal_needs_its_atom_style(rundir):
    msg, n = deck_error(bar(style="rheo") + SOLVER.replace(" thermal", "") + THERMAL, rundir)
    assert msg.startswith(f"in.deck:{n}: fix") and "needs atom_style rheo/thermal" in msg, msg


RUN_ERRORS = {
    "fix rheo without thermal": (SOLVER.replace(" thermal", "") + THERMAL, "needs the thermal keyword of fix 1 rheo"),
    "thermal without rheo/thermal": (SOLVER, "fix 1 rheo with pair_style rheo needs a fix rheo/thermal"),
    "react cut above h": (SOLVER + THERMAL.strip() + " react 3.5 1\nbond_style bpm/spring\nbond_coeff 1 1 1 1\n",
                          "react cut 3.5 exceeds the kernel cutoff h = 3"),
    "react type without coeff": (SOLVER + THERMAL.strip() + " react 1.5 1\nbond_style bpm/spring\n",
                                 "bonds of type 1, which has no bond_coeff"),
    "add/heat variable missing": (SOLVER + THERMAL + "fix 5 all add/heat constant v_q\n",
                                  "variable 'q' does not exist"),
    "add/heat variable style": (SOLVER + THERMAL + "variable q string hot\nfix 5 all add/heat linear v_q 1\n",
                                "must be equal- or atom-style"),
}


@pytest.mark.parametrize("case", sorted(RUN_ERRORS))
def test_inconsistent_scene_stops_at_run(case, rundir):
    body, fragment = RUN_ERRORS[case]
    extra = " bond/types 1 extra/bond/per/atom 8" if "bond" in body else ""
    style = "hybrid rheo/thermal bond" if extra else "rheo/thermal"
    text = bar(style=style, box_extra=extra) + "set group all rheo/status 1\n"
    if extra:
        text += "special_bonds lj 0 1 1 coul 1 1 1\n"
    text += body + "run 1\n"
    msg, n = deck_error(text, rundir)
    assert msg.startswith(f"in.deck:{n}: run") and fragment in msg and "\n" not in msg, msg


# ---- temperature and phase change, kernel against the formulas ----------------------------------------------
def reference_post_integrate(e, hf, m, t, st, dtf, cv, tc, lat, has_tc, has_l):
    """RHEO_SPEC 3.12 (22Jul2025u4): e += dtf hf; T = e/(m cv), clamped to max(Tc, (e/m - L)/cv) above
    Tc with a latent heat; melt if T > Tc and solid, freeze if T < Tc and fluid."""
    e, st = e.copy(), st.copy()
    temp = np.zeros(len(e))
    melted = frozen = 0
    for i in range(len(e)):
        if st[i] & 128:
            continue
        k = t[i]
        e[i] += dtf * hf[i]
        T = e[i] / (m[i] * cv[k])
        if has_tc[k]:
            if has_l[k] and T > tc[k]:
                T = max(tc[k], (e[i] / m[i] - lat[k]) / cv[k])
            if T > tc[k] and st[i] & 1:
                st[i] = (st[i] & ~3) | 512
                melted += 1
            elif T < tc[k] and not st[i] & 1:
                st[i] = (st[i] & ~3) | 1 | 256
                frozen += 1
        temp[i] = T
    return e, temp, st, melted, frozen


def test_temperature_and_phase_change_follow_the_formulas():
    """Type 1 has Tc = 1 and L = 0.5, type 2 only Tc = 2, type 3 no phase change; cases below, at and
    above Tc, inside the latent band (T pinned at Tc), NO_INTEGRATION (untouched), with m cv != 1.
    T == Tc changes nothing: measured on LAMMPS 22Jul2025u4 (a fluid atom with e/(m cv) = Tc, and one
    inside the latent band, stay fluid for 2 steps; a solid with T above Tc melts at step 1)."""
    from pshell.kernels.sph import thermal as kt
    cv = np.array([0.0, 1.5, 2.0, 1.0])
    tc = np.array([0.0, 1.0, 2.0, 0.0])
    lat = np.array([0.0, 0.5, 0.0, 0.0])
    has_tc = np.array([0, 1, 1, 0], dtype=np.int32)
    has_l = np.array([0, 1, 0, 0], dtype=np.int32)
    # e chosen for T = e/(m cv): below Tc, exactly Tc, inside the band, above it; solid and fluid
    m = np.array([1.0, 2.0, 1.0, 2.0, 1.0, 1.0, 2.0, 1.0, 1.0, 3.0])
    t = np.array([1, 1, 1, 1, 1, 2, 2, 2, 3, 1], dtype=np.int32)
    e = np.array([1.0, 3.0, 1.9, 4.0, 2.4, 2.0, 8.0, 5.0, 7.0, 9.0])
    st = np.array([0, 1, 1, 5, 16, 1, 0, 1, 0, 1 | 128], dtype=np.int32)
    hf = np.array([0.1, 0.0, 0.2, -0.3, 0.5, 2.0, 0.0, -0.4, 1.0, 5.0])
    args = dict(cv=cv, tc=tc, latent=lat, has_tc=has_tc, has_l=has_l)
    counts = np.zeros(2, dtype=np.int64)
    got_e, got_t, got_st = e.copy(), np.full(len(e), -7.0), st.copy()
    total = kt.integrate_phase(esph=got_e, heatflow=hf, mass=m, atype=t, status=got_st, n=len(e), dtf=0.05,
                               temperature=got_t, counts=counts, **args)
    ref_e, ref_t, ref_st, melted, frozen = reference_post_integrate(e, hf, m, t, st, 0.05, cv, tc, lat, has_tc, has_l)
    assert np.array_equal(got_e, ref_e)
    assert np.array_equal(got_t[:-1], ref_t[:-1]) and got_t[-1] == -7.0      # NO_INTEGRATION: T not touched
    assert np.array_equal(got_st, ref_st)
    assert (counts[0], counts[1], total) == (melted, frozen, melted + frozen)
    # the cases really cover: a melt, a freeze, a latent-band atom pinned at Tc, T == Tc unchanged
    assert melted >= 1 and frozen >= 1
    assert got_t[1] == 1.0 and got_st[1] == 1          # e/m/cv = 1.0 == Tc: stays solid
    assert got_t[3] == 1.0 and got_st[3] == 5          # in the latent band: T = Tc, stays solid
    # pre_force's temperature (no integration, no phase change) agrees with the same formula
    temp = np.zeros(len(e))
    kt.temperature(esph=ref_e, mass=m, atype=t, n=len(e), temperature=temp, **args)
    for i in range(len(e)):
        k = t[i]
        T = ref_e[i] / (m[i] * cv[k])
        if has_tc[k] and has_l[k] and T > tc[k]:
            T = max(tc[k], (ref_e[i] / m[i] - lat[k]) / cv[k])
        assert temp[i] == T


# ---- conduction of a bar ------------------------------------------------------------------------------------
def reference_bar(x, types, mass, e0, kappa, cv, rho0, h, dt, nsteps):
    """The energy equation of RHEO_SPEC 3.12 on atoms at rest with rho = rho0 = 1: heatflow from the
    conduction sum over all pairs within h (quintic W'), times m_i cv_i (decision P2: de = m cv dT),
    e += dt/2 heatflow in post_integrate and final_integrate, T = e/(m cv) before each force evaluation."""
    n = len(x)
    e = e0.copy()

    def heatflow():
        T = e / (mass * cv[types])
        hf = np.zeros(n)
        alpha = kappa[types] / (rho0 * cv[types])
        for i in range(n):
            for j in range(n):
                d = x[i] - x[j]
                r = math.sqrt(d @ d)
                if i == j or r >= h:
                    continue
                _, wp = w_wp(QUINTIC, r, h, 2)
                dw = d * (wp / r)
                q = 2.0 * 0.5 * (alpha[i] + alpha[j]) * (T[i] - T[j]) / (r * r)
                hf[i] += (d @ dw) * q * (mass[j] / 1.0) * (mass[i] * cv[types[i]])
        return hf

    hf = heatflow()
    for _ in range(nsteps):
        e += 0.5 * dt * hf
        hf = heatflow()
        e += 0.5 * dt * hf
    return e, hf


def test_bar_conduction_matches_the_formula(rundir):
    """12 solid atoms in a row (spacing 1, h = 3: neighbours at 1 and 2), two types with different
    mass, kappa and cv, a hot left half: energies after 5 steps against the reference sum.  m cv is
    1.5 and 3 here, so the fix warns that LAMMPS's energies would differ (decision P2).
    Tolerance 1e-13 relative: the sums are the same terms in another order (round-off ~1e-16 per
    step)."""
    n = 12
    sets = "\n".join(f"set atom {k + 1} sph/e {2.0 if k < 4 else 0.25 * k}" for k in range(n))
    text = bar(n) + "set group all rheo/status 1\n" + sets + "\n" + SOLVER + THERMAL + "timestep 0.2\nrun 5\n"
    s = run_deck("in.bar", {}, text=text)
    e = s.sim.particles
    tags = COMM.allgather(e.tag[:e.nlocal].copy())
    es = COMM.allgather(e.esph[:e.nlocal].copy())
    hfs = COMM.allgather(e.heatflow[:e.nlocal].copy())
    order = np.argsort(np.concatenate(tags))
    got_e, got_hf = np.concatenate(es)[order], np.concatenate(hfs)[order]
    x = np.array([[k * 1.0, 0.0, 0.0] for k in range(n)])
    types = np.array([1 if k < n // 2 else 2 for k in range(n)])
    mass = np.array([1.0 if k < n // 2 else 2.0 for k in range(n)])
    e0 = np.array([2.0 if k < 4 else 0.25 * k for k in range(n)])
    ref_e, ref_hf = reference_bar(x, types, mass, e0, np.array([0, 0.3, 0.1]), np.array([0, 1.5, 1.5]), 1.0, 3.0,
                                  0.2, 5)
    assert np.max(np.abs(got_e - ref_e)) <= 1e-13 * np.max(np.abs(ref_e))
    assert np.max(np.abs(got_hf - ref_hf)) <= 1e-13 * np.max(np.abs(ref_hf))
    assert np.max(np.abs(got_e - e0)) > 1e-3           # heat did flow
    assert any("decision P2" in w for w in s.out.warnings)


# ---- add/heat ------------------------------------------------------------------------------------------------
def reference_add_heat(e0, mass, cv, mode, value, pref, nsteps, dt, overwrite_base=None):
    """Atoms too far apart to conduct: heatflow is only add/heat's (absent at set-up, RHEO_SPEC 2.2),
    T = e/(m cv) from the last pre_force."""
    e = e0.copy()
    hf = np.zeros(len(e))
    for _ in range(nsteps):
        e += 0.5 * dt * hf
        T = e / (mass * cv)
        v = value(e) if callable(value) else value
        if mode == "constant":
            hf = np.full(len(e), 1.0) * v
        elif mode == "linear":
            hf = pref * (v - T)
        else:
            hf = pref * (np.power(v, 4.0) - np.power(T, 4.0))
        e += 0.5 * dt * hf
    return e


ADD_HEAT = {
    "constant": ("constant 0.7", "constant", 0.7, 0.0, ""),
    "linear": ("linear 1.1 0.5", "linear", 1.1, 0.5, ""),
    "quartic": ("quartic 1.3 0.2", "quartic", 1.3, 0.2, ""),
    "linear overwrite": ("linear 1.1 0.5 overwrite yes", "linear", 1.1, 0.5, ""),
    "equal variable": ("constant v_q", "constant", 0.35, 0.0, "variable q equal 0.7*0.5\n"),
    "atom variable": ("linear v_tt 0.5", "linear", None, 0.5, "variable tt atom 1.0+0.1*x\n"),
}


@pytest.mark.parametrize("case", sorted(ADD_HEAT))
def test_add_heat_modes(case, rundir):
    """4 atoms 10 apart (no conduction: h = 3), energies 0.2, 0.6, 1.0, 1.4: 6 steps of add/heat on all."""
    args, mode, value, pref, var = ADD_HEAT[case]
    n, spacing = 4, 10.0
    sets = "\n".join(f"set atom {k + 1} sph/e {0.2 + 0.4 * k}" for k in range(n))
    text = (bar(n, spacing) + "set group all rheo/status 1\n" + sets + "\n" + SOLVER + THERMAL + var
            + f"fix 5 all add/heat {args}\ntimestep 0.1\nrun 6\n")
    s = run_deck("in.heat", {}, text=text)
    p = s.sim.particles
    got = dict(zip(np.concatenate(COMM.allgather(p.tag[:p.nlocal].copy())).tolist(),
                   np.concatenate(COMM.allgather(p.esph[:p.nlocal].copy())).tolist()))
    got = np.array([got[k + 1] for k in range(n)])
    mass = np.array([1.0, 1.0, 2.0, 2.0])
    x = spacing * np.arange(n)
    v = (1.0 + 0.1 * x) if value is None else value
    ref = reference_add_heat(0.2 + 0.4 * np.arange(n), mass, 1.5, mode, v, pref, 6, 0.1)
    # the same operations in the same order, vectorised: equal to round-off of one or two ulps
    assert np.allclose(got, ref, rtol=1e-14, atol=0), (got, ref)


def test_add_heat_overwrite_pins_energy_and_follows_a_dynamic_group(rundir):
    """constant 0 overwrite yes on a group cancels the conduction (the oxidation deck's floor), and a
    dynamic group (x > 4.5, evaluated every step) receives the heat of its add/heat."""
    n = 6
    sets = "\n".join(f"set atom {k + 1} sph/e {1.0 if k < 2 else 0.0}" for k in range(n))
    text = (bar(n) + "set group all rheo/status 1\n" + sets + "\n" + SOLVER + THERMAL
            + "group left id 1 2\nvariable right atom x>4.5\ngroup hot dynamic all var right every 1\n"
            + "fix 5 left add/heat constant 0 overwrite yes\nfix 6 hot add/heat constant 0.25\n"
            + "timestep 0.1\nrun 8\n")
    s = run_deck("in.pin", {}, text=text)
    p = s.sim.particles
    e = dict(zip(np.concatenate(COMM.allgather(p.tag[:p.nlocal].copy())).tolist(),
                 np.concatenate(COMM.allgather(p.esph[:p.nlocal].copy())).tolist()))
    hf = dict(zip(np.concatenate(COMM.allgather(p.tag[:p.nlocal].copy())).tolist(),
                  np.concatenate(COMM.allgather(p.heatflow[:p.nlocal].copy())).tolist()))
    # the pinned atoms lose only the set-up step's conduction (add/heat has no set-up pass), half a step
    assert e[1] != 1.0 and hf[1] == 0.0 and hf[2] == 0.0
    e1_after_first = e[1]
    assert e[3] > 0.0                                  # atom 3 was heated by conduction from the pinned ones
    assert hf[6] > 0.2                                 # atom 6 (x = 5) gets 0.25 plus conduction
    s2 = run_deck("in.pin2", {}, text=text.replace("run 8", "run 16"))
    p2 = s2.sim.particles
    e2 = dict(zip(np.concatenate(COMM.allgather(p2.tag[:p2.nlocal].copy())).tolist(),
                  np.concatenate(COMM.allgather(p2.esph[:p2.nlocal].copy())).tolist()))
    assert e2[1] == e1_after_first                     # pinned: no change after the first step


# ---- freezing makes react bonds, melting removes them -----------------------------------------------------------
REACT = """dimension 2
units lj
atom_style hybrid rheo/thermal bond
boundary f f p
comm_modify vel yes
newton off
special_bonds lj 0 1 1 coul 1 1 1
region box block -3 7 -3 7 -0.01 0.01 units box
create_box 1 box bond/types 1 extra/bond/per/atom 12 extra/special/per/atom 50
lattice sq 1.0
region block block -0.5 3.5 -0.5 3.5 EDGE EDGE units box
create_atoms 1 region block
mass 1 1.0
set group all sph/e 0.5
pair_style rheo 3.0
pair_coeff * *
bond_style bpm/spring
bond_coeff 1 1.0 1.0 0.0
{prebond}
fix 1 all rheo 3.0 quintic 0 thermal
fix 2 all rheo/viscosity * constant 0.1
fix 3 all rheo/pressure * linear
fix 4 all rheo/thermal conductivity * constant 0.01 specific/heat * constant 1 Tfreeze * constant 1 react 1.5 1
timestep 0.1
"""


# compute nbond/atom of LAMMPS 22Jul2025u4 after the melt of atom 6 (the test's deck, run 1, set, run 1)
LAMMPS_NBOND = {1: 2, 2: 4, 3: 4, 4: 3, 5: 4, 6: 0, 7: 7, 8: 5, 9: 4, 10: 7, 11: 7, 12: 5, 13: 3, 14: 5, 15: 5,
                16: 3}


def sq_pairs(coords, cut):
    return {(a + 1, b + 1) for a in range(len(coords)) for b in range(a + 1, len(coords))
            if np.linalg.norm(coords[a] - coords[b]) <= cut}


def bond_set(sim):
    b = sim.bonds
    rows = COMM.allgather(np.stack((b.tag1[:b.n], b.tag2[:b.n], b.btype[:b.n]), axis=1).copy())
    return {(int(t1), int(t2)) for t1, t2, bt in np.concatenate(rows) if bt == 1}


def test_freezing_bonds_solid_pairs_and_melting_removes_them(rundir):
    """16 fluid atoms at rest on a square lattice (no forces: rho = rho0, v = 0) with T = 0.5 < Tc = 1
    freeze at step 1: bonds of type 1 join every pair within 1.5 (nearest and diagonal neighbours), except
    the pair already bonded by create_bonds (both ends hold a type-1 bond, so neither is FREEZING any
    more).  Raising one atom's energy above Tc melts it on the next step and deletes its bonds; a
    neighbour rebuild follows each change.  Under --check (the bond bookkeeping of every step).
    LAMMPS 22Jul2025u4 on the same deck (measured): 42 bonds after step 1, 34 after the melt, with the
    bonds per atom of LAMMPS_NBOND."""
    s = session(check=True)
    s.run_text(REACT.format(prebond="create_bonds single/bond 1 1 2"), "in.react")
    sim = s.sim
    xy = {int(t): xx[:2] for t, xx in zip(np.concatenate(COMM.allgather(sim.particles.tag[:sim.particles.nlocal])),
                                           np.concatenate(COMM.allgather(sim.particles.x[:sim.particles.nlocal])))}
    coords = np.array([xy[k] for k in sorted(xy)])
    assert len(coords) == 16
    assert bond_set(sim) == {(1, 2)}
    builds = sim.nbuilds
    s.run_text("run 1", "in.react")
    expected = sq_pairs(coords, 1.5)
    assert len(expected) == 12 + 12 + 18
    assert bond_set(sim) == expected                  # (1, 2) once: no second bond for the pre-bonded pair
    assert sim.nbuilds > builds
    status = np.concatenate(COMM.allgather(sim.particles.status[:sim.particles.nlocal]))
    assert np.all(status & 1)
    # melt atom 6 (interior: 8 neighbours within 1.5)
    s.run_text("set atom 6 sph/e 5.0\nrun 1", "in.react")
    assert bond_set(sim) == {pr for pr in expected if 6 not in pr}
    counts = bonds_per_atom(sim)
    assert {t: int(counts[t]) for t in LAMMPS_NBOND} == LAMMPS_NBOND
    fix = sim.fix_by_id("4")
    assert (fix.melted, fix.frozen) == (1, 16)
    s.close()


# ---- restart in the middle of melting -------------------------------------------------------------------------
MELT = REACT.format(prebond="").replace("conductivity * constant 0.01", "conductivity * constant 1.0") + """\
region hot block EDGE 0.5 EDGE EDGE EDGE EDGE units box
group hot region hot
fix 5 hot add/heat constant 2.0
fix 6 all gravity 1e-3 vector 0 -1 0
fix 7 all enforce2d
"""
MELT_FIXES = MELT[MELT.index("fix 1 all rheo"):].replace("timestep 0.1\n", "")
MELT_FIXES = "\n".join(line for line in MELT_FIXES.splitlines() if not line.startswith(("set", "region", "group")))
MELT_FIELDS = ("tag", "x", "v", "f", "rho", "status", "esph", "temperature", "heatflow")


def melt_state(s):
    p = s.sim.particles
    rows = s.sim.par.allgather_rows(p.pack(np.arange(p.nlocal)))
    return rows[np.argsort(rows["tag"])]


def test_restart_in_the_middle_of_melting_continues_bitwise(rundir):
    """A solid square heated on its left column (add/heat), melting column by column: run 24 equals
    run 12, write_restart, read_restart with the fixes re-issued, run 12 -- every field and bond."""
    one = run_deck("one.in", {}, text=MELT + "run 24\n")
    first = run_deck("a.in", {}, text=MELT + "run 12\nwrite_restart melt.h5\n")
    assert 0 < first.sim.fix_by_id("4").melted < 16           # some melted, some still solid
    two = run_deck("b.in", {}, text="read_restart melt.h5\n" + MELT_FIXES + "\nrun 12\n")
    assert one.sim.fix_by_id("4").melted > first.sim.fix_by_id("4").melted
    a, b = melt_state(one), melt_state(two)
    for name in MELT_FIELDS:
        assert np.array_equal(a[name], b[name]), f"{name} differs after the restart"
    assert bond_set(one.sim) == bond_set(two.sim)


# ---- the official decks against LAMMPS --------------------------------------------------------------------------
def official(example, deck):
    with open(os.path.join(RHEO_REF, example, deck)) as fh:
        return "\n".join(line for line in fh.read().splitlines() if not line.strip().startswith("run"))


def compare_with_lammps(sim, cols, rows, step, what, names):
    """x, v to 1e-12 of their largest magnitude, rho and energy to 1e-12 relative, status identical
    (LAYER read as BULK where ``layer_as_bulk``; see test_rheo_styles.py) -- rank 0 checks."""
    got = {name: sim.gather(name) for name in ("id", "x", "v", "rho", "esph", "temperature", "status")}
    if COMM.rank != 0:
        return
    rows = rows[np.argsort(rows[:, cols.index("id")])]
    assert np.array_equal(got["id"], rows[:, cols.index("id")].astype(np.int64)), f"{what}: atom IDs differ"
    for name, keys in (("x", ("x", "y")), ("v", ("vx", "vy"))):
        ref = rows[:, [cols.index(k) for k in keys]]
        scale = max(np.max(np.abs(ref)), 1e-300)
        err = np.max(np.abs(got[name][:, :2] - ref)) / scale
        assert err < 1e-12, f"{what} step {step}: {name} differs from LAMMPS by {err:.2e} of its largest value"
    for name, key in (("rho", names["rho"]), ("esph", names["energy"]), ("temperature", names["temperature"])):
        ref = rows[:, cols.index(key)]
        err = np.max(np.abs(got[name] - ref)) / max(np.max(np.abs(ref)), 1e-300)
        assert err < 1e-12, f"{what} step {step}: {name} differs from LAMMPS by {err:.2e} relative"
    ours, theirs = got["status"], rows[:, cols.index(names["status"])].astype(np.int64)
    if names.get("layer_as_bulk"):
        ours = np.where(ours & 8, (ours & ~8) | 4, ours)
        theirs = np.where(theirs & 8, (theirs & ~8) | 4, theirs)
    diff = np.flatnonzero(ours != theirs)
    assert len(diff) == 0, (f"{what} step {step}: status of {len(diff)} atoms differs, first id "
                            f"{int(got['id'][diff[0]])}: {ours[diff[0]]} vs LAMMPS {theirs[diff[0]]}")


REF_NAMES = {"rho": "rho", "energy": "energy", "temperature": "temperature", "status": "status"}


def bonds_per_atom(sim):
    """{tag: number of live bonds} over all ranks (rank 0 uses it)."""
    b = sim.bonds
    live = b.btype[:b.n] > 0
    ends = np.concatenate(COMM.allgather(np.concatenate((b.tag1[:b.n][live], b.tag2[:b.n][live]))))
    return np.bincount(ends, minlength=sim.maxtag + 1)


def test_oxidation_deck_matches_lammps_until_the_first_solid_ended_shell_bond(rundir):
    """The official oxidation deck, unchanged (run line dropped), against LAMMPS's 1-rank dumps at steps
    1 and 10 (tests/data/lammps_shared) and 69 (tests/data/rheo_thermal): x, v, rho, energy, T, status
    and (step 69) the bonds of every atom.  Measured: <= 3e-16 relative through step 69, where the first
    two bar atoms melt and lose their 4 bpm/spring bonds, as in LAMMPS.  At step 70 oxidation makes
    pending shell bonds between those melted atoms and the solid bar: LAMMPS deletes such a bond at its
    first force call, pshell keeps it (decision P12), so the atoms are NO_SHIFT in pshell only (status
    differs at step 70) and their positions differ from step 71 on (2e-9 relative).  With that deletion
    applied, pshell agreed with LAMMPS to 2e-16 on every step to 100, the later melting and bond
    deletions included (measured with a local change of bond rheo/shell, not kept)."""
    ref = {step: (cols, rows) for step, cols, rows in
           read_dump(os.path.join(RHEO_REF, "oxidation", "ref.np1.dump.gz"))}
    ref.update({step: (cols, rows) for step, cols, rows in
                read_dump(os.path.join(THERMAL_REF, "oxidation.step69.dump.gz"))})
    sim = Simulation.from_text(official("oxidation", "in.rheo.oxidation.short"), log="none", screen=False)
    done = 0
    for step in (1, 10, 69):
        sim.run(step - done)
        done = step
        cols, rows = ref[step]
        compare_with_lammps(sim, cols, rows, step, "oxidation", REF_NAMES)
    counts = bonds_per_atom(sim.engine)
    assert sim.engine.fix_by_id("4").melted == 2
    sim.close()
    if COMM.rank == 0:
        rows = rows[np.argsort(rows[:, 0])]
        assert np.array_equal(counts[rows[:, 0].astype(int)], rows[:, cols.index("nbond")].astype(int))


def test_oxidation_deck_in_lammps_mode_matches_lammps_at_step_100(rundir):
    """The same deck with one word added, ``solid/pending delete`` on the rheo/shell sub-style (LAMMPS's
    deletion of pending bonds with a solid end, issue 13 Deliver 5): it then agrees with LAMMPS's dump
    at step 100 as well, past the step-70 divergence of pshell's default, with the same bonds per atom
    wherever LAMMPS's dump gives them (tolerances of compare_with_lammps)."""
    deck = official("oxidation", "in.rheo.oxidation.short")
    assert "rheo/shell t/form 100" in deck
    deck = deck.replace("rheo/shell t/form 100", "rheo/shell t/form 100 solid/pending delete")
    ref = {step: (cols, rows) for step, cols, rows in
           read_dump(os.path.join(RHEO_REF, "oxidation", "ref.np1.dump.gz"))}
    sim = Simulation.from_text(deck, log="none", screen=False)
    sim.run(100)
    cols, rows = ref[100]
    compare_with_lammps(sim, cols, rows, 100, "oxidation (solid/pending delete)", REF_NAMES)
    counts = bonds_per_atom(sim.engine)
    sim.close()
    if COMM.rank == 0 and "nbond" in cols:
        rows = rows[np.argsort(rows[:, 0])]
        assert np.array_equal(counts[rows[:, 0].astype(int)], rows[:, cols.index("nbond")].astype(int))


def test_ice_cubes_deck_matches_lammps_after_1_10_100_steps(rundir):
    """ice-cubes (rheo/thermal with react, a deposited frozen cube whose molecule bonds keep it from
    making react bonds): LAMMPS's dumps at steps 1, 10 and 100 (the first deposit is at step 1).
    Measured: x 3e-21, v 3e-17 relative, energy exact; the status word identical once LAYER is read as
    BULK (LAMMPS's binary marks LAYER from one side of each pair only, see test_rheo_styles.py)."""
    if COMM.rank == 0:                                 # the deck reads square.mol beside it
        shutil.copy(os.path.join(RHEO_REF, "ice-cubes", "square.mol"), ".")
    COMM.Barrier()
    sim = Simulation.from_text(official("ice-cubes", "in.rheo.ice.cubes.short"), log="none", screen=False)
    ref = {step: (cols, rows) for step, cols, rows in read_dump(os.path.join(RHEO_REF, "ice-cubes", "ref.np1.dump.gz"))}
    done = 0
    for step in (1, 10, 100):
        sim.run(step - done)
        done = step
        cols, rows = ref[step]
        compare_with_lammps(sim, cols, rows, step, "ice-cubes", dict(REF_NAMES, layer_as_bulk=True))
    assert sim.engine.fix_by_id("4").frozen == 100     # the deposited cube froze, no liquid atom did
    sim.close()


# ---- a scene without thermal pays nothing for it --------------------------------------------------------------
@pytest.mark.skipif(COMM.size > 1, reason="runs its own interpreter; serial suite")
def test_fluid_scene_without_thermal_does_not_import_the_thermal_kernels(rundir):
    """The thermal kernels are imported (and compiled) only when a fix rheo/thermal is set up."""
    import subprocess
    import sys
    deck = bar(style="rheo") + SOLVER.replace(" thermal", "") + "run 1\n"
    with open("in.plain", "w") as fh:
        fh.write(deck)
    code = ("import sys; from pshell import Simulation; Simulation.from_file('in.plain', log='none', screen=False); "
            "print('pshell.kernels.sph.thermal' in sys.modules, 'pshell.kernels.sph.pair_rheo' in sys.modules)")
    env = dict(os.environ, PYTHONPATH=os.path.dirname(HERE))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["False", "True"]


def test_compute_cv_and_thermal_properties(rundir):
    """compute rheo/property/atom cv gives the type's specific heat, temperature e/(m cv)."""
    text = (bar(4, 10.0) + "set group all rheo/status 1\nset group all sph/e 0.9\n" + SOLVER
            + "fix 4 all rheo/thermal conductivity * constant 0.1 specific/heat 1 constant 1.5 specific/heat 2 "
              "constant 0.5\ncompute p all rheo/property/atom cv temperature energy\nrun 0\n")
    s = run_deck("in.cv", {}, text=text)
    vals = s.sim.computes["p"].peratom(s.sim)
    types = s.sim.particles.type[:s.sim.particles.nlocal]
    mass = np.where(types == 1, 1.0, 2.0)
    cv = np.where(types == 1, 1.5, 0.5)
    assert np.array_equal(vals[:, 0], cv)
    assert np.array_equal(vals[:, 1], 0.9 / (mass * cv))
    assert np.array_equal(vals[:, 2], np.full(len(types), 0.9))


def test_oxidation_deck_step_order_is_lammps_order(rundir):
    """RHEO_SPEC 2.1 for the oxidation deck: rheo/thermal after fix rheo in initial_integrate,
    post_integrate (after the dynamic group's fix, before oxidation), pre_force (after the pressure)
    and final_integrate; the two add/heat fixes in post_force in deck order."""
    sim = Simulation.from_text(official("oxidation", "in.rheo.oxidation.short") + "\nrun 0\n", log="none",
                               screen=False)
    passes = {line.split()[1]: line for line in sim.engine.passes.describe()}
    sim.close()
    assert passes["initial_integrate"].endswith("fix 1 rheo, fix 4 rheo/thermal")
    assert passes["post_integrate"].endswith("fix GROUP_surf GROUP, fix 4 rheo/thermal, fix 5 rheo/oxidation")
    assert passes["pre_force"].endswith("fix 1 rheo, fix 2 rheo/viscosity, fix 3 rheo/pressure, fix 4 rheo/thermal")
    assert "fix 8 setforce, fix 9 add/heat, fix 10 add/heat, fix 11 enforce2d" in passes["post_force"]
    assert passes["final_integrate"].endswith("fix 1 rheo, fix 4 rheo/thermal")


def test_melting_scene_agrees_on_one_rank_and_on_all(rundir):
    """The melting square (react bonds, add/heat, conduction, gravity) on every rank of the run and on
    rank 0 alone: the same melted atoms, statuses and bonds; x, v and energy to 1e-12 of their
    largest value (the pair sums are the same terms in an order that depends on the decomposition,
    decision P13: round-off).  Serially the two runs are the same computation, bitwise."""
    world = run_deck("w.in", {}, text=MELT + "run 30\n")
    a = melt_state(world)
    bonds_world = bond_set(world.sim)
    if COMM.rank != 0:
        return
    alone = Session(Parallel(MPI.COMM_SELF), logfile="none", echo="none", screen=False)
    alone.run_text(MELT + "run 30\n", "alone.in")
    p = alone.sim.particles
    b = p.pack(np.arange(p.nlocal))
    b = b[np.argsort(b["tag"])]
    bt = alone.sim.bonds
    bonds_alone = {(int(t1), int(t2)) for t1, t2, ty in zip(bt.tag1[:bt.n], bt.tag2[:bt.n], bt.btype[:bt.n])
                   if ty == 1}
    alone.close()
    assert np.array_equal(a["status"], b["status"]) and bonds_alone == bonds_world
    assert 0 < world.sim.fix_by_id("4").melted < 16
    for name in ("x", "v", "esph"):
        scale = np.max(np.abs(b[name]))
        assert np.max(np.abs(a[name] - b[name])) <= 1e-12 * scale, name
    if COMM.size == 1:
        for name in MELT_FIELDS:
            assert np.array_equal(a[name], b[name]), name


def test_thermal_fluid_with_shifting_matches_lammps(rundir):
    """tests/data/rheo_thermal/in.thermal2d (README there): a periodic fluid with shifting (the
    energy's shifting term), freezing, latent heat and quartic add/heat, against LAMMPS after 40 steps:
    x (modulo the periodic box: the two codes wrap at different rebuilds), v to 1e-12 of the largest
    value, energy, temperature and rho to 1e-12 relative (pair order differs, P13), phase and status
    identical.  2D, because the SPH gradient fields are declared per process with the dimension in
    their shape, so a 3D SPH scene fails in a process that ran a 2D one (a 3D run of the same scene
    agreed with LAMMPS to 5e-16, measured in its own process).  Measured: x 1e-18 of the box, v 3.5e-16,
    energy 1.7e-16, T 1.8e-16, rho 1.1e-16 (1 rank; 2 ranks: energy and T exact)."""
    with open(os.path.join(THERMAL_REF, "in.thermal2d")) as fh:
        text = "\n".join(line for line in fh.read().splitlines() if not line.startswith("write_dump"))
    sim = Simulation.from_text(text, log="none", screen=False)
    (_, cols, rows), = read_dump(os.path.join(THERMAL_REF, "thermal2d.step40.dump.gz"))
    got = {name: sim.gather(name) for name in ("id", "x", "v", "rho", "esph", "temperature", "status")}
    sim.close()
    if COMM.rank != 0:
        return
    assert np.array_equal(got["id"], rows[:, 0].astype(np.int64))
    d = got["x"][:, :2] - rows[:, [cols.index(k) for k in ("x", "y")]]
    d -= 10.0 * np.round(d / 10.0)
    assert np.max(np.abs(d)) < 1e-12 * 10.0
    ref_v = rows[:, [cols.index(k) for k in ("vx", "vy")]]
    assert np.max(np.abs(got["v"][:, :2] - ref_v)) < 1e-12 * np.max(np.abs(ref_v))
    for name, key in (("esph", "energy"), ("temperature", "temperature"), ("rho", "rho")):
        ref = rows[:, cols.index(key)]
        assert np.max(np.abs(got[name] - ref)) < 1e-12 * np.max(np.abs(ref)), name
    assert np.array_equal(got["status"], rows[:, cols.index("status")].astype(np.int64))
    phase = rows[:, cols.index("phase")]
    assert 0 < np.count_nonzero(phase) < len(phase)           # some froze, the rest is fluid
