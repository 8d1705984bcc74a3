"""Compiled kernels of the blade-tissue coupling: the substep loop (numba calling MuJoCo's C
API) and the bone contact depth of the coupling's unilateral spring.

One control period of :class:`envs.blade_mujoco.CoupledBladeTissue` is ``frame_skip`` MuJoCo
substeps, each with the cutting model's linearised reaction applied to the blade (the scheme:
docs/coupling.md and the module docstring of :mod:`envs.blade_mujoco`). In Python that loop
cost ~13 us per substep on top of MuJoCo's ~5 us, the largest item of the environment's step
after the FE step; here it is one compiled call per period.

MuJoCo's functions are called through their C entry points in the ``libmujoco`` shared library
that the ``mujoco`` package ships and its bindings use (the same loaded library, so the same
model and data): ``mj_step`` and ``mj_getState`` / ``mj_setState``, with the ``MjModel`` and
``MjData`` addresses the bindings expose (``_address``). The function addresses are passed to
the kernel as integers and called through a pointer of their C signature (the intrinsics
below), so the compiled code holds no absolute address and can be cached on disk. (Passing the
ctypes function objects instead, as numba allows, cost ~0.6 ms of argument typing per call.)
The arrays it reads and writes (qpos, qvel, the blade's row of xfrc_applied, dof_damping, the
warning counters) are the bindings' NumPy views of MjData and MjModel memory.

Frames: project coordinates (x along the blade, z = depth, down) for the reaction, MuJoCo world
(z up) for what is written; ``slide_z = -depth``. Units SI (m, s, N).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from envs.numba_cache import kernel

__all__ = ["MJ_FORWARD", "MUJOCO_C", "RECORD_COLUMNS", "SERVO_ENTRIES", "STATE_SIG", "TIME_SIG",
           "end_period", "ft_reading", "linearised_substeps", "lowest_contact_depth",
           "period_stats", "write_cut_load"]

#: the state a redone substep restores (what the scheme reads back), and the time alone
STATE_SIG = int(mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS
                | mujoco.mjtState.mjSTATE_QVEL)
TIME_SIG = int(mujoco.mjtState.mjSTATE_TIME)


def _load_mujoco_c() -> ctypes.CDLL:
    """The libmujoco of the installed ``mujoco`` package (the one its bindings are linked to)."""
    pkg = Path(mujoco.__file__).resolve().parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(pkg.glob(pattern))
        if found:
            return ctypes.CDLL(str(found[0]))
    raise ImportError(f"no MuJoCo shared library (libmujoco.so*, libmujoco*.dylib, mujoco.dll) "
                      f"in {pkg}: the compiled coupling loop needs it")


def _c_addresses(*names: str) -> tuple[int, ...]:
    lib = _load_mujoco_c()
    return tuple(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value for name in names)


#: addresses of libmujoco's mj_step, mj_getState, mj_setState
MUJOCO_C = _c_addresses("mj_step", "mj_getState", "mj_setState")
#: address of libmujoco's mj_forward
MJ_FORWARD = _c_addresses("mj_forward")[0]


def _as_i64(context, builder, typ, value):
    return context.cast(builder, value, typ, types.int64)


@intrinsic
def _call_model_data(typingctx, fn, m, d):
    """void fn(const mjModel*, mjData*) at address ``fn`` (mj_step), pointers as integers."""
    if not all(isinstance(t, types.Integer) for t in (fn, m, d)):
        return None

    def codegen(context, builder, sig, args):
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.VoidType(), [i64, i64])
        f, mm, dd = (_as_i64(context, builder, t, v) for t, v in zip(sig.args, args))
        builder.call(builder.inttoptr(f, fnty.as_pointer()), [mm, dd])
        return context.get_dummy_value()

    return types.void(fn, m, d), codegen


@intrinsic
def _call_state(typingctx, fn, m, d, buf, spec):
    """void fn(const mjModel*, mjData*, mjtNum*, int) at address ``fn`` (mj_getState,
    mj_setState), pointers as integers."""
    if not all(isinstance(t, types.Integer) for t in (fn, m, d, buf, spec)):
        return None

    def codegen(context, builder, sig, args):
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.VoidType(), [i64, i64, i64, ir.IntType(32)])
        f, mm, dd, bb = (_as_i64(context, builder, t, v) for t, v in zip(sig.args[:4], args[:4]))
        sp = context.cast(builder, args[4], sig.args[4], types.int32)
        builder.call(builder.inttoptr(f, fnty.as_pointer()), [mm, dd, bb, sp])
        return context.get_dummy_value()

    return types.void(fn, m, d, buf, spec), codegen

#: columns of the substep record: time s, depth m, v_z m/s, F_z N, x m, v_x m/s, F_x N, bone
#: spring on (1/0), bone spring force F_b,z N; the state is the substep's end state and the
#: forces are the whole linearised reaction that acted over the substep (its explicit part and
#: the implicit stiffness part -h k v at the end velocity, project sign: F_z < 0 pushes the
#: blade up)
RECORD_COLUMNS = 9

#: entries of the servo array of :func:`linearised_substeps`: commanded velocities (world
#: slide sign), integral gains kp / kv (1/s), anti-windup bounds of the reference lead (m) and
#: the integrated references (world slide coordinates, m) of z and x
SERVO_ENTRIES = 8


@kernel
def write_cut_load(xfrc, arm, fx, fy, fz, mx, my, mz):
    """Write the cutting load on the blade - force (fx, fy, fz) N and moment (mx, my, mz) N m
    about the edge, project frame (x, y, depth) - to ``xfrc`` (6,), the blade's row of
    xfrc_applied: world frame (R = diag(1, -1, -1)), moment about the centre of mass, ``arm``
    (3,) the world vector from the centre of mass to the edge."""
    wx = fx
    wy = -fy
    wz = -fz
    xfrc[0] = wx
    xfrc[1] = wy
    xfrc[2] = wz
    xfrc[3] = mx + arm[1] * wz - arm[2] * wy
    xfrc[4] = -my + arm[2] * wx - arm[0] * wz
    xfrc[5] = -mz + arm[0] * wy - arm[1] * wx


@kernel
def linearised_substeps(mj_step, mj_get_state, mj_set_state, m_addr, d_addr, n, h, qpos, qvel,
                        xfrc, damping, warnings, warn_seen, qz, qx, dz, dx, Fx0, Fy0, Fz0, kx,
                        kz, xn, zn,
                        zc, kb, fric, kt, cap, xa, M, arm, state, state_sig, time_sig,
                        record, ctrl, az, ax, servo):
    """Take ``n`` MuJoCo substeps of ``h`` (s) with the linearised cutting reaction.

    The drives' velocity loops run here, at the substep rate: each substep writes the command
    ``ctrl[a] = v_cmd + g (r - q)`` of the velocity servo (force kv (ctrl - qdot), so the drive
    force is kv (v_cmd - qdot) + kv g (r - q): proportional-integral on the velocity error, the
    reference r = integral of v_cmd), then advances r by v_cmd h and keeps r within
    ``e_max`` = F_max / (kv g) of q (anti-windup: the integral part never asks for more than
    the force limit). ``servo`` (SERVO_ENTRIES,): v_cmd z, v_cmd x (world slide sign), g_z,
    g_x (1/s; 0: the plain P servo), e_max z, e_max x (m), r_z, r_x (updated in place).

    Each substep, with the state (x, z = depth, v_x, v_z) at its start:
    * tissue: F_x = Fx0 - kx (x - xn), F_z = Fz0 - kz (z - zn); F_z is set to 0 (and its
      tangent dropped) where it would change sign from a pushing Fz0 <= 0 (the tissue cannot
      pull the blade in); F_y = Fy0 held;
    * bone normal (if on): -kb (z - zc); bone friction (``fric``): an elastoplastic spring
      -kt (x - xa) capped at ``cap`` (stick / slip, the anchor xa following a slip);
    * the force and the moment ``M`` (3,) (project frame, about the edge) go to ``xfrc`` (the
      blade's row of xfrc_applied, :func:`write_cut_load`; ``arm`` (3,) world, centre of mass
      to edge), the stiffnesses in use to the slide joints' ``damping`` as h k
      (implicitfast: backward Euler on the linearised reaction);
    * the spring on/off and stick/slip states are guessed from the predicted end of the
      substep (near the bone, or with friction, the start state is saved with
      ``mj_get_state`` into ``state``, components ``state_sig`` = STATE_SIG); a substep whose
      end contradicts a guess is redone from the saved state with the other one (at most
      twice).

    m_addr / d_addr: MjModel / MjData addresses; qpos, qvel, xfrc (6,), damping (nv,) and
    ``warnings`` (the warning counters) are views into them, ``warn_seen`` the counters the
    caller has already reported (so status 0 means no warning since then); qz, qx, dz, dx the slides' qpos and
    dof indices; ``time_sig`` = TIME_SIG. ``record`` (n, 8): per substep (see RECORD_COLUMNS).

    Stops early after a substep that ends with a MuJoCo warning not yet seen or whose time did
    not advance (MuJoCo warns on a bad qacc/qpos/qvel and silently resets its data, time
    included).
    Returns (substeps done, redone substeps, status): status 0 all done, 1 a warning, 2 the
    time did not advance; the tissue pulled in (clipped) or not is in the record's F_z."""
    nw = warnings.shape[0]
    tbuf = np.empty(1)
    _call_state(mj_get_state, m_addr, d_addr, tbuf.ctypes.data, time_sig)
    t_prev = tbuf[0]
    damp_z = np.nan
    damp_x = np.nan
    redos = 0
    vcz, vcx, gz, gx, emz, emx = servo[0], servo[1], servo[2], servo[3], servo[4], servo[5]
    for i in range(n):
        z = -qpos[qz]
        x = qpos[qx]
        vz = -qvel[dz]
        vx = qvel[dx]
        ctrl[az] = vcz + gz * (servo[6] - qpos[qz])
        ctrl[ax] = vcx + gx * (servo[7] - qpos[qx])
        fz_t = Fz0 - kz * (z - zn)
        kz_t = kz
        if Fz0 <= 0.0 and fz_t > 0.0:
            fz_t = 0.0
            kz_t = 0.0
        fx_t = Fx0 - kx * (x - xn)
        on = z + h * vz > zc
        near = zc - z < max(1e-4, 4.0 * h * abs(vz))
        stick = True
        slip_dir = 1.0
        if fric:
            trial = -kt * (x + h * vx - xa)
            stick = abs(trial) <= cap
            slip_dir = 1.0 if trial < 0.0 else -1.0  # sign of the slip (x - x_a) direction
        saved = near or fric
        if saved:
            _call_state(mj_get_state, m_addr, d_addr, state.ctypes.data, state_sig)
        fz = fz_t
        fx = fx_t
        for _attempt in range(3):
            fz = fz_t
            kzz = kz_t
            if on:
                fz -= kb * (z - zc)
                kzz += kb
            fx = fx_t
            kxx = kx
            if fric:
                if stick:
                    fx -= kt * (x - xa)
                    kxx += kt
                else:
                    fx -= slip_dir * cap
            write_cut_load(xfrc, arm, fx, Fy0, fz, M[0], M[1], M[2])
            if h * kzz != damp_z:
                damp_z = h * kzz
                damping[dz] = damp_z
            if h * kxx != damp_x:
                damp_x = h * kxx
                damping[dx] = damp_x
            _call_model_data(mj_step, m_addr, d_addr)
            if not saved:
                break
            ok = (not near) or on == (-qpos[qz] > zc)
            ok_x = True
            if fric:
                el = -kt * (qpos[qx] - xa)  # elastic trial force at the end
                if stick:
                    ok_x = abs(el) <= cap * (1.0 + 1e-12)
                else:  # slipping: the elastic trial must exceed the cap the same way
                    ok_x = -slip_dir * el >= cap * (1.0 - 1e-12)
                if not ok_x:
                    stick = not stick
                    slip_dir = 1.0 if el < 0.0 else -1.0
            if ok and ok_x:
                break
            if not ok:
                on = not on
            _call_state(mj_set_state, m_addr, d_addr, state.ctypes.data, state_sig)
            redos += 1
        if fric and not stick:  # the anchor follows the slip
            xa = qpos[qx] + slip_dir * cap / kt
        # the drives' references advance, within their anti-windup band about the position
        rz = servo[6] + vcz * h
        rx = servo[7] + vcx * h
        servo[6] = min(max(rz, qpos[qz] - emz), qpos[qz] + emz)
        servo[7] = min(max(rx, qpos[qx] - emx), qpos[qx] + emx)
        _call_state(mj_get_state, m_addr, d_addr, tbuf.ctypes.data, time_sig)
        vz1 = -qvel[dz]
        record[i, 0] = tbuf[0]
        record[i, 1] = -qpos[qz]
        record[i, 2] = vz1
        record[i, 3] = fz - damp_z * vz1
        record[i, 4] = qpos[qx]
        record[i, 5] = qvel[dx]
        record[i, 6] = fx - damp_x * qvel[dx]
        record[i, 7] = 1.0 if on else 0.0
        record[i, 8] = -kb * (-qpos[qz] - zc) if on else 0.0
        for j in range(nw):
            if warnings[j] != warn_seen[j]:
                return i + 1, redos, 1
        if not tbuf[0] > t_prev:
            return i + 1, redos, 2
        t_prev = tbuf[0]
    return n, redos, 0


@kernel
def period_stats(record, n):
    """Sums over the first ``n`` rows of a substep ``record`` (see RECORD_COLUMNS): (mean F_z N,
    mean F_x N, bone spring on in any substep, largest bone spring force |F_b,z| N, end v_z,
    end v_x m/s)."""
    fz = 0.0
    fx = 0.0
    on = False
    peak = 0.0
    for i in range(n):
        fz += record[i, 3]
        fx += record[i, 6]
        if record[i, 7] != 0.0:
            on = True
            if -record[i, 8] > peak:
                peak = -record[i, 8]
    return fz / n, fx / n, on, peak, record[n - 1, 2], record[n - 1, 5]


@kernel
def ft_reading(sensordata, s_force, s_torque):
    """The F/T sensor reading in project axes: (F_x, F_y, F_z, T_x, T_y, T_z), N and N m, that
    the tool exerts ON the mount flange (MuJoCo's force/torque sensors report the parent-on-child
    interaction in the site frame, world axes here: its negative, rotated by R = diag(1, -1, -1)
    into the project frame). ``s_force`` / ``s_torque``: the sensors' addresses in sensordata."""
    return (-sensordata[s_force], sensordata[s_force + 1], sensordata[s_force + 2],
            -sensordata[s_torque], sensordata[s_torque + 1], sensordata[s_torque + 2])


@kernel
def end_period(mj_forward, m_addr, d_addr, xfrc, arm, fx, fy, fz, mx, my, mz, damping, dz, dx,
               sensordata, s_force, s_torque, actuator_force, az, ax):
    """The end of a control period in one call: the FE's new cutting load to ``xfrc``
    (:func:`write_cut_load`), the implicit tangent damping of the slide DOFs dz, dx off, and
    mj_forward (at address ``mj_forward``) for the sensors of the new state. Returns the F/T
    reading (:func:`ft_reading`, 6 floats) and the servo forces on the blade in project sign
    (F_z along depth, F_x), N."""
    write_cut_load(xfrc, arm, fx, fy, fz, mx, my, mz)
    damping[dz] = 0.0
    damping[dx] = 0.0
    _call_model_data(mj_forward, m_addr, d_addr)
    return ft_reading(sensordata, s_force, s_torque) + (-actuator_force[az], actuator_force[ax])


@kernel
def lowest_contact_depth(P, y0, ys, zlow):
    """Blade pose depth (m) at which the blade's lower surface, moving straight down, first
    meets one of the points P (k, 2) (deformed (y, z) of the exposed bone nodes, FE frame,
    z = depth): min over the points within the blade's half width of z - zlow(y - y0), with
    the lower-surface profile zlow (depth of the surface below the pose point) sampled at
    ys (ascending, symmetric half widths up to ys[-1]) and linearly interpolated; +inf when
    no point lies under the blade."""
    best = np.inf
    half = ys[-1]
    for i in range(P.shape[0]):
        dy = P[i, 0] - y0
        if abs(dy) <= half:
            d = P[i, 1] - np.interp(dy, ys, zlow)
            if d < best:
                best = d
    return best
