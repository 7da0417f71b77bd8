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

The bodies' state goes in by writing the ``cpBody`` fields the setters write (position and its
transform, velocity, force), not through ``cpBodySetPosition`` / ``SetVelocity`` / ``SetForce``:
each setter calls ``cpBodyActivate``, which walks the body's arbiters to reset sleep timers, and
at 4000 pedestrians in a jam that walk was 3 % of a substep. The fields' offsets are found by
setting known values on a probe body and checked by reading them back through Pymunk's getters
(:func:`body_layout`); the writes are the setters' arithmetic for bodies without a centre of
gravity offset and at angle 0 (the world's discs: infinite moment, never rotated) in a space
that never sleeps, where the sleep timers are never read. Anything else takes the setters.
"""

from __future__ import annotations

import functools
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


_PROBE = {"position": (1234.5, -6789.25), "velocity": (3.125, -4.0625), "force": (17.5, -19.75)}


def _offsets_of(raw, value: tuple[float, float], words: int) -> list[int]:
    return [8 * k for k in range(words - 1) if (raw[k], raw[k + 1]) == value]


@functools.lru_cache(maxsize=1)
def body_layout() -> tuple[int, int, int, int] | None:
    """Byte offsets in ``cpBody`` of (position, transform's translation, velocity, force),
    found on a probe body and checked by writing other values there and reading them through
    Pymunk's getters; None if the layout is not the expected one (the setters are used then)."""
    body = pymunk.Body(70.0, float("inf"))
    for name, value in _PROBE.items():
        setattr(body, name, value)
    raw = ffi.cast("double *", body._body)
    words = 32  # cpBody's fields up to its transform (Chipmunk 7: 184 bytes)
    pos = _offsets_of(raw, _PROBE["position"], words)  # cpBody.p and transform (tx, ty)
    vel = _offsets_of(raw, _PROBE["velocity"], words)
    force = _offsets_of(raw, _PROBE["force"], words)
    if len(pos) != 2 or len(vel) != 1 or len(force) != 1:
        return None
    layout = (pos[0], pos[1], vel[0], force[0])
    check = {"position": (-2.5, 7.75), "velocity": (0.5, 0.25), "force": (-3.0, 9.5)}
    for (name, (x, y)), offsets in zip(check.items(), (pos, vel, force), strict=True):
        for off in offsets:
            raw[off // 8], raw[off // 8 + 1] = x, y
        if tuple(getattr(body, name)) != (x, y):
            return None
    return layout


def _direct_bodies(space: pymunk.Space, ids: np.ndarray) -> np.ndarray | None:
    """``cpBody`` addresses in the space's iteration order if every body may take direct
    writes (see the module doc), else None."""
    if space.sleep_time_threshold != float("inf"):
        return None
    by_id = {b.id: b for b in (*space.bodies, space.static_body)}
    bodies = [by_id.get(int(i)) for i in ids]
    for b in bodies:
        if (
            b is None
            or b.angle != 0.0
            or b.angular_velocity != 0.0
            or tuple(b.center_of_gravity) != (0.0, 0.0)
            or (b.body_type == pymunk.Body.DYNAMIC and b.moment != float("inf"))
        ):
            return None
    return np.array([_address(b._body) for b in bodies], dtype=np.uint64)


@dataclass
class NativeSpace:
    """Addresses a kernel needs to step ``space`` and move its bodies' state (see module doc).

    ``addresses`` (int64): [cpSpaceStep, cpSpaceEachBody, cpSpaceEachCachedArbiter,
    set iterator, get iterator, arbiter iterator, space, set data, get data, arbiter data,
    set float array struct, get float array struct, arbiter int array struct, cpBody
    addresses (0: use the set iterator), their count, the four :func:`body_layout` offsets].
    The float array ``set_values`` (n_bodies * 6: position, velocity, force) is written into
    the bodies in the space's iteration order; the get and arbiter arrays are Pymunk's own
    (they grow by realloc, so kernels read their pointer and length from the array structs
    after each call). Build it again whenever bodies are added, removed or change type.
    """

    addresses: np.ndarray
    set_values: np.ndarray
    _keep: tuple  # cffi objects that must outlive the addresses
    body_ids: np.ndarray | None = None  # Body.id of each row, in the space's iteration order

    @staticmethod
    def create(space: pymunk.Space, n_bodies: int, direct: bool = True) -> NativeSpace:
        ids_buf = pb.Buffer()
        pb.get_space_bodies(space, pb.BodyFields.BODY_ID, ids_buf)
        ids = np.frombuffer(ids_buf.int_buf(), dtype=np.uintp)
        layout = body_layout() if direct and ids.size == n_bodies else None
        bodies = _direct_bodies(space, ids) if layout is not None else None
        if bodies is None:
            layout, bodies = (0, 0, 0, 0), np.zeros(0, np.uint64)
        set_buf, get_buf, arb_buf = pb.Buffer(), pb.Buffer(), pb.Buffer()
        values = np.zeros(n_bodies * 6)
        set_buf.set_float_buf(values)
        fields = {
            "set": pb.BodyFields.POSITION | pb.BodyFields.VELOCITY | pb.BodyFields.FORCE,
            "get": pb.BodyFields.POSITION | pb.BodyFields.VELOCITY,
            "arb": pb.ArbiterFields.BODY_A_ID
            | pb.ArbiterFields.BODY_B_ID
            | pb.ArbiterFields.CONTACT_COUNT,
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
                bodies.ctypes.data if bodies.size else 0,
                bodies.size,
                *layout,
            ],
            dtype=np.uint64,
        )
        assert ffi.offsetof("pmFloatArray", "num") == 0 and ffi.offsetof("pmFloatArray", "arr") == 8
        assert ffi.offsetof("pmIntArray", "num") == 0 and ffi.offsetof("pmIntArray", "arr") == 8
        keep = (space, set_buf, get_buf, arb_buf, data, bodies)
        return NativeSpace(addresses, values, keep, ids.copy())

    @property
    def direct(self) -> bool:
        """Whether the bodies' state is written into their fields (else by the setters)."""
        return bool(self.addresses[13])


@numba.njit(cache=True)
def _write_bodies(addr):
    """``set_values`` into the bodies' fields: what cpBodySetPosition (p = 0 + position, the
    transform's translation = p - 0 for a body at angle 0 without a centre of gravity offset),
    cpBodySetVelocity and cpBodySetForce write, less their ``cpBodyActivate``."""
    n = int(addr[14])
    bodies = numba.carray(uintp_pointer(addr[13]), n)
    ptr = numba.carray(uintp_pointer(addr[10] + 8), 1)[0]
    vals = numba.carray(f64_pointer(ptr), 6 * n)
    off_p, off_t, off_v, off_f = addr[15], addr[16], addr[17], addr[18]
    for k in range(n):
        px = 0.0 + vals[6 * k]
        py = 0.0 + vals[6 * k + 1]
        p = numba.carray(f64_pointer(bodies[k] + off_p), 2)
        p[0] = px
        p[1] = py
        t = numba.carray(f64_pointer(bodies[k] + off_t), 2)
        t[0] = px - 0.0
        t[1] = py - 0.0
        v = numba.carray(f64_pointer(bodies[k] + off_v), 2)
        v[0] = vals[6 * k + 2]
        v[1] = vals[6 * k + 3]
        f = numba.carray(f64_pointer(bodies[k] + off_f), 2)
        f[0] = vals[6 * k + 4]
        f[1] = vals[6 * k + 5]


@numba.njit(cache=True)
def step_space(addr, dt, get_out):
    """Write ``set_values`` into every body, step the space by dt, read every body back.

    ``get_out`` (n_bodies, 4) receives [x, y, vx, vy] per body in Pymunk's iteration order.
    """
    if addr[13]:
        _write_bodies(addr)
    else:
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
def arbiter_rows(addr):
    """(n_arbiters, 3) [body a id, body b id, contact points] (ids: Pymunk's ``Body.id``) of
    the space's cached arbiters. Chipmunk keeps an arbiter cached for two steps after its
    shapes part (``collision_persistence``), with no contact points then: only rows with
    points touched in the last step."""
    a = numba.carray(i32_pointer(addr[12]), 1)
    a[0] = 0
    call_each(addr[2], addr[6], addr[5], addr[9])
    num = a[0]
    ptr = numba.carray(uintp_pointer(addr[12] + 8), 1)[0]
    return numba.carray(uintp_pointer(ptr), num).reshape(num // 3, 3)
