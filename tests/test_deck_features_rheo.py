"""Deck commands of LAMMPS's fluid examples (examples/rheo) against LAMMPS's own numbers.

Atoms: tests/data/deck_features_rheo/refs.npz holds LAMMPS 22 Jul 2025 update 4's atoms (1 rank, by
ID) for the scenes of cases.py there (the geometry of the taylor-green, poiseuille, dam-break and
balloon decks, plus displacements in lattice units, unions and intersections); made by make_refs.py.
pshell must give the same IDs and types at every rank count (under ``--with-mpi`` at 2 ranks too)
and the same positions bit for bit: lattice points, the RanPark displacements of
``displace_atoms random`` and the periodic remap are all exact arithmetic of LAMMPS's.
"""

import importlib.util
import os

import numpy as np
import pytest
from mpi4py import MPI

from pshell.errors import PshellError
from pshell.parallel.comm import Parallel
from pshell.session import Session

COMM = MPI.COMM_WORLD
DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "deck_features_rheo")
_spec = importlib.util.spec_from_file_location("deck_features_cases", os.path.join(DATA, "cases.py"))
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)
REFS = np.load(os.path.join(DATA, "refs.npz"))


def session(text):
    s = Session(Parallel(COMM), logfile="none", echo="none", screen=False)
    s.run_text(text, "deck.in")
    return s


def atoms_by_tag(sim):
    """(N, 5) rows id, type, x, y, z of all atoms sorted by ID (gathered on every rank)."""
    p = sim.particles
    n = p.nlocal
    rows = np.column_stack([p.tag[:n], p.type[:n], p.x[:n]]).astype(float)
    rows = np.concatenate(COMM.allgather(rows))
    return rows[np.argsort(rows[:, 0])]


@pytest.mark.parametrize("scene", list(cases.SCENES))
def test_atoms_match_lammps_by_id(scene):
    s = session(cases.SCENES[scene])
    got = atoms_by_tag(s.sim)
    ref = REFS[scene]
    assert got.shape == ref.shape
    np.testing.assert_array_equal(got[:, :2], ref[:, :2])          # IDs and types
    np.testing.assert_array_equal(got[:, 2:], ref[:, 2:])          # positions, bit for bit


HEADER_2D = """dimension 2
units lj
boundary p p p
lattice sq 1.0
region box block 0 6 0 6 -0.5 0.5
create_box 1 box
create_atoms 1 box
mass 1 1.0
"""

# name: (deck line after HEADER_2D, command named in the message, fragment of the message)
BAD = {
    "random_seed_zero": ("displace_atoms all random 0.1 0.1 0 0", "displace_atoms", "1..2147483646"),
    "random_seed_missing": ("displace_atoms all random 0.1 0.1 0", "displace_atoms", "expected 4 values"),
    "random_seed_not_integer": ("displace_atoms all random 0.1 0.1 0 1.5", "displace_atoms", "integer"),
    "random_dz_in_2d": ("displace_atoms all random 0.1 0.1 0.1 5", "displace_atoms", "needs dz = 0"),
    "random_bad_units": ("displace_atoms all random 0.1 0.1 0 5 units cell", "displace_atoms", "units box"),
    "random_bad_number": ("displace_atoms all random 0.1 abc 0 5", "displace_atoms", "displacement dy"),
    "displace_ramp": ("displace_atoms all ramp x 0 1 y 0 1", "displace_atoms", "pshell does not implement"),
    "displace_bad_style": ("displace_atoms all shake 1 1 1", "displace_atoms", "expected style move or random"),
    "displace_unknown_group": ("displace_atoms nogroup random 0.1 0.1 0 5", "displace_atoms", "nogroup"),
    "union_one_region": ("region u union 1 box", "region", "integer >= 2"),
    "union_missing_region": ("region u union 2 box nothere", "region", "'nothere' does not exist"),
    "union_too_few_ids": ("region u union 3 box box", "region", "expected 3 region IDs"),
    "intersect_bad_side": ("region u intersect 2 box box side up", "region", "in or out"),
    "intersect_open": ("region u intersect 2 box box open 1", "region", "not allowed"),
    "open_sphere": ("region s sphere 1 1 0 1 open 1", "region", "block or cylinder"),
    "open_face_7": ("region b block 1 2 1 2 INF INF open 7", "region", "open face 1..6"),
    "open_cylinder_face_4": ("region c cylinder z 1 1 1 INF INF open 4", "region", "open face 1..3"),
    "create_atoms_open": ("region b block 1 2 1 2 INF INF open 2\ncreate_atoms 1 region b", "create_atoms",
                          "open face"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_values_give_one_line_errors(name):
    line, command, fragment = BAD[name]
    with pytest.raises(PshellError) as err:
        session(HEADER_2D + line + "\n")
    message = str(err.value)
    lineno = HEADER_2D.count("\n") + line.count("\n") + 1
    assert "\n" not in message
    assert message.startswith(f"deck.in:{lineno}: {command}"), message
    assert fragment in message, message


def test_open_region_matches_every_atom_as_lammps():
    """LAMMPS's Region::match returns 1 for a region with an open face, whatever its shape or side
    (the union-sq scene checks this against LAMMPS too)."""
    s = session(HEADER_2D + "region b block 1 2 1 2 INF INF open 2 side out\ngroup g region b\n")
    p = s.sim.particles
    bit = s.sim.groups.bit("g")
    assert int(COMM.allreduce(int(np.count_nonzero(p.mask[:p.nlocal] & bit)))) == 36


def _fix_value(sim, keyword):
    """The global value ``f_ID`` or ``f_ID[k]`` of a fix, not normalised (collective)."""
    name = keyword[2:]
    fid, _, index = name.partition("[")
    return sim.fix_by_id(fid).value(sim, int(index[:-1]) if index else None)


@pytest.mark.parametrize("scene", list(cases.FIX_SCENES))
def test_force_fixes_match_lammps(scene):
    """fix gravity (vector, spherical, chute), addforce (constants, equal- and atom-style variables,
    region, energy) and wall/harmonic (EDGE, lattice units, lo and hi walls) after run 0, and after
    10 nve steps.  Per-atom forces and positions: the same operations in the same fix order as LAMMPS, so they agree to round-off of the
    sin/cos of the libm (1e-15 relative; measured: bitwise).  Global values are sums over atoms in
    another order: 1e-12 relative."""
    deck, keywords = cases.FIX_SCENES[scene]
    s = session(deck + "run 0\n")
    p = s.sim.particles
    n = p.nlocal
    rows = np.concatenate(COMM.allgather(np.column_stack([p.tag[:n], p.f[:n], p.x[:n]])))
    got = rows[np.argsort(rows[:, 0])]
    ref = REFS[scene]
    np.testing.assert_array_equal(got[:, 0], ref[:, 0])
    np.testing.assert_allclose(got[:, 1:4], ref[:, 1:4], rtol=1e-15, atol=1e-18)
    np.testing.assert_allclose(got[:, 4:], ref[:, 4:], rtol=1e-15, atol=1e-15)
    values = [s.sim.thermo.value_of(k) for k in keywords]     # as thermo prints them: lj normalises by N
    np.testing.assert_allclose(values, REFS[scene + "/values"], rtol=1e-12, atol=1e-17)


def test_wall_harmonic_formula_by_hand():
    """One atom at distance delta from a ylo wall: force 2 eps (rc - delta) along +y, energy
    eps (rc - delta)^2, and the wall force f_w[1] = -2 eps (rc - delta) (LAMMPS's side * fwall)."""
    eps, rc, delta = 1.7, 1.25, 0.4
    s = session("""dimension 2
units lj
boundary p f p
region box block 0 10 0 10 -0.5 0.5 units box
create_box 1 box
create_atoms 1 single 5 3.4 0 units box
mass 1 1.0
fix w all wall/harmonic ylo 3.0 %r 1.0 %r units box
run 0
""" % (eps, rc))
    sim = s.sim
    p = sim.particles
    f = COMM.allreduce(p.f[:p.nlocal].sum(axis=0))
    assert f[1] == pytest.approx(2 * eps * (rc - delta), rel=1e-14)
    assert f[0] == 0.0
    assert _fix_value(sim, "f_w") == pytest.approx(eps * (rc - delta) ** 2, rel=1e-14)
    assert _fix_value(sim, "f_w[1]") == pytest.approx(-2 * eps * (rc - delta), rel=1e-14)


def test_wall_harmonic_atom_inside_wall_stops_the_run():
    with pytest.raises(PshellError) as err:
        session(HEADER_2D.replace("boundary p p p", "boundary p f p")
                + "fix w all wall/harmonic ylo 0.5 1.0 1.0 1.0 units box\nrun 0\n")
    assert "is on or inside the ylo wall surface" in str(err.value)


BAD_FIXES = {
    "gravity_no_style": ("fix g all gravity 1e-3", "fix", "expected MAG and a style"),
    "gravity_bad_style": ("fix g all gravity 1e-3 down 0 -1 0", "fix", "chute, spherical or vector"),
    "gravity_vector_count": ("fix g all gravity 1e-3 vector 0 -1", "fix", "expected 3 values"),
    "gravity_zero_vector": ("fix g all gravity 1e-3 vector 0 0 1", "fix", "must not be zero in x, y (2d)"),
    "gravity_atom_variable": ("variable g atom x\nfix g all gravity v_g vector 0 -1 0\nrun 0", "run",
                              "must be equal-style"),
    "gravity_disable": ("fix g all gravity 1e-3 vector 0 -1 0 disable", "fix", "pshell does not implement"),
    "gravity_bad_number": ("fix g all gravity 1e-3 spherical 0 abc", "fix", "expected a number"),
    "addforce_two_values": ("fix a all addforce 1 0", "fix", "expected fx fy fz"),
    "addforce_bad_value": ("fix a all addforce 1 x 0", "fix", "force y"),
    "addforce_every_zero": ("fix a all addforce 1 0 0 every 0", "fix", "every must be >= 1"),
    "addforce_no_region": ("fix a all addforce 1 0 0 region nowhere", "fix", "'nowhere' does not exist"),
    "addforce_energy_constant": ("variable e atom x\nfix a all addforce 1 0 0 energy v_e", "fix",
                                 "energy needs variable force values"),
    "addforce_bad_keyword": ("fix a all addforce 1 0 0 torque 1", "fix", "unknown keyword 'torque'"),
    "addforce_missing_variable": ("fix a all addforce v_nope 0 0\nrun 0", "run", "'nope' does not exist"),
    "wall_no_face": ("fix w all wall/harmonic units box", "fix", "at least one wall"),
    "wall_bad_face": ("fix w all wall/harmonic ymid 0 1 1 1", "fix", "expected a face"),
    "wall_short": ("fix w all wall/harmonic ylo EDGE 1 1", "fix", "expected COORD EPS SIGMA CUTOFF"),
    "wall_periodic": ("fix w all wall/harmonic ylo EDGE 1 1 1", "fix", "needs pbc yes"),
    "wall_z_in_2d": ("fix w all wall/harmonic zlo EDGE 1 1 1 pbc yes", "fix", "no zlo wall in a 2d"),
    "wall_twice": ("fix w all wall/harmonic ylo EDGE 1 1 1 ylo 0 1 1 1 pbc yes", "fix", "given twice"),
    "wall_cutoff": ("fix w all wall/harmonic ylo EDGE 1 1 0 pbc yes", "fix", "cutoff must be > 0"),
    "wall_units": ("fix w all wall/harmonic ylo EDGE 1 1 1 units cell pbc yes", "fix", "units box or lattice"),
}


@pytest.mark.parametrize("name", list(BAD_FIXES))
def test_bad_fix_values_give_one_line_errors(name):
    line, command, fragment = BAD_FIXES[name]
    with pytest.raises(PshellError) as err:
        session(HEADER_2D + line + "\n")
    message = str(err.value)
    lineno = HEADER_2D.count("\n") + line.count("\n") + 1
    assert "\n" not in message
    assert message.startswith(f"deck.in:{lineno}: {command}"), message
    assert fragment in message, message


def test_deck_habits_of_the_fluid_examples():
    """A TAB between words (poiseuille: ``variable<TAB> kappa``), a comment after a command that
    holds an undefined ``${}`` (dam-break: ``... 0.1 #rho/damp ${Dr}``: the comment goes before
    substitution), and ``$()`` immediate expressions in region bounds and masses (dam-break)."""
    s = session(HEADER_2D + "variable\t kappa equal 1.0*2\n"
                "variable mp equal 1.5   # mass per particle\n"
                "mass 1 $(2*v_mp) # ${undefined_in_comment}\n"
                "region r block $(xlo+v_kappa) $(xhi-1.0)\tEDGE EDGE EDGE EDGE units box\n"
                "fix a all addforce 1e-4 0.0 0.0 #every ${Dr}\n")
    sim = s.sim
    assert sim.variables.evaluate("kappa", None) == 2.0
    assert sim.type_mass[1] == 3.0
    assert sim.regions["r"].lo[0] == 2.0 and sim.regions["r"].hi[0] == sim.box.hi[0] - 1.0
    assert sim.fix_by_id("a").every == 1
