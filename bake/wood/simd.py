"""The bilinear taps as 4-lane vector code: a specimen pixel is four float32 (rgb + L, `prepare_specimen`),
so one tap is four 16-byte loads and a few vector multiplies and adds instead of twelve scalar loads and
thirty-odd scalar operations. numba has no vector types and LLVM does not find this on its own (its SLP
vectoriser is off in numba), so the taps are written in LLVM IR through `numba.extending.intrinsic`.

Each lane runs exactly the scalar expressions of `bake.wood.model.bilerp` and eq. 3's blend (plain
multiplies and adds in the same order, no fused multiply-add), so the results equal the scalar taps'
bit for bit; the tests compare them.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_F32 = ir.FloatType()
_V4 = ir.VectorType(_F32, 4)
_I64 = ir.IntType(64)


def _splat(builder, x):
    """x in all four lanes."""
    v = ir.Constant(_V4, ir.Undefined)
    for k in range(4):
        v = builder.insert_element(v, x, ir.Constant(ir.IntType(32), k))
    return v


def _load4(builder, ptr, off):
    """The four float32 at ptr[off:off + 4] as a vector."""
    return builder.load(builder.bitcast(builder.gep(ptr, [off]), _V4.as_pointer()), align=4)


def _tap(builder, data, row, j0, i0, fx, fy):
    """Bilinear tap of pixel (i0, j0) and its right and upper neighbours at fractions (fx, fy): the four
    channels of `bilerp` ((c00 gx + c10 fx) gy + (c01 gx + c11 fx) fy, gx = 1 - fx, gy = 1 - fy)."""
    one = ir.Constant(_F32, 1.0)
    four = ir.Constant(_I64, 4)
    base = builder.add(builder.mul(j0, row), builder.mul(i0, four))
    up = builder.add(base, row)
    c00, c10 = _load4(builder, data, base), _load4(builder, data, builder.add(base, four))
    c01, c11 = _load4(builder, data, up), _load4(builder, data, builder.add(up, four))
    fxv, gxv = _splat(builder, fx), _splat(builder, builder.fsub(one, fx))
    fyv, gyv = _splat(builder, fy), _splat(builder, builder.fsub(one, fy))
    lo = builder.fadd(builder.fmul(c00, gxv), builder.fmul(c10, fxv))
    hi = builder.fadd(builder.fmul(c01, gxv), builder.fmul(c11, fxv))
    return builder.fadd(builder.fmul(lo, gyv), builder.fmul(hi, fyv))


def _arrays(context, builder, signature, args):
    """The specimen's data pointer and floats per row, and the output's data pointer."""
    spec = context.make_array(signature.args[0])(context, builder, args[0])
    out = context.make_array(signature.args[-2])(context, builder, args[-2])
    row = builder.mul(builder.extract_value(spec.shape, 1), ir.Constant(_I64, 4))
    return spec.data, row, out.data


def _typed(spec4, out):
    """Whether the arrays are what the vector code addresses: C-ordered float32, pixels of four channels."""
    return all(isinstance(a, types.Array) and a.layout == "C" and a.dtype == types.float32 for a in (spec4, out)) \
        and spec4.ndim == 3 and out.ndim == 2


def _store(builder, out, s, v):
    builder.store(v, builder.bitcast(builder.gep(out, [builder.mul(s, ir.Constant(_I64, 4))]), _V4.as_pointer()),
                  align=4)


@intrinsic
def tap4(typingctx, spec4, j0, i0, fx, fy, out, s):
    """out[s, 0:4] = the bilinear tap of the prepared specimen spec4 ((H+3, W+3, 4) float32, C order) at
    `tap_axis` indices j0, i0 (int64) and float32 fractions fx, fy; out is (N, 4) float32, C order."""
    if not _typed(spec4, out):
        return None
    sig = types.void(spec4, j0, i0, fx, fy, out, s)

    def codegen(context, builder, signature, args):
        data, row, dst = _arrays(context, builder, signature, args)
        _store(builder, dst, args[6], _tap(builder, data, row, args[1], args[2], args[3], args[4]))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def blend4(typingctx, spec4, j0, i0, fx, i2, fx2, fy, wt, out, s):
    """out[s, 0:4] = tap(i0, fx) wt + tap(i2, fx2) (1 - wt) on row j0 at fy (eq. 3: the two half-lookups
    blended by theta / pi); arguments as `tap4`'s, wt float32."""
    if not _typed(spec4, out):
        return None
    sig = types.void(spec4, j0, i0, fx, i2, fx2, fy, wt, out, s)

    def codegen(context, builder, signature, args):
        data, row, dst = _arrays(context, builder, signature, args)
        j0_, i0_, fx_, i2_, fx2_, fy_, wt_ = args[1:8]
        t1 = _tap(builder, data, row, j0_, i0_, fx_, fy_)
        t2 = _tap(builder, data, row, j0_, i2_, fx2_, fy_)
        q = builder.fsub(ir.Constant(_F32, 1.0), wt_)
        _store(builder, dst, args[9], builder.fadd(builder.fmul(t1, _splat(builder, wt_)),
                                                   builder.fmul(t2, _splat(builder, q))))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def sum4(typingctx, col, s0, s1):
    """The four channel sums of col[s0:s1] ((N, 4) float32, C order) as a 4-tuple, each lane summed in
    order s0, s0 + 1, ... (the scalar loop's order, so the same float32 values)."""
    if not (isinstance(col, types.Array) and col.layout == "C" and col.dtype == types.float32 and col.ndim == 2):
        return None
    sig = types.UniTuple(types.float32, 4)(col, s0, s1)

    def codegen(context, builder, signature, args):
        arr = context.make_array(signature.args[0])(context, builder, args[0])
        acc = cgutils.alloca_once_value(builder, ir.Constant(_V4, [0.0] * 4))
        s0_ = context.cast(builder, args[1], signature.args[1], types.int64)
        s1_ = context.cast(builder, args[2], signature.args[2], types.int64)
        with cgutils.for_range_slice(builder, s0_, s1_, ir.Constant(_I64, 1), inc=True) as (s, _):
            v = _load4(builder, arr.data, builder.mul(s, ir.Constant(_I64, 4)))
            builder.store(builder.fadd(builder.load(acc), v), acc)
        total = builder.load(acc)
        lanes = [builder.extract_element(total, ir.Constant(ir.IntType(32), k)) for k in range(4)]
        return context.make_tuple(builder, signature.return_type, lanes)

    return sig, codegen
