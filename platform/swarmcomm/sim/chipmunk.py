"""Chipmunk, the physics library inside pymunk, called from compiled (numba) code.

A control step is several physics sub-steps, and each sub-step reads every robot's velocity,
sets its wheel force and torque, and steps the space. Through pymunk's Python API that is a
few calls per sub-step whose Python overhead, at the training's 16 arenas, is larger than
Chipmunk's own work. Here a kernel reads and writes the bodies' fields in place and calls
``cpSpaceStep`` itself, so a whole control step is one call from Python.

What it relies on, checked when a world is built (`check_space`, `check_body_layout`):

- the offsets of ``cpBody``'s fields (Chipmunk 7, as pymunk 7.3 builds it; pymunk's cffi module
  leaves the struct opaque), verified against pymunk's getters on a probe body;
- sleeping disabled (pymunk's default), so that writing a force directly equals
  ``cpBodySetForce`` (which also resets the body's idle time, read only when bodies may sleep);
- no collision handlers, post-step callbacks or additions while stepping: pymunk's
  ``Space.step`` wraps ``cpSpaceStep`` only to run those.
"""

import ctypes

import pymunk
import pymunk._chipmunk as _chipmunk
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

# Byte offsets of cpBody's fields (all cpFloat = double; a cpVect is two).
POSITION = 64  # p.x, p.y
VELOCITY = 80  # v.x, v.y
FORCE = 96  # f.x, f.y
ANGLE = 112
ANGULAR_VELOCITY = 120
TORQUE = 128

_LIBRARY = ctypes.CDLL(_chipmunk.__file__)  # the library pymunk loaded: the same symbols
SPACE_STEP = ctypes.cast(_LIBRARY.cpSpaceStep, ctypes.c_void_p).value
"""The address of ``cpSpaceStep(cpSpace *, cpFloat dt)``, for `space_step`."""


def address(handle) -> int:
    """The address of a pymunk object's Chipmunk struct (``body._body``, ``space._space``)."""
    return int(_chipmunk.ffi.cast("uintptr_t", handle))


@intrinsic
def load(typingctx, at):
    """The double at address ``at``."""

    def codegen(context, builder, signature, args):
        return builder.load(builder.inttoptr(args[0], ir.DoubleType().as_pointer()))

    return types.float64(types.uintp), codegen


@intrinsic
def store(typingctx, at, value):
    """Write the double ``value`` at address ``at``."""

    def codegen(context, builder, signature, args):
        builder.store(args[1], builder.inttoptr(args[0], ir.DoubleType().as_pointer()))
        return context.get_dummy_value()

    return types.void(types.uintp, types.float64), codegen


@intrinsic
def space_step(typingctx, function, space, dt):
    """Call ``cpSpaceStep`` at address ``function`` (`SPACE_STEP`) on the space at ``space``.

    The function's address is an argument, not a constant, so that kernels calling this stay
    cacheable."""

    def codegen(context, builder, signature, args):
        pointer = ir.IntType(8).as_pointer()
        kind = ir.FunctionType(ir.VoidType(), [pointer, ir.DoubleType()])
        step = builder.inttoptr(args[0], kind.as_pointer())
        builder.call(step, [builder.inttoptr(args[1], pointer), args[2]])
        return context.get_dummy_value()

    return types.void(types.uintp, types.uintp, types.float64), codegen


def check_body_layout() -> None:
    """Raise unless the field offsets above are where this pymunk keeps a body's state."""
    body = pymunk.Body(1.0, 1.0)
    body.position, body.velocity, body.force = (1.5, 2.5), (3.5, 4.5), (5.5, 6.5)
    body.angle, body.angular_velocity, body.torque = 7.5, 8.5, 9.5
    raw = _chipmunk.ffi.buffer(body._body, TORQUE + 8)
    read = ctypes.c_double.from_buffer_copy
    fields = [
        (POSITION, 1.5),
        (POSITION + 8, 2.5),
        (VELOCITY, 3.5),
        (VELOCITY + 8, 4.5),
        (FORCE, 5.5),
        (FORCE + 8, 6.5),
        (ANGLE, 7.5),
        (ANGULAR_VELOCITY, 8.5),
        (TORQUE, 9.5),
    ]
    for offset, expected in fields:
        if read(raw[offset : offset + 8]).value != expected:
            raise RuntimeError(
                f"cpBody's layout differs from what swarmcomm.sim.chipmunk expects (pymunk "
                f"{pymunk.version}); check the pinned pymunk version"
            )


def check_space(space: pymunk.Space) -> None:
    """Raise unless ``space`` may be stepped by `space_step` as pymunk's ``Space.step`` would."""
    if space.sleep_time_threshold != float("inf"):
        raise ValueError("bodies may sleep in this space: forces must go through pymunk")
    if space.threaded:
        raise ValueError("a threaded space steps with cpHastySpaceStep, not cpSpaceStep")
    if space._handlers or space._post_step_callbacks:
        raise ValueError("collision handlers and post-step callbacks run in pymunk's Space.step")
    for body in space.bodies:  # what pymunk's Space.step asserts once
        if body.body_type == pymunk.Body.DYNAMIC and not (
            0 < body.mass < float("inf") and body.moment > 0
        ):
            raise ValueError(f"dynamic body {body} needs a finite mass > 0 and a moment > 0")
