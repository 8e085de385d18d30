"""Tests for pshell.geometry: lattice parsing, lattice points, regions.

Expected numbers are computed here independently (closed-form counts and spacings, and a
plain-loop reference of LAMMPS's create_atoms loop for the generation order).
"""

import math

import numpy as np
import pytest

from pshell.geometry.lattice import Lattice
from pshell.geometry.region import Region

SQ3 = math.sqrt(3.0)


def lat(text, units="lj", dimension=3):
    return Lattice.from_args(text.split(), units, dimension)


def reg(text, lattice=None, box_lo=None, box_hi=None, dimension=3):
    rid, *args = text.split()
    return Region.from_args(rid, args, box_lo, box_hi, lattice, dimension)


def min_distance(points):
    d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    return d[np.triu_indices(len(points), 1)].min()


def reference_points(lattice, lo, hi, kmax):
    """LAMMPS's create_atoms loop written out with Python loops over a generous index range;
    cell edges and offsets are taken from the expected closed forms, not from the object."""
    edge = {"sc": (1, 1, 1), "bcc": (1, 1, 1), "fcc": (1, 1, 1), "sq": (1, 1, 1),
            "sq2": (1, 1, 1), "hex": (1, SQ3, 1)}[lattice.style]
    basis = {"sc": [(0, 0, 0)], "bcc": [(0, 0, 0), (0.5, 0.5, 0.5)],
             "fcc": [(0, 0, 0), (0.5, 0.5, 0), (0.5, 0, 0.5), (0, 0.5, 0.5)],
             "sq": [(0, 0, 0)], "sq2": [(0, 0, 0), (0.5, 0.5, 0)],
             "hex": [(0, 0, 0), (0.5, 0.5, 0)]}[lattice.style]
    s = lattice.scale
    off = lattice.spacing() * lattice.origin
    out = []
    krange = range(-kmax, kmax + 1) if lattice.dimension == 3 else [0]
    for k in krange:
        for j in range(-kmax, kmax + 1):
            for i in range(-kmax, kmax + 1):
                for b in basis:
                    p = [(edge[0] * (i + b[0])) * s + off[0],
                         (edge[1] * (j + b[1])) * s + off[1],
                         (edge[2] * (k + b[2])) * s + off[2]]
                    if all(lo[d] <= p[d] < hi[d] for d in range(3)):
                        out.append(p)
    return np.array(out).reshape(-1, 3)


# ---------------------------------------------------------------- lattice: scale and spacing

@pytest.mark.parametrize("style,nbasis", [("sc", 1), ("bcc", 2), ("fcc", 4)])
def test_lj_scale_cubic(style, nbasis):
    rho = 0.8442
    lattice = lat(f"{style} {rho}")
    a = (nbasis / rho) ** (1.0 / 3.0)
    assert lattice.scale == pytest.approx(a, rel=1e-14)
    np.testing.assert_allclose(lattice.a, [a, a, a], rtol=1e-14)
    np.testing.assert_allclose(lattice.spacing(), [a, a, a], rtol=1e-14)
    assert lattice.basis.shape == (nbasis, 3)


@pytest.mark.parametrize("style,nbasis,ycell,nn", [
    ("sq", 1, 1.0, 1.0), ("sq2", 2, 1.0, 1.0 / math.sqrt(2.0)), ("hex", 2, SQ3, 1.0)])
def test_lj_scale_2d(style, nbasis, ycell, nn):
    rho = 0.7
    lattice = lat(f"{style} {rho}", dimension=2)
    a = (nbasis / (ycell * rho)) ** 0.5
    np.testing.assert_allclose(lattice.a, [a, ycell * a, a], rtol=1e-14)
    np.testing.assert_allclose(lattice.spacing(), [a, ycell * a, a], rtol=1e-14)
    # 2d number density of the generated points equals rho*; nearest neighbour is nn * a
    n = 6
    lx, ly = n * a, n * ycell * a
    points = lattice.points_in_box([0, 0, -0.5], [lx, ly, 0.5])
    assert len(points) / (lx * ly) == pytest.approx(rho, rel=1e-12)
    assert min_distance(points) == pytest.approx(nn * a, rel=1e-12)


def test_lj_fcc_density_and_nearest_neighbour():
    lattice = lat("fcc 0.8442")
    a = (4 / 0.8442) ** (1 / 3)
    points = lattice.points_in_box([0, 0, 0], [3 * a, 3 * a, 3 * a])
    assert len(points) / (3 * a) ** 3 == pytest.approx(0.8442, rel=1e-12)
    assert min_distance(points) == pytest.approx(a / math.sqrt(2.0), rel=1e-12)


@pytest.mark.parametrize("units", ["si", "metal", "real"])
def test_non_lj_scale_is_lattice_constant(units):
    lattice = lat("fcc 3.615", units=units)
    assert lattice.scale == 3.615
    np.testing.assert_array_equal(lattice.spacing(), [3.615] * 3)
    hexa = lat("hex 2.0", units=units, dimension=2)
    np.testing.assert_allclose(hexa.spacing(), [2.0, 2.0 * SQ3, 2.0], rtol=1e-15)


def test_spacing_keyword_scales_spacing_not_points():
    lattice = lat("sq 2.0 spacing 1 1.5 1", units="si", dimension=2)
    np.testing.assert_array_equal(lattice.spacing(), [2.0, 3.0, 2.0])
    np.testing.assert_array_equal(lattice.a, [2.0, 2.0, 2.0])
    points = lattice.points_in_box([0, 0, -1], [4, 4, 1])
    assert len(points) == 4
    # in lj units the spacing values multiply the scale computed from rho*
    lj = lat("sc 0.5 spacing 2 2 2")
    np.testing.assert_allclose(lj.spacing(), [2 * 2 ** (1 / 3)] * 3, rtol=1e-14)


def test_lattice_none():
    lattice = lat("none 2.5")
    assert lattice.style == "none"
    np.testing.assert_array_equal(lattice.spacing(), [2.5, 2.5, 2.5])
    assert lattice.basis.shape == (0, 3)
    with pytest.raises(ValueError, match="lattice none: has no lattice points"):
        lattice.points_in_box([0, 0, 0], [1, 1, 1])


# ---------------------------------------------------------------- lattice: point counts

@pytest.mark.parametrize("style,nbasis", [("sc", 1), ("bcc", 2), ("fcc", 4)])
@pytest.mark.parametrize("n", [1, 3, 5])
def test_cubic_counts(style, nbasis, n):
    lattice = lat(f"{style} 0.8442")
    box = n * lattice.spacing()
    points = lattice.points_in_box([0, 0, 0], box)
    assert points.shape == (nbasis * n ** 3, 3)
    assert points.dtype == np.float64
    assert np.all(points >= 0) and np.all(points < box)
    assert len(np.unique(points, axis=0)) == len(points)


@pytest.mark.parametrize("style,nbasis", [("sq", 1), ("sq2", 2), ("hex", 2)])
@pytest.mark.parametrize("nx,ny", [(1, 1), (4, 3), (7, 10)])
def test_2d_counts(style, nbasis, nx, ny):
    lattice = lat(f"{style} 0.9", dimension=2)
    sx, sy, _ = lattice.spacing()
    points = lattice.points_in_box([0, 0, -0.5], [nx * sx, ny * sy, 0.5])
    assert len(points) == nbasis * nx * ny
    assert np.all(points[:, 2] == 0.0)


@pytest.mark.parametrize("start", [0, 3, -7])
def test_hex_count_robust_to_round_off(start):
    """Bounds m * ylattice and lattice planes (sqrt(3) * m) * scale differ in the last bit for
    many m; the count must still be exactly 2 per cell (no image of the lower edge at hi)."""
    lattice = lat("hex 0.8442", dimension=2)
    sx, sy, _ = lattice.spacing()
    for n in range(1, 41):
        lo = [start * sx, start * sy, -0.5]
        hi = [(start + n) * sx, (start + n) * sy, 0.5]
        assert len(lattice.points_in_box(lo, hi)) == 2 * n * n, n


def test_2d_needs_z_range_around_zero():
    lattice = lat("hex 0.9", dimension=2)
    with pytest.raises(ValueError, match=r"lattice hex: a 2d box needs lo\[2\] <= 0 < hi\[2\]"):
        lattice.points_in_box([0, 0, 0.1], [5, 5, 0.5])
    with pytest.raises(ValueError, match="2d box needs"):
        lattice.points_in_box([0, 0, -0.5], [5, 5, 0.0])
    # the z thickness does not matter: only the z = 0 plane exists
    thin = lattice.points_in_box([0, 0, -1e-3], [5, 5, 1e-3])
    thick = lattice.points_in_box([0, 0, -50], [5, 5, 50])
    np.testing.assert_array_equal(thin, thick)


@pytest.mark.parametrize("style,nbasis", [("sc", 1), ("bcc", 2), ("fcc", 4)])
def test_count_in_shifted_and_rectangular_box(style, nbasis):
    # a box spanning whole numbers of cells from an arbitrary start holds nbasis per cell
    lattice = lat(f"{style} 2.0", units="si")
    lo = np.array([-3.3, 0.7, 11.1])
    hi = lo + 2.0 * np.array([2, 3, 4])
    assert len(lattice.points_in_box(lo, hi)) == nbasis * 24


def test_empty_box():
    lattice = lat("fcc 1.0", units="si")
    assert lattice.points_in_box([0, 0, 0], [0, 5, 5]).shape == (0, 3)
    assert lattice.points_in_box([0.1, 0.1, 0.1], [0.2, 0.2, 0.2]).shape == (0, 3)
    assert lattice.points_in_box([1, 0, 0], [0, 5, 5]).shape == (0, 3)


def test_points_in_box_bad_bounds():
    lattice = lat("sc 1.0", units="si")
    with pytest.raises(ValueError, match="expected hi as 3 finite numbers"):
        lattice.points_in_box([0, 0, 0], [1, 1, np.inf])
    with pytest.raises(ValueError, match="expected lo as 3 finite numbers"):
        lattice.points_in_box([0, 0], [1, 1, 1])


# ---------------------------------------------------------------- lattice: bounds and origin

def test_half_open_upper_bound():
    lattice = lat("sc 1.0", units="si")
    points = lattice.points_in_box([0, 0, 0], [3, 3, 3])
    assert len(points) == 27
    assert points.max() == 2.0
    # a lower bound on a lattice plane keeps that plane
    assert len(lattice.points_in_box([1, 0, 0], [3, 3, 3])) == 18
    # just beyond / just short of the plane x = 3
    assert len(lattice.points_in_box([0, 0, 0], [3.001, 3, 3])) == 36
    assert len(lattice.points_in_box([0, 0, 0], [2.999, 3, 3])) == 27
    # just above / below the plane x = 0
    assert len(lattice.points_in_box([0.001, 0, 0], [3, 3, 3])) == 18
    assert len(lattice.points_in_box([-0.001, 0, 0], [3, 3, 3])) == 27


@pytest.mark.parametrize("text,dimension", [("fcc 0.8442", 3), ("bcc 0.37", 3),
                                            ("hex 0.83", 2), ("sq2 1.7", 2)])
def test_neighbouring_boxes_share_no_point(text, dimension):
    """Sub-boxes split on lattice planes (bounds computed with round-off) partition the points."""
    lattice = lat(text, dimension=dimension)
    sx, sy, sz = lattice.spacing()
    zlo, zhi = (-0.5, 0.5) if dimension == 2 else (0.0, 7 * sz)
    whole = lattice.points_in_box([0, 0, zlo], [7 * sx, 7 * sy, zhi])
    xcuts = [0.0, 0.1 * 30 * sx, 7 * sx * (5 / 7), 7 * sx]   # 3 cells (with round-off), 5 cells
    ycuts = [0.0, sy * 7 / 3, 7 * sy]                        # inside a cell
    parts = [lattice.points_in_box([x0, y0, zlo], [x1, y1, zhi])
             for x0, x1 in zip(xcuts, xcuts[1:]) for y0, y1 in zip(ycuts, ycuts[1:])]
    joined = np.concatenate(parts)
    assert len(joined) == len(whole)
    np.testing.assert_array_equal(np.unique(joined, axis=0), np.unique(whole, axis=0))


def test_origin_offsets():
    lattice = lat("sc 2.0 origin 0.5 0.25 0", units="si")
    np.testing.assert_array_equal(lattice.origin, [0.5, 0.25, 0.0])
    points = lattice.points_in_box([0, 0, 0], [4, 4, 4])
    assert len(points) == 8
    np.testing.assert_allclose(points[0], [1.0, 0.5, 0.0])
    np.testing.assert_allclose(np.unique(points[:, 0]), [1.0, 3.0])
    np.testing.assert_allclose(np.unique(points[:, 1]), [0.5, 2.5])
    np.testing.assert_allclose(np.unique(points[:, 2]), [0.0, 2.0])


def test_origin_offset_2d_hex():
    lattice = lat("hex 1.0 origin 0.5 0.5 0", units="si", dimension=2)
    points = lattice.points_in_box([0, 0, -0.5], [2, 2 * SQ3, 0.5])
    assert len(points) == 2 * 2 * 2
    # basis atom 1 of cells j = -1 and i = -1 lands on the box edges after the shift
    np.testing.assert_allclose(points[:4], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0],
                                            [0.0, SQ3, 0.0], [0.5, 0.5 * SQ3, 0.0]])
    np.testing.assert_allclose(np.unique(points[:, 0]), [0.0, 0.5, 1.0, 1.5])


def test_origin_uses_spacing_as_lammps():
    # LAMMPS shifts by xlattice * origin, and xlattice comes from the spacing keyword
    lattice = lat("sc 1.0 spacing 2 2 2 origin 0.25 0 0", units="si")
    points = lattice.points_in_box([0, 0, 0], [3, 1, 1])
    np.testing.assert_allclose(points[:, 0], [0.5, 1.5, 2.5])


# ---------------------------------------------------------------- lattice: order

def test_first_points_fcc():
    lattice = lat("fcc 2.0", units="si")
    points = lattice.points_in_box([0, 0, 0], [4, 4, 4])
    expected = [[0, 0, 0], [1, 1, 0], [1, 0, 1], [0, 1, 1],     # cell (0, 0, 0)
                [2, 0, 0], [3, 1, 0], [3, 0, 1], [2, 1, 1],     # cell i = 1
                [0, 2, 0], [1, 3, 0]]                           # cell j = 1
    np.testing.assert_array_equal(points[:10], expected)
    assert points[-1].tolist() == [2.0, 3.0, 3.0]


@pytest.mark.parametrize("text,dimension,lo,hi", [
    ("fcc 0.8442", 3, [-1.1, 0.3, -2.0], [3.0, 2.9, 1.7]),
    ("bcc 1.3 origin 0.1 0.6 0.3", 3, [0.0, 0.0, 0.0], [2.5, 2.5, 2.5]),
    ("hex 0.8 origin 0.3 0.2 0", 2, [-2.0, -1.0, -0.5], [3.0, 4.0, 0.5]),
    ("sq2 0.6", 2, [0.0, 0.0, -0.5], [6.0, 5.0, 0.5])])
def test_order_matches_loop_reference(text, dimension, lo, hi):
    lattice = lat(text, dimension=dimension)
    points = lattice.points_in_box(lo, hi)
    expected = reference_points(lattice, lo, hi, kmax=8)
    assert len(expected) > 10
    np.testing.assert_array_equal(points, expected)


def test_order_is_sorted_by_z_y_x_basis():
    lattice = lat("fcc 0.8442")
    a = lattice.a[0]
    points = lattice.points_in_box([0, 0, 0], [3 * a, 3 * a, 3 * a])
    frac = points / a
    cell = np.floor(frac + 1e-9)
    offset = np.round(frac - cell, 6)
    basis_index = np.array([{(0.0, 0.0, 0.0): 0, (0.5, 0.5, 0.0): 1,
                             (0.5, 0.0, 0.5): 2, (0.0, 0.5, 0.5): 3}[tuple(o)] for o in offset])
    order = np.lexsort((basis_index, cell[:, 0], cell[:, 1], cell[:, 2]))
    np.testing.assert_array_equal(order, np.arange(len(points)))
    # and the order is not trivially sorted by coordinates alone
    assert not np.array_equal(np.lexsort((points[:, 0], points[:, 1], points[:, 2])), order)


def test_ten_million_points():
    """Generation is vectorised: ~10^7 points take about a second."""
    lattice = lat("fcc 0.8442")
    n = 136                                      # 4 * 136**3 = 10,061,824 points
    points = lattice.points_in_box([0, 0, 0], n * lattice.spacing())
    assert points.shape == (4 * n ** 3, 3)


# ---------------------------------------------------------------- lattice: errors

@pytest.mark.parametrize("text,units,dimension,message", [
    ("sc -1", "lj", 3, "lattice sc: expected a positive scale, got -1"),
    ("fcc 0", "si", 3, "lattice fcc: expected a positive scale, got 0"),
    ("fcc abc", "lj", 3, "lattice fcc: expected a number for scale, got 'abc'"),
    ("fcc", "lj", 3, "lattice fcc: expected a scale value after the style"),
    ("", "lj", 3, "lattice: expected a style"),
    ("foo 1.0", "lj", 3, "lattice: expected a style (sc, bcc, fcc, sq, sq2, hex or none), got 'foo'"),
    ("hcp 1.0", "lj", 3, "lattice: style 'hcp' is not implemented"),
    ("diamond 1.0", "lj", 3, "lattice: style 'diamond' is not implemented"),
    ("sq 1.0", "lj", 3, "lattice sq: style needs dimension 2, got dimension 3"),
    ("hex 1.0", "lj", 3, "lattice hex: style needs dimension 2, got dimension 3"),
    ("fcc 1.0", "lj", 2, "lattice fcc: style needs dimension 3, got dimension 2"),
    ("fcc 1.0", "lj", 4, "lattice: expected dimension 2 or 3, got 4"),
    ("fcc 1.0", "furlong", 3, "lattice: expected a units style"),
    ("fcc 1.0 orient x 1 1 0", "lj", 3, "lattice fcc: keyword 'orient' is not implemented"),
    ("fcc 1.0 a1 1 0 0", "lj", 3, "lattice fcc: keyword 'a1' is not implemented"),
    ("fcc 1.0 a2 0 1 0", "lj", 3, "lattice fcc: keyword 'a2' is not implemented"),
    ("fcc 1.0 a3 0 0 1", "lj", 3, "lattice fcc: keyword 'a3' is not implemented"),
    ("fcc 1.0 basis 0 0 0", "lj", 3, "lattice fcc: keyword 'basis' is not implemented"),
    ("fcc 1.0 bogus", "lj", 3, "lattice fcc: expected keyword 'origin' or 'spacing', got 'bogus'"),
    ("fcc 1.0 origin 0.5 0.5", "lj", 3, "lattice fcc: keyword 'origin' expects 3 values, got 2"),
    ("fcc 1.0 origin 0.5 1.0 0", "lj", 3, "lattice fcc: expected origin y in [0, 1), got 1"),
    ("fcc 1.0 origin -0.1 0 0", "lj", 3, "lattice fcc: expected origin x in [0, 1), got -0.1"),
    ("fcc 1.0 origin 0 0 x", "lj", 3, "lattice fcc: expected a number for origin z, got 'x'"),
    ("hex 1.0 origin 0 0 0.5", "lj", 2, "lattice hex: expected origin z = 0 in 2d, got 0.5"),
    ("sc 1.0 spacing 1 0 1", "lj", 3, "lattice sc: expected a positive spacing y, got 0"),
    ("sc nan", "lj", 3, "lattice sc: expected a finite number for scale, got 'nan'"),
    ("none", "lj", 3, "lattice none: expected exactly one value (the spacing), got 0"),
    ("none 1.0 origin 0 0 0", "lj", 3, "lattice none: expected exactly one value"),
    ("none -2", "lj", 3, "lattice none: expected a positive spacing, got -2"),
])
def test_lattice_errors(text, units, dimension, message):
    with pytest.raises(ValueError) as err:
        Lattice.from_args(text.split(), units, dimension)
    assert str(err.value).startswith(message)
    assert "\n" not in str(err.value)


# ---------------------------------------------------------------- regions: inside tests

def test_block_inclusive_bounds():
    r = reg("b block 0 10 0 5 -1 1 units box")
    assert r.id == "b" and r.style == "block" and r.interior
    x = np.array([[0, 0, -1], [10, 5, 1], [5, 2.5, 0], [10.0001, 1, 0], [1, -1e-9, 0],
                  [1, 1, 1.5]])
    np.testing.assert_array_equal(r.contains(x), [True, True, True, False, False, False])
    lo, hi = r.bbox()
    np.testing.assert_array_equal(lo, [0, 0, -1])
    np.testing.assert_array_equal(hi, [10, 5, 1])


def test_sphere_inside_and_side_out():
    x = np.array([[5, 5, 5], [7, 5, 5], [5, 5, 3], [7.01, 5, 5], [6.5, 6.5, 5], [6, 6, 5]])
    inside = [True, True, True, False, False, True]          # |(1.5,1.5)| > 2 > |(1,1)|
    r_in = reg("s sphere 5 5 5 2 units box")
    np.testing.assert_array_equal(r_in.contains(x), inside)
    lo, hi = r_in.bbox()
    np.testing.assert_array_equal(lo, [3, 3, 3])
    np.testing.assert_array_equal(hi, [7, 7, 7])
    r_out = reg("s sphere 5 5 5 2 side out units box")
    assert not r_out.interior
    # surface points (r == R) match neither side, as LAMMPS's match()
    np.testing.assert_array_equal(r_out.contains(x), [False, False, False, True, True, False])
    assert r_out.bbox() is None


@pytest.mark.parametrize("axis,radial,along", [("x", (1, 2), 0), ("y", (0, 2), 1),
                                               ("z", (0, 1), 2)])
def test_cylinder_axes(axis, radial, along):
    r = reg(f"c cylinder {axis} 1 2 3 -4 6 units box")
    points, expected = [], []
    for dr1, dr2, h, inside in [(0, 0, 0, True), (3, 0, 6, True), (0, -3, -4, True),
                                (2.2, 2.2, 0, False), (2, 2, 1, True), (0, 0, 6.01, False),
                                (0, 0, -4.01, False), (3.01, 0, 0, False)]:
        p = np.zeros(3)
        p[radial[0]], p[radial[1]], p[along] = 1 + dr1, 2 + dr2, h
        points.append(p)
        expected.append(inside)
    np.testing.assert_array_equal(r.contains(np.array(points)), expected)
    lo, hi = r.bbox()
    exp_lo, exp_hi = np.zeros(3), np.zeros(3)
    exp_lo[[radial[0], radial[1], along]] = [-2, -1, -4]
    exp_hi[[radial[0], radial[1], along]] = [4, 5, 6]
    np.testing.assert_array_equal(lo, exp_lo)
    np.testing.assert_array_equal(hi, exp_hi)


def test_cylinder_side_out():
    r = reg("c cylinder z 0 0 1 0 1 side out units box")
    x = np.array([[0, 0, 0.5], [1, 0, 0.5], [2, 0, 0.5], [0, 0, 2]])
    np.testing.assert_array_equal(r.contains(x), [False, False, True, True])
    assert r.bbox() is None


def test_inf_bounds():
    r = reg("b block INF 0 -INF INF 0 INF units box")
    x = np.array([[-1e300, -1e300, 0], [0, 1e300, 1e300], [1e-9, 0, 1], [-5, 0, -1e-9]])
    np.testing.assert_array_equal(r.contains(x), [True, True, False, False])
    assert r.bbox() is None
    c = reg("c cylinder z 0 0 1 INF INF units box")
    np.testing.assert_array_equal(c.contains(np.array([[0, 0, -1e300], [0, 0, 1e300],
                                                       [2, 0, 0]])), [True, True, False])
    assert c.bbox() is None


def test_edge_bounds_are_box_and_unscaled():
    box_lo, box_hi = np.array([-1.0, -2.0, -3.0]), np.array([10.0, 20.0, 30.0])
    lattice = lat("sc 2.0", units="si")
    r = reg("b block EDGE EDGE 1 EDGE EDGE 2", lattice, box_lo, box_hi)
    lo, hi = r.bbox()
    np.testing.assert_array_equal(lo, [-1.0, 2.0, -3.0])      # ylo = 1 * ylattice
    np.testing.assert_array_equal(hi, [10.0, 20.0, 4.0])      # zhi = 2 * zlattice
    c = reg("c cylinder y 0 0 1 EDGE EDGE", lattice, box_lo, box_hi)
    lo, hi = c.bbox()
    assert (lo[1], hi[1]) == (-2.0, 20.0)
    with pytest.raises(ValueError, match="region b block: EDGE needs a simulation box"):
        reg("b block EDGE 1 0 1 0 1 units box")
    with pytest.raises(ValueError, match="EDGE needs a simulation box"):
        reg("c cylinder z 0 0 1 0 EDGE units box")


def test_units_lattice_scaling():
    # spacings differ per dimension so each scale factor is visible
    lattice = lat("sc 1.0 spacing 2 3 5", units="si")
    block = reg("b block 1 2 1 2 1 2", lattice)
    lo, hi = block.bbox()
    np.testing.assert_array_equal(lo, [2, 3, 5])
    np.testing.assert_array_equal(hi, [4, 6, 10])
    sphere = reg("s sphere 1 1 1 1", lattice)                  # radius scaled by xlattice
    lo, hi = sphere.bbox()
    np.testing.assert_array_equal(lo, [0, 1, 3])
    np.testing.assert_array_equal(hi, [4, 5, 7])
    # cylinder radius scales with the first radial axis: y for axis x, x for axes y and z
    cx = reg("c cylinder x 1 1 1 0 1", lattice)
    np.testing.assert_array_equal(cx.bbox()[0], [0, 0, 2])
    np.testing.assert_array_equal(cx.bbox()[1], [2, 6, 8])
    cy = reg("c cylinder y 1 1 1 0 1", lattice)
    np.testing.assert_array_equal(cy.bbox()[0], [0, 0, 3])
    np.testing.assert_array_equal(cy.bbox()[1], [4, 3, 7])
    cz = reg("c cylinder z 1 1 1 0 1", lattice)
    np.testing.assert_array_equal(cz.bbox()[0], [0, 1, 0])
    np.testing.assert_array_equal(cz.bbox()[1], [4, 5, 5])
    # units box ignores the lattice
    np.testing.assert_array_equal(reg("b block 1 2 1 2 1 2 units box", lattice).bbox()[1],
                                  [2, 2, 2])


def test_units_lattice_fcc_block_holds_expected_atoms():
    lattice = lat("fcc 0.8442")
    box = reg("box block 0 4 0 4 0 4", lattice)
    lo, hi = box.bbox()
    a = (4 / 0.8442) ** (1 / 3)
    np.testing.assert_allclose(hi, [4 * a] * 3, rtol=1e-14)
    points = lattice.points_in_box(lo, hi)
    assert len(points) == 4 * 4 ** 3
    # create_atoms region: a 2x2x2-cell block inside holds the closed block's lattice points
    inner = reg("in block 1 3 1 3 1 3", lattice)
    # per dimension: planes at multiples of a/2 from a to 3a inclusive -> 5, of which the
    # fcc basis selects the points with an even sum of half-indices: (5**3 + 1) / 2
    assert np.count_nonzero(inner.contains(points)) == (5 ** 3 + 1) // 2


def test_units_lattice_needs_lattice():
    message = "region with units lattice needs a lattice command first (or 'units box')"
    with pytest.raises(ValueError) as err:
        reg("b block 0 1 0 1 0 1")
    assert str(err.value) == message
    # lattice none (LAMMPS's default, 'none 1.0') scales lattice units by its spacing
    lo, hi = reg("b block 0 1 0 1 0 1", lat("none 2.0")).bbox()
    assert np.array_equal(hi, [2.0, 2.0, 2.0])
    assert reg("b block 0 1 0 1 0 1 units box", lat("none 1.0")).bbox() is not None


def test_2d_region():
    lattice = lat("hex 0.9", dimension=2)
    r = reg("c cylinder z 3 3 2 -0.5 0.5", lattice, dimension=2)
    points = lattice.points_in_box([0, 0, -0.5], 6 * lattice.spacing() * [1, 1, 0] + [0, 0, 0.5])
    inside = r.contains(points)
    centre = 3 * lattice.spacing()[:2]
    dist = np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1])
    np.testing.assert_array_equal(inside, dist <= 2 * lattice.spacing()[0])
    assert 0 < np.count_nonzero(inside) < len(points)


def test_contains_checks_shape():
    r = reg("b block 0 1 0 1 0 1 units box")
    assert r.contains(np.empty((0, 3))).shape == (0,)
    with pytest.raises(ValueError, match=r"region b: expected points of shape \(n, 3\)"):
        r.contains(np.zeros(3))


# ---------------------------------------------------------------- regions: errors

@pytest.mark.parametrize("text,message", [
    ("r", "region r: expected a style (block, sphere or cylinder)"),
    ("r prism 0 1 0 1 0 1 0 0 0", "region r: expected a style (block, sphere or cylinder), got 'prism'"),
    ("r block 0 1 0 1 0", "region r block: expected 6 values (xlo xhi ylo yhi zlo zhi), got 5"),
    ("r sphere 0 0 0", "region r sphere: expected 4 values (xc yc zc radius), got 3"),
    ("r cylinder z 0 0 1 0", "region r cylinder: expected 6 values (axis c1 c2 radius lo hi), got 5"),
    ("r block 2 1 0 1 0 1 units box", "region r block: expected xlo <= xhi, got 2 > 1"),
    ("r block 0 1 0 1 0 -INF units box", "region r block: expected a number, INF or EDGE for zhi, got '-INF'"),
    ("r block 0 q 0 1 0 1 units box", "region r block: expected a number, INF or EDGE for xhi, got 'q'"),
    ("r block v_x 1 0 1 0 1 units box", "region r block: expected a number, INF, -INF or EDGE for xlo, got 'v_x'"),
    ("r sphere 0 0 0 -1 units box", "region r sphere: expected a radius >= 0, got -1"),
    ("r sphere 0 0 INF 1 units box", "region r sphere: expected a finite number for z centre, got 'INF'"),
    ("r sphere 0 0 0 x units box", "region r sphere: expected a number for radius, got 'x'"),
    ("r cylinder w 0 0 1 0 1 units box", "region r cylinder: expected axis x, y or z, got 'w'"),
    ("r cylinder z 0 0 0 0 1 units box", "region r cylinder: expected a positive radius, got 0"),
    ("r cylinder z 0 0 1 2 1 units box", "region r cylinder: expected lo <= hi, got 2 > 1"),
    ("r block 0 1 0 1 0 1 side sideways", "region r block: expected side in or out, got 'sideways'"),
    ("r block 0 1 0 1 0 1 units reduced", "region r block: expected units box or lattice, got 'reduced'"),
    ("r block 0 1 0 1 0 1 units", "region r block: keyword 'units' expects a value"),
    ("r block 0 1 0 1 0 1 units box open 0", "region r block: expected an open face 1..6, got '0'"),
    ("r block 0 1 0 1 0 1 move v_x NULL NULL", "region r block: keyword 'move' is not implemented"),
    ("r sphere 0 0 0 1 rotate v_t 0 0 0 0 0 1", "region r sphere: keyword 'rotate' is not implemented"),
    ("r block 0 1 0 1 0 1 fancy yes", "region r block: expected keyword 'side', 'units' or 'open', got 'fancy'"),
])
def test_region_errors(text, message):
    with pytest.raises(ValueError) as err:
        reg(text)
    assert str(err.value) == message


def test_region_bad_dimension():
    with pytest.raises(ValueError, match="region r: expected dimension 2 or 3, got 1"):
        reg("r block 0 1 0 1 0 1 units box", dimension=1)
