"""Branch-free exp, pow and tanh for SIMD lanes, and the lane view of a parameter array.

Numba's pip build has no vector math library, and a loop that calls ``math.exp``
does not vectorise. The lane kernels (:mod:`heavyhaul.integrate.lanes`) integrate a
block of parameter points in lock step, one loop over the lanes per RK4 step, and
LLVM vectorises that loop only if its body is plain arithmetic. These functions are
written that way: range reduction plus polynomial, integer bit operations for the
power of two, selects instead of branches.

Accuracy (``tests/test_lanemath.py`` holds them to it against ``math`` over the
ranges the model visits and beyond):

``vexp(x)``
    ``x = n ln2 + r``, ``|r| <= ln2/2``, Taylor polynomial of degree 13 for
    ``e^r``, scaled by ``2^n`` from its bits. Within 2 ulp from -708 to 709.78;
    0 below -708 (``e^-708`` is 3e-308: no subnormal results), inf beyond the
    largest double.
``vpow(x, e)`` for ``x >= 0``
    ``e^(e log x)`` with ``log x`` carried as a double-double (the argument of the
    exponential keeps its low bits): within 4 ulp wherever ``|e log x| <= 700``.
``vpowexp(x, e, y)`` for ``x >= 0``, ``e > 0``
    ``x^e e^y`` as one exponential ``e^(e log x + y)``, the sum kept exact by a
    two-sum: within 1 ulp of the 80-bit product over the model's ranges (the scalar
    ``x**e * e^y`` is within 2). It is the Eq. 8 rate term ``(s/xmax)^p e^(-g3 |V/vmax|^r)``,
    which then costs one exponential instead of two.
``vtanh(x)``
    ``E / (E + 2)`` with ``E = e^(2|x|) - 1`` from one reduction
    ``2|x| = n ln2 + r``: ``E = 2^n (e^r - 1) + (2^n - 1)`` in one fused multiply-add,
    ``e^r - 1`` from a Taylor polynomial, so that small arguments (``n = 0``) keep
    their relative accuracy. Within 4 ulp.

The element laws call ``fexp(p, x)``, ``fexp_rate(p, g, s)``, ``fexp_rate0(p, g, s)``,
``ftanh(p, x)``, ``fpow(p, x, e)`` and ``fpowexp(p, f, x, e, ex, y)``: for a parameter
array ``p`` they are ``math.exp``, ``math.exp(g * s)``, the same or 1 where ``g = 0``,
``math.tanh``, ``math.pow`` (in Numba the same code as ``x ** e``) and the product
``f * spow(x, e) * ex`` in that order, so the scalar path computes what it always did,
to the bit;
for a :class:`Lane` (one lane's column of a block of lanes) they are the functions above. One
source of the laws serves both paths, and the CUDA kernels too
(:mod:`heavyhaul.integrate.gpu`, where they are libdevice's).
"""

import math
import operator
import warnings

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils, ir_utils
from numba.core.errors import NumbaIRAssumptionWarning
from numba.core.imputils import impl_ret_borrowed
from numba.extending import (intrinsic, lower_builtin, make_attribute_wrapper, models, overload,
                             register_model, type_callable)

LANE_STRIDE = 16  # lanes per block row: the lane kernels' block width


class Lane:
    """Lane ``l`` of the block ``A``, a flat array of rows of ``LANE_STRIDE`` lanes
    (quantities by lanes), from row ``l // LANE_STRIDE`` on: ``lane[i]`` is
    ``A[i * LANE_STRIDE + l]``.

    Built in compiled code only (``Lane(P, l)``); a value of two fields, without
    reference counting of its own, so that the loops that use it vectorise."""

    def __init__(self, A, l):
        self.A, self.l = A, l


class LaneType(types.Type):
    def __init__(self, arr):
        self.arr = arr
        super().__init__(name=f"Lane({arr})")


def _lane_aliases(lhs, args, alias_map, arg_aliases):
    """``Lane(A, l)`` is a view of ``A``. Numba's dead-code elimination (run on the IR
    after inlining) keeps a store only if its target may alias something live, and it
    knows no alias of a call's result but numpy's; without this, the envelope gear's
    state committed through a Lane that is not read again in the same function was
    dropped, so the lane kernels ran the gear with its initial force state
    (``tests/test_lanes.py::test_envelope_gear_lanes_equal_the_scalar_path``)."""
    ir_utils._add_alias(lhs, args[0].name, alias_map, arg_aliases)


ir_utils.alias_func_extensions[("Lane", __name__)] = _lane_aliases


@register_model(LaneType)
class _LaneModel(models.StructModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, [("A", fe_type.arr), ("l", types.intp)])


make_attribute_wrapper(LaneType, "A", "A")
make_attribute_wrapper(LaneType, "l", "l")


@type_callable(Lane)
def _type_lane(context):
    def typer(A, l):
        if isinstance(A, types.Array) and A.ndim == 1 and isinstance(l, types.Integer):
            return LaneType(A)
    return typer


@lower_builtin(Lane, types.Array, types.Integer)
def _make_lane(context, builder, sig, args):
    lane = cgutils.create_struct_proxy(sig.return_type)(context, builder)
    lane.A = args[0]
    lane.l = context.cast(builder, args[1], sig.args[1], types.intp)
    return impl_ret_borrowed(context, builder, sig.return_type, lane._getvalue())


@intrinsic
def _bits_to_float(typingctx, x):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


@intrinsic
def _float_to_bits(typingctx, x):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c with one rounding (llvm.fma: an instruction on x86-64 with FMA)."""
    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        f = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]),
                                           "llvm.fma.f64")
        return builder.call(f, args)
    return types.float64(types.float64, types.float64, types.float64), codegen


LOG2E = 1.4426950408889634
LN2_HI = 6.93147180369123816490e-01  # low 32 bits zero: n * LN2_HI is exact for |n| < 2^20
LN2_LO = 1.90821492927058770002e-10
SHIFT = 6755399441055744.0  # 1.5 * 2^52: x + SHIFT rounds x to an integer in the low bits
SHIFT_BITS = 0x4338000000000000
SQRT2 = 1.4142135623730951
MANTISSA = 0x000FFFFFFFFFFFFF
ONE_BITS = 0x3FF0000000000000


@njit(inline="always")
def _exp_reduced(r):
    """e^r for |r| <= ln2/2 (plus a little): Taylor polynomial of degree 13."""
    q = 1.0 / 6227020800.0
    q = q * r + 1.0 / 479001600.0
    q = q * r + 1.0 / 39916800.0
    q = q * r + 1.0 / 3628800.0
    q = q * r + 1.0 / 362880.0
    q = q * r + 1.0 / 40320.0
    q = q * r + 1.0 / 5040.0
    q = q * r + 1.0 / 720.0
    q = q * r + 1.0 / 120.0
    q = q * r + 1.0 / 24.0
    q = q * r + 1.0 / 6.0
    q = q * r + 0.5
    q = q * r + 1.0
    return q * r + 1.0


@njit(inline="always")
def _exp_dd(x, lo):
    """e^(x + lo), ``lo`` a small correction to ``x``; selects for the range ends."""
    xc = min(max(x, -708.0), 709.782712893384)
    t = xc * LOG2E + SHIFT
    n = t - SHIFT
    r = ((xc - n * LN2_HI) - n * LN2_LO) + lo
    # 2^(n-1), times 2 after the product: 2^n itself overflows at n = 1024
    scale = _bits_to_float((_float_to_bits(t) - SHIFT_BITS + 1022) << 52)
    res = _exp_reduced(r) * scale * 2.0
    res = res if x >= -708.0 else 0.0
    res = res if x <= 709.782712893384 else math.inf  # ln of the largest double
    return res if x == x else x


@njit(inline="always")
def vexp(x):
    """e^x, branch-free (see the module docstring for its accuracy)."""
    return _exp_dd(x, 0.0)


@njit(inline="always")
def _log_dd(x):
    """log x as ``hi + lo`` for finite x > 0 (subnormals scaled first)."""
    tiny = x < 2.2250738585072014e-308
    xs = x * 18014398509481984.0 if tiny else x  # 2^54
    bits = _float_to_bits(xs)
    k = (bits >> 52) - (1023 + 54 if tiny else 1023)
    m = _bits_to_float((bits & MANTISSA) | ONE_BITS)  # [1, 2)
    big = m > SQRT2
    m = m * 0.5 if big else m
    kf = float(k + 1 if big else k)
    f = m - 1.0  # exact (Sterbenz)
    s = f / (2.0 + f)
    z = s * s
    # log(1 + f) = f - f^2/2 + s (f^2/2 + R), R = sum 2 z^i / (2i + 1)
    R = 2.0 / 23.0
    R = R * z + 2.0 / 21.0
    R = R * z + 2.0 / 19.0
    R = R * z + 2.0 / 17.0
    R = R * z + 2.0 / 15.0
    R = R * z + 2.0 / 13.0
    R = R * z + 2.0 / 11.0
    R = R * z + 2.0 / 9.0
    R = R * z + 2.0 / 7.0
    R = R * z + 2.0 / 5.0
    R = R * z + 2.0 / 3.0
    R = R * z
    hf = 0.5 * f
    hfsq = hf * f
    e1 = _fma(hf, f, -hfsq)  # hfsq + e1 = f^2/2 exactly
    a = f - hfsq
    e2 = (f - a) - hfsq  # |f| >= |hfsq|: a + e2 = f - hfsq exactly
    c = s * (hfsq + R)
    kh = kf * LN2_HI
    hi = kh + a
    bb = hi - kh
    e3 = (kh - (hi - bb)) + (a - bb)  # two-sum: hi + e3 = kh + a
    return hi, e3 + ((e2 - e1) + c + kf * LN2_LO)


@njit(inline="always")
def vpow(x, e):
    """x^e for x >= 0, branch-free (nan for x < 0 or nan; see the module docstring)."""
    hi, lo = _log_dd(x)
    yh = e * hi
    yl = _fma(e, hi, -yh) + e * lo
    res = _exp_dd(yh, yl)
    at0 = 0.0 if e > 0.0 else (1.0 if e == 0.0 else math.inf)
    res = res if x > 0.0 else at0
    res = res if x < math.inf else (math.inf if e > 0.0 else (1.0 if e == 0.0 else 0.0))
    res = res if x >= 0.0 else math.nan
    return res if e == e else e


@njit(inline="always")
def vpowexp(x, e, y):
    """x^e e^y for x >= 0, e > 0, as one exponential ``e^(e log x + y)``, branch-free:
    ``log x`` a double-double as in :func:`vpow`, ``y`` added by an exact two-sum."""
    hi, lo = _log_dd(x)
    yh = e * hi
    yl = _fma(e, hi, -yh) + e * lo
    sh = yh + y
    bb = sh - yh
    sl = (yh - (sh - bb)) + (y - bb)  # sh + sl = yh + y exactly
    res = _exp_dd(sh, sl + yl)
    res = res if x > 0.0 else 0.0
    res = res if x < math.inf else math.inf
    return res if x == x else x


@njit(inline="always")
def _expm1_small(b):
    """e^b - 1 for |b| <= ln2/2 (plus a little): Taylor polynomial of degree 14."""
    q = 1.0 / 87178291200.0
    q = q * b + 1.0 / 6227020800.0
    q = q * b + 1.0 / 479001600.0
    q = q * b + 1.0 / 39916800.0
    q = q * b + 1.0 / 3628800.0
    q = q * b + 1.0 / 362880.0
    q = q * b + 1.0 / 40320.0
    q = q * b + 1.0 / 5040.0
    q = q * b + 1.0 / 720.0
    q = q * b + 1.0 / 120.0
    q = q * b + 1.0 / 24.0
    q = q * b + 1.0 / 6.0
    q = q * b + 0.5
    q = q * b + 1.0
    return q * b


@njit(inline="always")
def vtanh(x):
    """tanh x, branch-free (see the module docstring for its accuracy)."""
    a = abs(x)
    b = 2.0 * min(a, 40.0)
    t = b * LOG2E + SHIFT
    n = t - SHIFT  # b = n ln2 + r, n >= 0
    r = (b - n * LN2_HI) - n * LN2_LO
    scale = _bits_to_float((_float_to_bits(t) - SHIFT_BITS + 1023) << 52)  # 2^n
    E = _fma(scale, _expm1_small(r), scale - 1.0)  # e^b - 1 = 2^n (e^r - 1) + 2^n - 1
    th = E / (E + 2.0)
    th = th if x >= 0.0 else -th
    return th if x == x else x


def fexp(p, x):
    """e^x as the caller's parameter carrier computes it: ``math.exp`` for an array,
    :func:`vexp` for a :class:`Lane`."""
    return math.exp(x)


def ftanh(p, x):
    """tanh x: ``math.tanh`` for an array, :func:`vtanh` for a :class:`Lane`."""
    return math.tanh(x)


def fpow(p, x, e):
    """x^e (x >= 0): ``math.pow(x, e)`` (the same as ``x ** e``) for an array, :func:`vpow`
    for a :class:`Lane`."""
    return x**e


def fexp_rate(p, g, s):
    """``e^(g s)``: ``math.exp(g * s)`` for an array; for a :class:`Lane` 1 where
    ``g = 0`` (the same value), so that a lane kernel that takes a zero ``g`` as a
    constant compiles the exponential out (``lanes.zero_slots``: both gear presets'
    g2 is 0)."""
    return math.exp(g * s)


def fexp_rate0(p, g, s):
    """``fexp_rate`` with the scalar path's call skipped where ``g = 0``: 1, the value
    of ``math.exp(0 * s)`` for a finite ``s``. For the bracket's second exponential (both
    gear presets' g2 is 0: two of an Eq. 8 evaluation's five exponentials); the first
    keeps ``fexp_rate``, as a choice there would move its multiply-add (the generated
    kernel contracts ``F0 + F1 e^(g1 s)`` into one) and so its last bit."""
    return 1.0 if g == 0.0 else math.exp(g * s)


def fpowexp(p, f, x, e, ex, y):
    """``f sgn(x) |x|^e e^y`` with ``ex = e^y`` given: for an array the scalar path's own
    product ``f * spow(x, e) * ex`` (``e = 1`` skips the power), for a :class:`Lane` one
    exponential (:func:`vpowexp`) instead of the power's and ``e^y``'s."""
    a = x if e == 1.0 else math.pow(abs(x), e)
    return f * (a if x >= 0.0 or e == 1.0 else -a) * ex


# Numba's pedantic SSA check warns about the inlined overloads below ("variable ... is
# not in scope", on their branches' merged values): an internal note, not about the
# user's code. (A block that records every warning would show them again:
# heavyhaul.errors.recorded_warnings keeps them out.)
warnings.filterwarnings("ignore", category=NumbaIRAssumptionWarning,
                        message=r".*_f(exp|tanh|pow|powexp|exp_rate0?)__locals__(lane|scalar)")


def _is_lane(t):
    """A lane's parameters: a tuple of floats (the lane kernels load a lane's column
    of the block into one, so that no law loads from memory under a condition, which
    LLVM cannot turn into a select), or a :class:`Lane`."""
    return isinstance(t, LaneType) or (isinstance(t, types.UniTuple)
                                       and t.dtype == types.float64)


@overload(fexp, inline="always")
def _fexp(p, x):
    if _is_lane(p):
        def lane(p, x):
            return vexp(x)
        return lane

    def scalar(p, x):
        return math.exp(x)
    return scalar


@overload(ftanh, inline="always")
def _ftanh(p, x):
    if _is_lane(p):
        def lane(p, x):
            return vtanh(x)
        return lane

    def scalar(p, x):
        return math.tanh(x)
    return scalar


@overload(fpow, inline="always")
def _fpow(p, x, e):
    if _is_lane(p):
        def lane(p, x, e):
            return vpow(x, e)
        return lane

    def scalar(p, x, e):
        # math.pow: the same llvm.pow as ``x**e`` on the CPU; numba-cuda 0.30 cannot
        # lower a binary operator inside an inlined overload (its IR's undefined marker
        # is not numba.core's), math.pow it lowers to libdevice's pow
        return math.pow(x, e)
    return scalar


@overload(fexp_rate, inline="always", target="cpu")
def _fexp_rate(p, g, s):
    if _is_lane(p):
        def lane(p, g, s):
            return 1.0 if g == 0.0 else vexp(g * s)
        return lane

    def scalar(p, g, s):
        return math.exp(g * s)
    return scalar


@overload(fexp_rate0, inline="always", target="cpu")
def _fexp_rate0(p, g, s):
    if _is_lane(p):
        def lane(p, g, s):  # fexp_rate's own
            return 1.0 if g == 0.0 else vexp(g * s)
        return lane

    def scalar(p, g, s):
        return 1.0 if g == 0.0 else math.exp(g * s)
    return scalar


@overload(fpowexp, inline="always", target="cpu")
def _fpowexp(p, f, x, e, ex, y):
    if _is_lane(p):
        def lane(p, f, x, e, ex, y):
            a = vpowexp(abs(x), e, y)
            return f * (a if x >= 0.0 else -a)
        return lane

    def scalar(p, f, x, e, ex, y):
        return f * _spow_scalar(x, e) * ex
    return scalar


# On a CUDA device the same scalar products, not inlined: numba-cuda 0.30 cannot lower a
# binary operator on an inlined overload's arguments (see ``_fpow``).
@overload(fexp_rate, target="cuda")
def _fexp_rate_cuda(p, g, s):
    def scalar(p, g, s):
        return math.exp(g * s)
    return scalar


@overload(fexp_rate0, target="cuda")
def _fexp_rate0_cuda(p, g, s):
    def scalar(p, g, s):
        return math.exp(g * s)
    return scalar


@overload(fpowexp, target="cuda")
def _fpowexp_cuda(p, f, x, e, ex, y):
    def scalar(p, f, x, e, ex, y):
        return f * _spow_scalar(x, e) * ex
    return scalar


@njit(inline="always")
def _spow_scalar(x, e):
    """``elements._spow`` on the scalar path, as it reads there (so that the product,
    and the multiply-adds LLVM contracts around it, are the same bits as before)."""
    if e == 1.0:
        return x
    a = math.pow(abs(x), e)
    return a if x >= 0.0 else -a


@overload(operator.getitem)
def _lane_get(lane, i):
    if _is_lane(lane):
        def get(lane, i):
            return lane.A[i * LANE_STRIDE + lane.l]
        return get


@overload(operator.setitem)
def _lane_set(lane, i, v):
    if _is_lane(lane):
        def put(lane, i, v):
            lane.A[i * LANE_STRIDE + lane.l] = v
        return put
