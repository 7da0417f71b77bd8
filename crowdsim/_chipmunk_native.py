"""Calling Chipmunk (Pymunk's C library) from numba kernels, so a substep needs no Python.

Pymunk's batch API (``pymunk.batch``) moves every body's state through one C call, but each
call still costs a few microseconds of Python, and a small crowd's whole substep is about as
long. The world's kernels therefore call the same C functions Pymunk calls, through their
addresses: ``cpSpaceStep`` and ``cpSpaceEachBody`` / ``cpSpaceEachCachedArbiter`` with
Pymunk's own batch iterators (``pmSpaceBody{Set,Get}IteratorFuncBatched``,
``pmSpaceArbiterIteratorFuncBatched``) and batch buffers. Nothing of Chipmunk is
reimplemented: the physics is Pymunk's, only the Python between the calls is gone.

Only pointers and doubles cross the boundary (no struct passed by value), so the calls are
ABI-safe; addresses are kernel arguments, not compile-time constants, so the kernels are
cached by numba like any other. :class:`NativeSpace` holds the addresses of one space and must
be rebuilt (not pickled) with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import pymunk
import pymunk.batch as pb
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from pymunk._chipmunk import ffi, lib

_I8P = ir.IntType(8).as_pointer()


@intrinsic
def call_each(typingctx, fn, space, iterator, data):
    """fn(space, iterator, data) for ``void f(void *, void *, void *)`` given by address."""
    sig = types.void(types.uintp, types.uintp, types.uintp, types.uintp)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I8P, _I8P])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(a, _I8P) for a in args[1:]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_step(typingctx, fn, space, dt):
    """fn(space, dt) for ``void cpSpaceStep(cpSpace *, cpFloat)`` given by address."""
    sig = types.void(types.uintp, types.uintp, types.float64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, ir.DoubleType()])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], _I8P), args[2]])
        return context.get_dummy_value()

    return sig, codegen


def _pointer_intrinsic(numba_type, llvm_type):
    @intrinsic
    def as_pointer(typingctx, address):
        sig = types.CPointer(numba_type)(types.uintp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], llvm_type.as_pointer())

        return sig, codegen

    return as_pointer


f64_pointer = _pointer_intrinsic(types.float64, ir.DoubleType())
uintp_pointer = _pointer_intrinsic(types.uintp, ir.IntType(64))
i64_pointer = _pointer_intrinsic(types.int64, ir.IntType(64))
i32_pointer = _pointer_intrinsic(types.int32, ir.IntType(32))
bool_pointer = _pointer_intrinsic(types.boolean, ir.IntType(8))  # numpy's bool: one byte


def _address(cdata) -> int:
    return int(ffi.cast("uintptr_t", cdata))


@dataclass
class NativeSpace:
    """Addresses a kernel needs to step ``space`` and move its bodies' state (see module doc).

    ``addresses`` (int64): [cpSpaceStep, cpSpaceEachBody, cpSpaceEachCachedArbiter,
    set iterator, get iterator, arbiter iterator, space, set data, get data, arbiter data,
    set float array struct, get float array struct, arbiter int array struct]. The float
    array ``set_values`` (n_bodies * 6: position, velocity, force) is read by the set iterator;
    the get and arbiter arrays are Pymunk's own (they grow by realloc, so kernels read their
    pointer and length from the array structs after each call).
    """

    addresses: np.ndarray
    set_values: np.ndarray
    _keep: tuple  # cffi objects that must outlive the addresses

    @staticmethod
    def create(space: pymunk.Space, n_bodies: int) -> NativeSpace:
        set_buf, get_buf, arb_buf = pb.Buffer(), pb.Buffer(), pb.Buffer()
        values = np.zeros(n_bodies * 6)
        set_buf.set_float_buf(values)
        fields = {
            "set": pb.BodyFields.POSITION | pb.BodyFields.VELOCITY | pb.BodyFields.FORCE,
            "get": pb.BodyFields.POSITION | pb.BodyFields.VELOCITY,
            "arb": pb.ArbiterFields.BODY_A_ID | pb.ArbiterFields.BODY_B_ID,
        }
        data = {}
        for name, buf in (("set", set_buf), ("get", get_buf), ("arb", arb_buf)):
            d = ffi.new("pmBatchedData *")
            d.fields = fields[name].value
            d.floatArray = buf._float_arr
            d.intArray = buf._int_arr
            data[name] = d
        addresses = np.array(
            [
                _address(ffi.addressof(lib, "cpSpaceStep")),
                _address(ffi.addressof(lib, "cpSpaceEachBody")),
                _address(ffi.addressof(lib, "cpSpaceEachCachedArbiter")),
                _address(ffi.addressof(lib, "pmSpaceBodySetIteratorFuncBatched")),
                _address(ffi.addressof(lib, "pmSpaceBodyGetIteratorFuncBatched")),
                _address(ffi.addressof(lib, "pmSpaceArbiterIteratorFuncBatched")),
                _address(space._space),
                _address(data["set"]),
                _address(data["get"]),
                _address(data["arb"]),
                _address(set_buf._float_arr),
                _address(get_buf._float_arr),
                _address(arb_buf._int_arr),
            ],
            dtype=np.uint64,
        )
        assert ffi.offsetof("pmFloatArray", "num") == 0 and ffi.offsetof("pmFloatArray", "arr") == 8
        assert ffi.offsetof("pmIntArray", "num") == 0 and ffi.offsetof("pmIntArray", "arr") == 8
        return NativeSpace(addresses, values, (space, set_buf, get_buf, arb_buf, data))


@numba.njit(cache=True)
def step_space(addr, dt, get_out):
    """Write ``set_values`` into every body, step the space by dt, read every body back.

    ``get_out`` (n_bodies, 4) receives [x, y, vx, vy] per body in Pymunk's iteration order.
    """
    i32 = numba.carray(i32_pointer(addr[10]), 1)
    i32[0] = 0  # the set iterator pops from the start of the array
    call_each(addr[1], addr[6], addr[3], addr[7])
    call_step(addr[0], addr[6], dt)
    g = numba.carray(i32_pointer(addr[11]), 1)
    g[0] = 0  # get appends: start empty
    call_each(addr[1], addr[6], addr[4], addr[8])
    num = g[0]
    ptr = numba.carray(uintp_pointer(addr[11] + 8), 1)[0]
    vals = numba.carray(f64_pointer(ptr), num)
    out = get_out.reshape(-1)
    for k in range(min(num, out.size)):
        out[k] = vals[k]


@numba.njit(cache=True)
def arbiter_bodies(addr):
    """(n_arbiters, 2) body ids (Pymunk's ``Body.id``) of the space's current contacts."""
    a = numba.carray(i32_pointer(addr[12]), 1)
    a[0] = 0
    call_each(addr[2], addr[6], addr[5], addr[9])
    num = a[0]
    ptr = numba.carray(uintp_pointer(addr[12] + 8), 1)[0]
    return numba.carray(uintp_pointer(ptr), num).reshape(num // 2, 2)
