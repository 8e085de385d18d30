"""Tests for pshell.deck.expression: parsing and evaluating equal- and atom-style formulas.

Expected values are worked out by hand or computed here with Python's math module on literals.
Where the module evaluates with the same math function on the same float the comparison is exact;
tolerances are stated where numpy's vectorised kernels are involved.
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from pshell.deck import expression as expression_module
from pshell.deck.expression import Expression, ExpressionError, evaluate, parse

X = np.array([0.5, 1.0, 2.0, 4.0])
VX = np.array([-1.0, 0.25, 3.0, -0.5])
FZ = np.array([0.125, -2.0, 0.0, 8.0])
IDS = np.array([1, 2, 3, 4])
TYPES = np.array([1, 1, 2, 2])
MASSES = np.array([2.0, 2.0, 3.0, 3.0])

# numpy's SIMD exp/log/pow/atan kernels may differ from libm (the math module) by one unit in the
# last place; a formula of a dozen operations stays well within 1e-14 relative.
SIMD_REL = 1e-14


class FakeContext:
    """A context with four local atoms (IDs 1..4) that records the calls it receives."""

    def __init__(self, nlocal=4, **keywords):
        self.nlocal = nlocal
        self.keywords = {"step": 100, "dt": 0.005, "temp": 1.5, "pe": -3.25, "ke": 0.75,
                         "x": X, "vx": VX, "fz": FZ, "id": IDS, "type": TYPES, "mass": MASSES}
        self.keywords.update(keywords)
        self.per_atom = {"x": X, "vx": VX, "fz": FZ, "type": TYPES, "mass": MASSES}
        self.refs = {("c", "thermo_temp", None): 1.5, ("c", "1", 2): 7.0, ("f", "2", 1): -2.0,
                     ("v", "a", None): 2.0, ("v", "a", 3): 9.0, ("v", "n", None): 3.0,
                     ("v", "half", None): 1.5, ("c", "pa", None): np.array([1.0, 2.0, 3.0, 4.0])}
        self.groups = {("count", ("all",)): 4.0, ("mass", ("all",)): 10.0,
                       ("gyration", ("all",)): 1.25, ("ke", ("all",)): 0.5,
                       ("count", ("1",)): 2.0, ("xcm", ("mobile", "y")): 0.25,
                       ("vcm", ("all", "z")): -0.5, ("fcm", ("all", "x")): 3.0,
                       ("bound", ("all", "zmax")): 8.5}
        self.calls = []

    def keyword(self, name):
        return self.keywords[name]

    def atom_by_id(self, name, tag):
        self.calls.append(("atom", name, tag))
        values = self.per_atom[name]
        if tag not in IDS:
            raise ValueError(f"no atom with ID {tag}")
        return values[int(np.flatnonzero(IDS == tag)[0])]

    def reference(self, kind, name, index):
        self.calls.append((kind, name, index))
        return self.refs[(kind, name, index)]

    def group_function(self, fname, args):
        self.calls.append(("group", fname, args))
        return self.groups[(fname, tuple(args))]


@pytest.fixture
def ctx():
    return FakeContext()


def error_of(text, ctx=None, peratom=False):
    """The message of the ExpressionError that parsing (or, with a ctx, evaluating) raises."""
    with pytest.raises(ExpressionError) as info:
        if ctx is None:
            parse(text)
        else:
            evaluate(text, ctx, peratom)
    message = str(info.value)
    assert "\n" not in message
    return message


# --- operators and precedence ---------------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("2+3*4^2", 50.0),
    ("-2^2", -4.0),
    ("2^3^2", 512.0),
    ("2^-1", 0.5),
    ("-2^-2", -0.25),
    ("2^-2^2", 0.0625),          # 2^(-(2^2))
    ("2^2*3", 12.0),
    ("(2+3)*4", 20.0),
    ("10-4-3", 3.0),             # left-associative
    ("8/4/2", 1.0),
    ("2*-3", -6.0),
    ("7%3", 1.0),
    ("-7%3", -1.0),              # fmod keeps the sign of the dividend
    ("7.5%2", 1.5),
    ("1+2==3", 1.0),
    ("1<2==1", 1.0),             # (1<2)==1, not 1<(2==1)
    ("2>1+1", 0.0),              # 2>(1+1)
    ("1<2&&2<1", 0.0),
    ("1||0&&0", 1.0),            # && binds tighter than ||
    ("1|^1&&0", 1.0),            # && binds tighter than |^
    ("1||1|^1", 1.0),            # |^ binds tighter than ||
    ("!0", 1.0),
    ("!2.5", 0.0),
    ("!1+1", 1.0),               # (!1)+1
    ("--3", 3.0),
    ("3!=3", 0.0),
    ("2<=2", 1.0),
    ("3>=4", 0.0),
    ("2>1", 1.0),
    ("3<3", 0.0),
    ("0|^0", 0.0),
    ("0||0", 0.0),
])
def test_operators_and_precedence(ctx, text, expected):
    assert evaluate(text, ctx) == expected


@pytest.mark.parametrize("text, expected", [
    ("3", 3.0), ("3.", 3.0), (".5", 0.5), ("1e-3", 1e-3), ("2.5E+10", 2.5e10), ("1.5e2", 150.0),
])
def test_number_forms(ctx, text, expected):
    assert evaluate(text, ctx) == expected


def test_whitespace_between_tokens(ctx):
    assert evaluate("  2 *\t( 3 + 4 ) \n", ctx) == 14.0
    assert evaluate("f_2 [ 1 ] * 2", ctx) == -4.0


def test_overflow_follows_ieee(ctx):
    assert evaluate("exp(1000)", ctx) == math.inf
    assert evaluate("10^400", ctx) == math.inf
    assert evaluate("(-10)^401", ctx) == -math.inf
    assert evaluate("(-10)^400", ctx) == math.inf
    assert evaluate("1e200*1e200", ctx) == math.inf


def test_equal_style_returns_python_float(ctx):
    assert type(evaluate("step", ctx)) is float      # the ctx returns an int
    assert type(evaluate("1<2", ctx)) is float
    assert type(evaluate("floor(2.5)", ctx)) is float


def test_keywords(ctx):
    assert evaluate("temp*2", ctx) == 3.0
    assert evaluate("step*dt", ctx) == 100 * 0.005
    assert evaluate("pe+ke", ctx) == -2.5


# --- math functions -------------------------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("sqrt(2)", math.sqrt(2.0)),
    ("exp(1.5)", math.exp(1.5)),
    ("ln(10)", math.log(10.0)),
    ("log(1000)", math.log10(1000.0)),
    ("abs(-3.5)", 3.5),
    ("sin(0.5)", math.sin(0.5)),
    ("cos(0.5)", math.cos(0.5)),
    ("tan(0.5)", math.tan(0.5)),
    ("asin(0.5)", math.asin(0.5)),
    ("acos(-0.25)", math.acos(-0.25)),
    ("atan(2)", math.atan(2.0)),
    ("atan2(1,-1)", math.atan2(1.0, -1.0)),
    ("floor(-2.5)", -3.0),
    ("ceil(-2.5)", -2.0),
    ("round(2.5)", 3.0),
    ("round(-2.5)", -2.0),       # halves go toward +infinity, as in LAMMPS
    ("round(2.4999)", 2.0),
    ("round(-2.6)", -3.0),
    ("min(3,-1)", -1.0),
    ("max(3,-1)", 3.0),
    ("min(max(1,2),3)", 2.0),
    ("ternary(2,5,6)", 5.0),
    ("ternary(0,5,6)", 6.0),
    ("ternary(1<0, 5, 6)", 6.0),
    ("PI", math.pi),
    ("2*PI", 2.0 * math.pi),
    ("exp(ln(2))", math.exp(math.log(2.0))),
    ("sqrt(2*(1+1))", 2.0),
])
def test_math_functions(ctx, text, expected):
    assert evaluate(text, ctx) == expected


# --- errors found while parsing -------------------------------------------------------------------

@pytest.mark.parametrize("text, fragments", [
    ("sqrt(2*(x+1)", ["expected ')'", "column 13"]),
    ("(1+2", ["expected ')'", "column 5"]),
    ("1+2)", ["')'", "column 4"]),
    ("sqr(2)", ["unknown function 'sqr'", "column 1"]),
    ("PI(2)", ["unknown function 'PI'"]),
    ("min(1)", ["function 'min' takes 2 arguments, got 1"]),
    ("sqrt(1,2)", ["function 'sqrt' takes 1 argument, got 2"]),
    ("ternary()", ["function 'ternary' takes 3 arguments, got 0"]),
    ("1 2", ["'2'", "column 3"]),
    ("2x", ["'x'", "column 2"]),
    ("", ["empty expression"]),
    ("   ", ["empty expression"]),
    ("1+", ["end of expression", "column 3"]),
    ("*2", ["'*'", "column 1"]),
    ("1 @ 2", ["'@'", "column 3"]),
    ("1 = 2", ["'='", "column 3"]),
    ("1 | 2", ["'|'", "column 3"]),
    ("1 & 2", ["'&'", "column 3"]),
    ("$x", ["'$'", "column 1"]),
    ("+1", ["'+'", "column 1"]),
    ("c_", ["ID", "column 3"]),
    ("v_[1]", ["ID", "column 3"]),
    ("c_foo[0]", ["positive integer", "'0'"]),
    ("c_foo[1.5]", ["positive integer", "'1.5'"]),
    ("c_foo[v_n]", ["positive integer", "'v_n'"]),
    ("f_2[", ["positive integer", "end of expression"]),
    ("f_2[1", ["expected ']'", "column 6"]),
    ("x[2.5]", ["integer atom ID", "'2.5'"]),
    ("x[1", ["expected ']'", "column 4"]),
    ("xcm(all)", ["function 'xcm' takes 2 arguments, got 1"]),
    ("count(all,x)", ["function 'count' takes 1 argument, got 2"]),
    ("xcm(all,w)", ["'w'", "column 9"]),
    ("bound(all,xmid)", ["'xmid'", "xmin"]),
    ("count()", ["group ID", "column 7"]),
    ("count(a b)", ["group ID", "'a b'"]),
    ("bound(all,xmin", ["expected ')'", "column 15"]),
])
def test_parse_errors(text, fragments):
    message = error_of(text)
    for fragment in fragments:
        assert fragment in message
    assert message.endswith(f"'{text}'")


def test_evaluation_errors_are_not_raised_at_parse_time():
    assert parse("1/0").text == "1/0"
    assert parse("foo + c_undefined").text == "foo + c_undefined"


# --- errors found while evaluating ----------------------------------------------------------------

@pytest.mark.parametrize("text, fragment", [
    ("1/0", "division by zero"),
    ("1/(step-100)", "division by zero"),
    ("7%0", "modulo by zero"),
    ("(10^400)%2", "inf % 2"),
    ("0^-1", "0^-1"),
    ("0^(-0.5)", "0^-0.5"),
    ("(-8)^(1/3)", "(-8)^0.3333333333333333"),
    ("sqrt(-1)", "sqrt(-1)"),
    ("ln(0)", "ln(0)"),
    ("ln(-2)", "ln(-2)"),
    ("log(0)", "log(0)"),
    ("asin(2)", "asin(2)"),
    ("acos(-1.5)", "acos(-1.5)"),
    ("sin(10^400)", "sin(inf)"),
    ("foo+1", "unknown name 'foo'"),
    ("c_nope", "unknown compute 'nope'"),
    ("f_nope[2]", "unknown fix 'nope'"),
    ("v_nope", "unknown variable 'nope'"),
    ("q[1]", "unknown per-atom name 'q'"),
    ("count(nogroup)", "unknown group 'nogroup'"),
    ("x[v_half]", "atom ID 1.5"),
])
def test_evaluation_errors(ctx, text, fragment):
    message = error_of(text, ctx)
    assert fragment in message
    assert message.endswith(f" in '{text}'")


def test_missing_atom_id_reports_the_context_message(ctx):
    with pytest.raises(ExpressionError) as info:
        evaluate("x[99] + 1", ctx)
    assert "x[99]" in str(info.value)
    assert "no atom with ID 99" in str(info.value)
    assert isinstance(info.value.__cause__, ValueError)


@pytest.mark.parametrize("text, label", [
    ("x+1", "x"), ("c_pa*2", "c_pa"), ("sqrt(v_a)+id", "id"), ("min(1, mass)", "mass"),
])
def test_equal_style_rejects_per_atom_quantities(ctx, text, label):
    message = error_of(text, ctx)
    assert message == f"per-atom quantity '{label}' in an equal-style expression '{text}'"


# --- atom style -----------------------------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("x*2+1", [2.0, 3.0, 5.0, 9.0]),
    ("-x^2", [-0.25, -1.0, -4.0, -16.0]),
    ("x%1.5", [0.5, 1.0, 0.5, 1.0]),
    ("x/4", [0.125, 0.25, 0.5, 1.0]),
    ("x>1", [0.0, 0.0, 1.0, 1.0]),
    ("!(x-1)", [0.0, 1.0, 0.0, 0.0]),
    ("x>=1 && x<4", [0.0, 1.0, 1.0, 0.0]),
    ("x<1 || x>2", [1.0, 0.0, 0.0, 1.0]),
    ("x>1 |^ x<4", [1.0, 1.0, 0.0, 1.0]),
    ("id==3", [0.0, 0.0, 1.0, 0.0]),
    ("min(x,1.5)", [0.5, 1.0, 1.5, 1.5]),
    ("min(1.5,x)", [0.5, 1.0, 1.5, 1.5]),
    ("max(x,1.5)", [1.5, 1.5, 2.0, 4.0]),
    ("ternary(x>1, x, -x)", [-0.5, -1.0, 2.0, 4.0]),
    ("ternary(x>1, 1, 0)", [0.0, 0.0, 1.0, 1.0]),
    ("ternary(1, x, 0)", [0.5, 1.0, 2.0, 4.0]),
    ("floor(x*1.5)", [0.0, 1.0, 3.0, 6.0]),
    ("ceil(x*1.5)", [1.0, 2.0, 3.0, 6.0]),
    ("round(x-2.5)", [-2.0, -1.0, 0.0, 2.0]),   # -1.5 -> -1 and -0.5 -> 0: halves go up
    ("abs(vx)", [1.0, 0.25, 3.0, 0.5]),
    ("sqrt(x)", [math.sqrt(0.5), 1.0, math.sqrt(2.0), 2.0]),
    ("x + step", [100.5, 101.0, 102.0, 104.0]),
    ("type*2", [2.0, 2.0, 4.0, 4.0]),
    ("c_pa + v_a", [3.0, 4.0, 5.0, 6.0]),
    ("x[2] + x", [1.5, 2.0, 3.0, 5.0]),
    ("mass + mass(all)", [12.0, 12.0, 13.0, 13.0]),
])
def test_atom_style_broadcasts(ctx, text, expected):
    result = evaluate(text, ctx, peratom=True)
    assert isinstance(result, np.ndarray)
    assert result.dtype == np.float64
    assert result.shape == (4,)
    assert result.tolist() == expected


def test_atom_style_transcendental_functions(ctx):
    result = evaluate("2^x + exp(-x) + atan2(x, 1)", ctx, peratom=True)
    expected = [math.pow(2.0, v) + math.exp(-v) + math.atan2(v, 1.0) for v in X]
    assert result.tolist() == pytest.approx(expected, rel=SIMD_REL)


def test_atom_style_scalar_result_is_broadcast(ctx):
    result = evaluate("step/2", ctx, peratom=True)
    assert result.dtype == np.float64
    assert result.tolist() == [50.0, 50.0, 50.0, 50.0]


def test_atom_style_returns_a_new_array(ctx):
    result = evaluate("x", ctx, peratom=True)
    result[0] = 99.0
    assert X[0] == 0.5
    assert ctx.keyword("x")[0] == 0.5


def test_atom_style_computes_in_float64(ctx):
    # float32 data from the context is widened first, so the division is done in float64
    ctx.keywords["x32"] = np.array([1.0, 2.0, 3.0, 4.0], dtype=np.float32)
    assert evaluate("x32/3", ctx, peratom=True).tolist() == [1 / 3, 2 / 3, 1.0, 4 / 3]


def test_atom_style_with_no_local_atoms():
    empty = FakeContext(nlocal=0, x=np.zeros(0))
    assert evaluate("x*2 + sqrt(x)", empty, peratom=True).shape == (0,)
    assert evaluate("step", empty, peratom=True).shape == (0,)


def test_atom_style_rejects_wrong_length(ctx):
    ctx.keywords["short"] = np.ones(3)
    message = error_of("short*2", ctx, peratom=True)
    assert "'short'" in message
    assert "(3,)" in message


@pytest.mark.parametrize("text, fragments", [
    ("x/(x-2)", ["division by zero", "local index 2"]),
    ("x/(step-100)", ["division by zero in"]),
    ("x%(x-1)", ["modulo by zero", "local index 1"]),
    ("sqrt(x-1)", ["sqrt(-0.5)", "local index 0"]),
    ("ln(x-2)", ["ln(-1.5)", "local index 0"]),
    ("log(x-1)", ["log(-0.5)", "local index 0"]),
    ("asin(x)", ["asin(2)", "local index 2"]),
    ("(x-1)^-1", ["0^-1", "local index 1"]),
    ("(x-3)^0.5", ["(-2.5)^0.5", "local index 0"]),
    ("x[id]", ["per-atom", "x[...]"]),
])
def test_atom_style_errors_name_the_first_bad_atom(ctx, text, fragments):
    message = error_of(text, ctx, peratom=True)
    for fragment in fragments:
        assert fragment in message
    assert message.endswith(f"'{text}'")


@pytest.mark.parametrize("text", [
    "x*2+1",
    "sqrt(x) + exp(-x)",
    "ln(x)*log(x)",
    "sin(x)^2 + cos(x)^2 + tan(x/4)",
    "2^x - x^3",
    "atan2(x, x-1) + atan(x) + asin(x/4) + acos(x/8)",
    "round(x*1.5) + floor(-x) + ceil(x/3) + abs(1-x)",
    "min(x,1.5)*max(x,1.5)",
    "ternary(x>1, x%1.5, -x)",
    "!(x-1) + (x>=1 && x<4) + (x<1 || x>2) + (x>1 |^ x<4)",
])
def test_atom_style_agrees_with_equal_style_per_atom(ctx, text):
    per_atom = evaluate(text, ctx, peratom=True)
    for i, value in enumerate(X):
        scalar = evaluate(text, FakeContext(x=float(value)))
        assert per_atom[i] == pytest.approx(scalar, rel=SIMD_REL)


# --- atom values, references, group functions -----------------------------------------------------

@pytest.mark.parametrize("text, expected, call", [
    ("x[2]", 1.0, ("atom", "x", 2)),
    ("vx[1+1]", 0.25, ("atom", "vx", 2)),
    ("mass[3]", 3.0, ("atom", "mass", 3)),
    ("type[v_n]", 2.0, ("atom", "type", 3)),
    ("fz[1]", 0.125, ("atom", "fz", 1)),
])
def test_atom_values_by_id(ctx, text, expected, call):
    assert evaluate(text, ctx) == expected
    assert ctx.calls[-1] == call
    assert type(ctx.calls[-1][2]) is int


def test_mass_has_three_meanings(ctx):
    assert evaluate("mass(all)", ctx) == 10.0
    assert evaluate("mass[3]", ctx) == 3.0
    assert evaluate("mass", ctx, peratom=True).tolist() == [2.0, 2.0, 3.0, 3.0]
    assert evaluate("ke", ctx) == 0.75
    assert evaluate("ke(all)", ctx) == 0.5


@pytest.mark.parametrize("text, expected, call", [
    ("c_thermo_temp", 1.5, ("c", "thermo_temp", None)),
    ("c_1[2]", 7.0, ("c", "1", 2)),
    ("f_2[1]", -2.0, ("f", "2", 1)),
    ("v_a", 2.0, ("v", "a", None)),
    ("v_a[3]", 9.0, ("v", "a", 3)),
])
def test_references(ctx, text, expected, call):
    assert evaluate(text, ctx) == expected
    assert ctx.calls == [call]


@pytest.mark.parametrize("text, expected, call", [
    ("count(all)", 4.0, ("count", ["all"])),
    ("count(1)", 2.0, ("count", ["1"])),
    ("mass(all)", 10.0, ("mass", ["all"])),
    ("gyration(all)", 1.25, ("gyration", ["all"])),
    ("ke(all)", 0.5, ("ke", ["all"])),
    ("xcm( mobile , y )", 0.25, ("xcm", ["mobile", "y"])),
    ("vcm(all,z)", -0.5, ("vcm", ["all", "z"])),
    ("fcm(all,x)", 3.0, ("fcm", ["all", "x"])),
    ("bound(all,zmax)", 8.5, ("bound", ["all", "zmax"])),
])
def test_group_functions(ctx, text, expected, call):
    assert evaluate(text, ctx) == expected
    assert ctx.calls == [("group", *call)]
    assert evaluate(f"2*{text}", ctx, peratom=True).tolist() == [2 * expected] * 4


def test_references_lists_every_reference_once_in_order():
    text = ("c_t + f_2[1]*v_a - x[v_n] + count(all) + step + c_t + bound(1,zmax) + vx[3] + PI"
            " + sqrt(temp) + v_a")
    assert parse(text).references() == [
        ("c", "t", None), ("f", "2", 1), ("v", "a", None), ("atom_id", "x", "v_n"),
        ("v", "n", None), ("group", "all", "count"), ("keyword", "step", None),
        ("group", "1", "bound"), ("atom_id", "vx", 3), ("keyword", "temp", None),
    ]
    assert parse("1+2*sqrt(PI)").references() == []


def test_references_returns_a_copy():
    expr = parse("c_t")
    expr.references().append(("v", "junk", None))
    assert expr.references() == [("c", "t", None)]


# --- the Expression object ------------------------------------------------------------------------

def test_parse_once_evaluate_many(ctx):
    expr = parse("0.5*(1-cos(PI*step/200))")
    assert isinstance(expr, Expression)
    assert expr.text == "0.5*(1-cos(PI*step/200))"
    values = []
    for step in (0, 100, 200):
        ctx.keywords["step"] = step
        values.append(expr.evaluate(ctx))
    assert values == [0.5 * (1 - math.cos(math.pi * s / 200)) for s in (0, 100, 200)]


def test_expression_is_immutable():
    expr = parse("1+2")
    with pytest.raises(AttributeError):
        expr.text = "3"
    with pytest.raises(AttributeError):
        expr.extra = 1


def test_no_python_evaluation_machinery():
    source = Path(expression_module.__file__).read_text()
    assert not re.search(r"(?<![.\w])(eval|exec|compile)\s*\(", source)
    assert not re.search(r"^\s*(import ast|from ast )", source, re.MULTILINE)
