"""MuJoCo scene of the blade on its two-axis mount, and its coupling to the tissue FE model.

Two layers, so that the Gymnasium environment (BladeCut-v0) is a thin file on top:

* :class:`BladeScene` builds ``MjModel``/``MjData`` from ``assets/bladecut.xml`` and a
  :class:`~envs.tissue.TissueConfig` (the blade edge geometry and the tissue/bone block sizes
  come from the config only: the XML holds placeholders), and speaks project coordinates.
* :class:`CoupledBladeTissue` advances MuJoCo and the FE model together, one control period
  (default 10 ms = ``frame_skip`` 10 x 1 ms substeps) per :meth:`CoupledBladeTissue.step`.

Frames (one place; see docs/coupling.md). Project coordinates: x along the blade (slicing), y
across it, z = depth, pointing DOWN into the material from the tissue surface, right-handed.
MuJoCo world: z UP, table top at world z = 0, tissue surface at world z = ``surface_height`` =
bone_thickness + tissue_thickness. Vectors map by the proper rotation R = diag(1, -1, -1)
(pi about x), points by ``world = R (p - (0, y_cut, 0)) + (0, 0, surface_height)``:
world x = x, world y = -(y - y_cut), world z = surface_height - depth. Forces and moments map by
R as well (R is a rotation, so moments need no extra sign). Joint coordinates: slide_x = x (the
slicing travel), slide_z = -depth (slide_z = 0 puts the edge on the undeformed surface).

Coupling scheme (staggered, linearised reaction, implicit tangent; details and the stability
analysis with numbers in docs/coupling.md). Per control period T = n h:

1. MuJoCo takes n substeps of h with the reaction linearised about the last FE state:
   tissue ``F_t,n - K (q - q_n)`` (K = diag(k_x, k_z) >= 0, secant), a unilateral bone (or
   foundation) spring ``-k_b (z - z_c)`` and, on meshed bone, an elastoplastic friction spring
   ``-k_t (x - x_a)`` capped at ``mu |F_b,z|`` (k_b, k_t by finite-difference probes of the FE
   model). The explicit part is applied as ``xfrc_applied`` on the blade body (so the F/T
   sensor sees it); the stiffnesses are integrated implicitly by setting the slide joints'
   damping to ``h k`` (``implicitfast``: the damping force is evaluated at the end-of-substep
   velocity, so ``-h k v+ = -k dq``: backward Euler on the linearised reaction,
   unconditionally stable). Contact on/off and stick/slip are made consistent per substep
   (a substep whose end state contradicts its guess is redone with the other state).
2. The FE model is stepped once over T (pre-split into 2^k sub-steps when the travel asks
   for it) to the pose MuJoCo reached, with the period-mean slicing velocity (its slicing
   advance v_x T equals MuJoCo's x travel exactly).
3. The new FE force/moment becomes F_{n+1}; tangents and anchors are updated;
   ``xfrc_applied`` is set and ``mj_forward`` refreshes the sensors, so the F/T reading of the
   period is consistent with the FE force at the period's end pose.

Health: every substep checks MuJoCo's warning counters (bad qacc/qpos/qvel, ...) and that its
time advanced (the compiled loop, :mod:`envs.coupling_kernels`); every period checks the
finiteness of the state, the FE result (convergence, finite forces), a force bound and a speed
bound. Once unhealthy, :attr:`CoupledBladeTissue.healthy` stays False until ``reset``.
"""

from __future__ import annotations

import copy
import functools
import math
from collections import OrderedDict
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from envs.coupling_kernels import (MJ_FORWARD, MUJOCO_C, RECORD_COLUMNS, SERVO_ENTRIES,
                                   STATE_SIG, TIME_SIG, end_period, ft_reading, linearised_substeps,
                                   lowest_contact_depth, period_stats, write_cut_load)
from envs.tissue import ContactConvergenceError, StepResult, TissueConfig, TissueModel
from envs.tissue.blade import blade_core, outline, signed_distance
from envs.tissue.mesh import BONE, boundary_edges

__all__ = ["R_WORLD", "DEFAULT_XML", "BladeScene", "CoupledBladeTissue", "CouplingStep",
           "Health", "project_to_world", "world_to_project"]

#: compiled scenes by everything but the tissue thickness (BladeScene.__init__), with the
#: attributes _edit_spec sets; least recently used first
_COMPILED_SCENES: OrderedDict = OrderedDict()
_COMPILED_SCENES_SIZE = 8
_SPEC_ATTRIBUTES = ("servo_kp", "blade_height", "y_pose", "_blade_verts", "_blade_r",
                    "blade_outline")

#: the MuJoCo state a period is re-run from (everything mj_step reads)
_START_SIG = int(mujoco.mjtState.mjSTATE_INTEGRATION)

#: MuJoCo's disable flag of the sensor stage (set around the coupling's substeps)
_NO_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)

#: Rotation taking project vectors (x, y, z=depth) to MuJoCo world vectors (z up).
R_WORLD: NDArray[np.float64] = np.diag([1.0, -1.0, -1.0])
R_WORLD.setflags(write=False)


def _default_xml() -> Path:
    try:
        return Path(str(resources.files("assets").joinpath("bladecut.xml")))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - source checkout fallback
        return Path(__file__).resolve().parents[1] / "assets" / "bladecut.xml"


#: The scene template.
DEFAULT_XML: Path = _default_xml()

def project_to_world(v: ArrayLike) -> NDArray[np.float64]:
    """Rotate project vectors (..., 3) (x, y, depth) to world vectors (..., 3) (z up)."""
    return np.asarray(v, dtype=float) @ R_WORLD.T


def world_to_project(v: ArrayLike) -> NDArray[np.float64]:
    """Rotate world vectors (..., 3) (z up) to project vectors (..., 3) (x, y, depth)."""
    return np.asarray(v, dtype=float) @ R_WORLD  # R is symmetric and orthogonal


def _finite_scalars(name: str, v, n: int) -> list[float]:
    """The ``n`` real numbers ``v`` (a sequence or array) as Python floats (scalar code: the
    per-step checks, ~5x cheaper than NumPy's); ValueError naming ``name`` otherwise."""
    try:
        out = [float(x) for x in np.reshape(v, -1).tolist()]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} real numbers, got {v!r}") from None
    if len(out) != n or not all(map(math.isfinite, out)):
        raise ValueError(f"{name} must be {n} finite numbers, got {v!r}")
    return out


def _pos_float(name: str, v, allow_none: bool = False):
    if v is None and allow_none:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive real number, got {v!r}") from None
    if not (np.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must lie in (0, inf), got {v!r}")
    return x


@functools.lru_cache(maxsize=16)
def _lower_profile(kind: str, angle_deg: float, edge_radius: float, thickness: float,
                   width: float, corner_radius: float, n: int = 2001
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lower surface of a blade (the geometry fields of a BladeConfig) in its local frame:
    (ys (n,), z_low (n,)), m, z_low(dy) = the deepest blade point at lateral offset dy (0 at the
    edge), by bisection on the exact signed distance of envs.tissue.blade (grid step
    ~ lateral_size / n). Memoized (read-only arrays): it depends on the blade geometry only, and
    the 50 bisection sweeps cost more than building the rest of a coupled model."""
    verts, r = blade_core(kind, angle_deg, edge_radius, thickness, width, corner_radius)
    half = 0.5 * (thickness if kind == "wedge" else width) * (1.0 - 1e-9)
    ys = np.linspace(-half, half, n)
    if kind == "wedge":
        reach = half / np.tan(np.deg2rad(0.5 * angle_deg)) + edge_radius + 1e-6
    else:
        reach = corner_radius + 1e-6
    lo = np.full(n, -reach)  # inside the blade
    hi = np.full(n, 1e-6)    # below the edge: outside
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        sd, _nrm = signed_distance(np.column_stack([ys, mid]), verts, r)
        inside = sd <= 0.0
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    ys.setflags(write=False)
    lo.setflags(write=False)
    return ys, lo


# ============================================================================== scene
class BladeScene:
    """The MuJoCo blade/mount scene built from a :class:`TissueConfig`.

    Parameters
    ----------
    config : the tissue model's configuration; its ``blade`` (must not be None) defines the edge
        geometry, ``tissue_thickness``/``bone_thickness``/``width``/``length_x``/``cut_y`` the
        visual blocks and the blade length.
    xml : MJCF template (default :data:`DEFAULT_XML`).
    timestep : MuJoCo substep h, s (default: the template's, 1 ms).
    gravity_compensation : keep the template's ``gravcomp`` (counterbalanced axes: the servo
        does not fight the moving mass's weight; the F/T sensor still reads the tool weight).
        False removes it (free-fall tests).
    force_limit : optional (F_z max, F_x max) of the servos, N (default: the template's).
    kv : optional (kv_z, kv_x) servo velocity gains, N s/m (default: the template's).
    kp : optional (kp_z, kp_x) integral gains of the drives' velocity loops, N/m, >= 0
        (default: the template's custom numeric ``servo_kp``; 0: a plain proportional velocity
        servo, which lags its command by F / kv under a load F). The loop runs in the coupling's
        substeps (:class:`CoupledBladeTissue`); :meth:`mj_step` alone is the P servo.

    Attributes
    ----------
    model, data : ``mujoco.MjModel``, ``mujoco.MjData``.
    surface_height : world z of the undeformed tissue surface, m.
    y_pose : the blade's fixed lateral position in the FE cross-section, m.
    blade_mass : mass of the tool below the F/T sensor (blade + holder), kg.
    moving_mass : (m_x, m_z) effective masses of slide_x and slide_z (bodies + armature), kg.
    """

    def __init__(self, config: TissueConfig, xml: str | Path | None = None,
                 timestep: float | None = None, gravity_compensation: bool = True,
                 force_limit: tuple[float, float] | None = None,
                 kv: tuple[float, float] | None = None,
                 kp: tuple[float, float] | None = None):
        if not isinstance(config, TissueConfig):
            raise ValueError("config must be an envs.tissue.TissueConfig")
        if config.blade is None:
            raise ValueError("config.blade must be a BladeConfig (the scene needs a blade)")
        path = Path(xml) if xml is not None else DEFAULT_XML
        if not path.is_file():
            raise ValueError(f"xml must be an existing MJCF file, got {str(path)!r}")
        self.config = config
        h = _pos_float("timestep", timestep, allow_none=True)
        gravcomp = bool(gravity_compensation)
        # the compiled scene depends on the tissue thickness only through what _place_blocks
        # writes: a model compiled for another thickness is copied (0.7 ms) instead of
        # compiling a new one (9 ms, a quarter of a randomized reset)
        key = (str(path.resolve()), path.stat().st_mtime_ns, h, gravcomp,
               *(None if v is None else tuple(_finite_scalars(n, v, 2))
                 for n, v in (("force_limit", force_limit), ("kv", kv), ("kp", kp))),
               config.blade, config.length_x, config.width, config.bone_thickness,
               config.foundation, config.y_cut if config.initial_pose is None
               else float(config.initial_pose[0]))
        cached = _COMPILED_SCENES.get(key)
        if cached is None:
            spec = mujoco.MjSpec.from_file(str(path))
            self._edit_spec(spec, h, gravcomp, force_limit, kv, kp)
            model = spec.compile()
            _COMPILED_SCENES[key] = (copy.copy(model),
                                     {k: self.__dict__[k] for k in _SPEC_ATTRIBUTES})
            while len(_COMPILED_SCENES) > _COMPILED_SCENES_SIZE:
                _COMPILED_SCENES.popitem(last=False)
        else:
            _COMPILED_SCENES.move_to_end(key)
            model = copy.copy(cached[0])
            self.__dict__.update(cached[1])
        self.model: mujoco.MjModel = model
        self._place_blocks()
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        mujoco.mj_setConst(self.model, self.data)  # (constants of the placed mount)
        m = self.model
        self._jz = m.joint("slide_z").id
        self._jx = m.joint("slide_x").id
        self._qz = int(m.jnt_qposadr[self._jz])
        self._qx = int(m.jnt_qposadr[self._jx])
        self._dz = int(m.jnt_dofadr[self._jz])
        self._dx = int(m.jnt_dofadr[self._jx])
        self._az = m.actuator("v_z").id
        self._ax = m.actuator("v_x").id
        self._blade_id = m.body("blade").id
        self._edge_site = m.site("edge").id
        self._ft_site = m.site("ft").id
        self._s_force = int(m.sensor_adr[m.sensor("ft_force").id])
        self._s_torque = int(m.sensor_adr[m.sensor("ft_torque").id])
        self.blade_mass = float(m.body_subtreemass[self._blade_id])
        # effective masses of the two slides: the bodies they carry + the drive's armature
        self.moving_mass = (
            float(m.body_subtreemass[m.body("carriage_x").id] + m.dof_armature[self._dx]),
            float(m.body_subtreemass[m.body("mount_z").id] + m.dof_armature[self._dz]))
        # fixed once compiled (the coupling's scheme and bounds are built on them)
        self._h = float(m.opt.timestep)
        self._force_limit = (float(m.actuator_forcerange[self._az, 1]),
                             float(m.actuator_forcerange[self._ax, 1]))
        self._velocity_limit = (float(m.actuator_ctrlrange[self._az, 1]),
                                float(m.actuator_ctrlrange[self._ax, 1]))
        #: (kv_z, kv_x) velocity gains of the servos, N s/m
        self.servo_kv = (float(m.actuator_gainprm[self._az, 0]),
                         float(m.actuator_gainprm[self._ax, 0]))
        self._warn_seen = np.zeros(len(self.data.warning), dtype=np.int64)
        self.reset()
        # the blade only translates: the arm from its centre of mass to the edge is constant
        self._arm = (self.data.site_xpos[self._edge_site] - self.data.xipos[self._blade_id]).copy()

    @property
    def _warn_number(self) -> NDArray[np.int32]:
        """MjData's warning counters: a view, cached (fetching it costs ~1 us) with the MjData
        it views; a pickled or deep-copied scene gets a new MjData, so the cache is not part of
        its state (:meth:`__getstate__`)."""
        view = self.__dict__.get("_warn_view")
        if view is None:
            view = self._warn_view = self.data.warning.number
        return view

    @property
    def _opt(self) -> mujoco.MjOption:
        """The model's MjOption (cached like :attr:`_warn_number`)."""
        opt = self.__dict__.get("_opt_view")
        if opt is None:
            opt = self._opt_view = self.model.opt
        return opt

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_warn_view", None)  # views into this scene's MuJoCo structs
        state.pop("_opt_view", None)
        return state

    # ------------------------------------------------------------------ building
    def _edit_spec(self, spec: mujoco.MjSpec, h, gravcomp: bool, force_limit, kv, kp) -> None:
        cfg = self.config
        b = cfg.blade
        L = cfg.length_x
        num = {n.name: np.asarray(n.data, dtype=float) for n in spec.numerics}
        H = float(num["blade_height"][0])
        hs = num["holder_size"].astype(float)
        if not (H > 0.0 and np.all(hs > 0.0) and hs.shape == (3,)):
            raise ValueError("the template's custom numerics blade_height / holder_size are invalid")
        gains = num.get("servo_kp", np.zeros(2)) if kp is None else kp
        kp_zx = _finite_scalars("kp", gains, 2)
        if min(kp_zx) < 0:
            raise ValueError(f"kp must be >= 0 (kp_z, kp_x) in N/m, got {gains!r}")
        #: (kp_z, kp_x) integral gains of the drives' velocity loops, N/m
        self.servo_kp = (kp_zx[0], kp_zx[1])
        self.blade_height = H
        self.y_pose = float(cfg.initial_pose[0]) if cfg.initial_pose is not None else cfg.y_cut
        # -- blade mesh: the FE cross-section (local y, z down) extruded along x
        verts, r = blade_core(b.kind, b.angle_deg, b.edge_radius, b.thickness, b.width,
                              b.corner_radius)
        self._blade_verts, self._blade_r = verts, r
        # odd arc count: the lowest point of a rounded edge (the pose point) is a vertex
        ol = outline(verts, r, n_arc=13 if r > 0 else 1, top=-H)[:-1]
        # drop duplicate points of the clipped outline (the convex hull needs distinct points)
        ol = np.unique(np.round(ol, 12), axis=0)
        yz_world = np.column_stack([-ol[:, 0], -ol[:, 1]])  # R applied to (y, z)
        vx = np.concatenate([np.full(len(ol), -0.5 * L), np.full(len(ol), 0.5 * L)])
        vyz = np.vstack([yz_world, yz_world])
        spec.mesh("blade_mesh").uservert = np.column_stack([vx, vyz]).ravel().tolist()
        self.blade_outline = ol  # (K, 2) local (y, z-down) outline, m
        # -- holder, flange and carriage visuals stacked on top of the blade
        hold = spec.geom("holder")
        hold.size = [max(hs[0], 0.5 * L), max(hs[1], 0.5 * b.lateral_size), hs[2]]
        hold.pos = [0.0, 0.0, H - hs[2]]
        spec.site("ft").pos = [0.0, 0.0, H]
        cx = spec.geom("carriage_x_vis")
        cx.pos = [0.0, 0.0, H + cx.size[2]]
        mz = spec.geom("mount_z_vis")
        mz.pos = [0.0, 0.0, H + 2.0 * cx.size[2] + mz.size[2]]
        # -- tissue and bone blocks (visual only); block x extent: 4 blade lengths of travel;
        # the mount height, the tissue block's depth and the camera height: _place_blocks
        Lx = 4.0 * L
        yc_world = -(0.5 * cfg.width - self.y_pose)
        tis = spec.geom("tissue")
        tis.size = [0.5 * Lx, 0.5 * cfg.width, tis.size[2]]
        tis.pos = [0.0, yc_world, tis.pos[2]]
        bone = spec.geom("bone")
        tb = cfg.bone_thickness if (cfg.has_bone or cfg.bone_thickness > 0) else 0.0
        if tb <= 0.0:  # rigid foundation with no thickness given: a thin visual plate
            tb = 1e-3
        bone.size = [0.5 * Lx, 0.5 * cfg.width, 0.5 * tb]
        base_top = cfg.bone_thickness if cfg.has_bone else 0.0  # the tissue's underside
        bone.pos = [0.0, yc_world, base_top - 0.5 * tb]
        if not cfg.has_bone:
            bone.rgba = [0.5, 0.5, 0.55, 1.0]  # rigid base, not bone
        # -- options
        if h is not None:
            spec.option.timestep = h
        if not gravcomp:
            for name in ("mount_z", "carriage_x", "blade"):
                spec.body(name).gravcomp = 0.0
        if force_limit is not None:
            fl = _finite_scalars("force_limit", force_limit, 2)
            if min(fl) <= 0:
                raise ValueError(f"force_limit must be positive (F_z, F_x) in N, got {force_limit!r}")
            for name, f in (("v_z", fl[0]), ("v_x", fl[1])):
                spec.actuator(name).forcerange = [-f, f]
        if kv is not None:
            k = _finite_scalars("kv", kv, 2)
            if min(k) <= 0:
                raise ValueError(f"kv must be positive (kv_z, kv_x) in N s/m, got {kv!r}")
            for name, g in (("v_z", k[0]), ("v_x", k[1])):
                a = spec.actuator(name)
                a.gainprm[0] = g
                a.biasprm[2] = -g

    def _place_blocks(self) -> None:
        """What depends on the tissue thickness, written to the compiled model: the mount
        (slide_z = 0 puts the edge on the undeformed surface, world z = ``surface_height``),
        the tissue block's depth (with its bounding sphere and box) and the section camera's
        height (4 mm above the surface)."""
        cfg, m = self.config, self.model
        self.surface_height = cfg.tissue_thickness + (cfg.bone_thickness if cfg.has_bone else 0.0)
        m.body_pos[m.body("mount_z").id, 2] = self.surface_height
        g = m.geom("tissue").id
        m.geom_size[g, 2] = 0.5 * cfg.tissue_thickness
        m.geom_pos[g, 2] = self.surface_height - 0.5 * cfg.tissue_thickness
        m.geom_rbound[g] = float(np.linalg.norm(m.geom_size[g]))
        m.geom_aabb[g, 3:] = m.geom_size[g]
        m.cam_pos[m.camera("section").id, 2] = self.surface_height + 0.004

    # ------------------------------------------------------------------ state
    @property
    def timestep(self) -> float:
        """MuJoCo substep h, s (fixed at construction)."""
        return self._h

    @property
    def force_limit(self) -> NDArray[np.float64]:
        """(2,) servo force limits (F_z, F_x), N."""
        return np.array(self._force_limit)

    @property
    def velocity_limit(self) -> NDArray[np.float64]:
        """(2,) servo command ranges (v_z max, v_x max) in project sign, m/s."""
        return np.array(self._velocity_limit)

    def reset(self, depth: float | None = None, x: float = 0.0) -> None:
        """Reset MuJoCo to rest with the edge at ``depth`` (m, project z; default the FE
        config's initial pose, 1 mm above the surface) and slicing travel ``x`` (m)."""
        if depth is None:
            depth = (float(self.config.initial_pose[1]) if self.config.initial_pose is not None
                     else -1e-3)
        d = _finite_scalars("depth", [depth], 1)[0]
        xx = _finite_scalars("x", [x], 1)[0]
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qz] = -d
        self.data.qpos[self._qx] = xx
        self.model.dof_damping[[self._dz, self._dx]] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._warn_seen[:] = self._warn_number

    @property
    def depth(self) -> float:
        """Edge depth below the undeformed surface (project z), m."""
        return float(-self.data.qpos[self._qz])

    @property
    def x(self) -> float:
        """Slicing travel (project x), m."""
        return float(self.data.qpos[self._qx])

    @property
    def pose(self) -> NDArray[np.float64]:
        """(3,) blade pose point in project coordinates (x, y, z=depth), m."""
        return np.array([self.x, self.y_pose, self.depth])

    @property
    def velocity(self) -> NDArray[np.float64]:
        """(3,) blade velocity in project coordinates (v_x, v_y = 0, v_z = d depth/dt), m/s."""
        v = self.data.qvel.tolist()
        return np.array([v[self._dx], 0.0, -v[self._dz]])

    @property
    def edge_world(self) -> NDArray[np.float64]:
        """(3,) world position of the edge site, m (a copy)."""
        return self.data.site_xpos[self._edge_site].copy()

    def set_command(self, v_z: float, v_x: float) -> None:
        """Commanded blade velocities in project sign: v_z > 0 presses deeper, v_x slices; m/s.
        Values beyond :attr:`velocity_limit` are clipped by MuJoCo's ctrlrange."""
        try:
            vz, vx = float(v_z), float(v_x)
        except (TypeError, ValueError):
            raise ValueError(f"command (v_z, v_x) must be 2 real numbers, "
                             f"got {(v_z, v_x)!r}") from None
        if not (math.isfinite(vz) and math.isfinite(vx)):
            raise ValueError(f"command (v_z, v_x) must be 2 finite numbers, got {(v_z, v_x)!r}")
        ctrl = self.data.ctrl
        ctrl[self._az] = -vz  # world z is up
        ctrl[self._ax] = vx

    def actuator_force(self) -> NDArray[np.float64]:
        """(2,) servo forces on the blade in project sign (F_z along depth, F_x), N."""
        f = self.data.actuator_force.tolist()
        return np.array([-f[self._az], f[self._ax]])

    def apply_cut_load(self, force: ArrayLike, moment: ArrayLike | None = None) -> None:
        """Set the cutting reaction on the blade: ``force`` (3,) N and ``moment`` (3,) N m about
        the edge, both in project coordinates (x, y, depth), as the FE model reports them.
        Written to ``xfrc_applied`` of the blade body (world frame, at its centre of mass)."""
        fx, fy, fz = _finite_scalars("force", force, 3)
        mx, my, mz = (0.0, 0.0, 0.0) if moment is None else _finite_scalars("moment", moment, 3)
        write_cut_load(self.data.xfrc_applied[self._blade_id], self._arm, fx, fy, fz, mx, my, mz)

    def read_ft(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """F/T sensor reading: (force (3,) N, torque (3,) N m) that the tool exerts ON the mount
        flange, in project axes (torque about the flange point). Quasi-statically
        force = F_cut + m_tool g (g along +depth). Copies of ``MjData.sensordata``."""
        r = ft_reading(self.data.sensordata, self._s_force, self._s_torque)
        return np.array(r[:3]), np.array(r[3:])

    def set_implicit_stiffness(self, k_z: float, k_x: float) -> None:
        """Tangent stiffness (N/m, >= 0) of the external load along depth and slicing, to be
        integrated implicitly in the next substep (joint damping h k, see module docstring)."""
        h, damping = self._h, self.model.dof_damping
        damping[self._dz] = h * max(float(k_z), 0.0)
        damping[self._dx] = h * max(float(k_x), 0.0)

    def mj_step(self) -> None:
        """One MuJoCo substep."""
        mujoco.mj_step(self.model, self.data)

    def forward(self) -> None:
        """``mj_forward``: refresh derived quantities and sensors for the current state."""
        mujoco.mj_forward(self.model, self.data)

    def new_warnings(self) -> list[str]:
        """Names of MuJoCo warnings raised since the last call (or reset); MuJoCo does not raise
        on a blow-up (it warns and may silently reset the state), so callers must check."""
        if self._warn_number.tolist() == self._warn_seen.tolist():  # (the common case, ~1 us)
            return []
        n = np.asarray(self._warn_number, dtype=np.int64)
        out = [mujoco.mjtWarning(i).name for i in np.flatnonzero(n > self._warn_seen)]
        self._warn_seen[:] = n
        return out

    def state_finite(self) -> bool:
        """True if qpos, qvel, qacc, actuator forces and sensors are all finite."""
        d = self.data  # (a handful of numbers: scalar code is ~5x cheaper than np.isfinite)
        return all(map(math.isfinite, d.qpos.tolist() + d.qvel.tolist() + d.qacc.tolist()
                       + d.actuator_force.tolist() + d.sensordata.tolist()))


# ============================================================================== coupling
@dataclass
class Health:
    """Health of a coupled run. ``ok`` is False after any problem; ``reasons`` lists them
    (first occurrence with the control step index)."""

    ok: bool = True
    reasons: list[str] = field(default_factory=list)

    def fail(self, reason: str) -> None:
        self.ok = False
        if len(self.reasons) < 20:
            self.reasons.append(reason)


@dataclass(slots=True)
class CouplingStep:
    """Outcome of one control period (project coordinates, SI; a plain record, read-only by
    convention: see :class:`envs.tissue.model.StepResult`).

    time : s. depth : edge depth, m. x : slicing travel, m. velocity : (3,) (v_x, v_y, v_z) m/s.
    force : (3,) FE reaction on the blade at the period's end (F_x, F_y, F_z), N.
    moment : (3,) FE moment about the edge, N m. ft_force, ft_torque : (3,) F/T sensor reading
    at the period's end (tool on mount, see :meth:`BladeScene.read_ft`). ft_force_mean : (3,)
    the F/T force averaged over the period's substeps (what a sensor sampled at the substep
    rate behind a period-long boxcar filter delivers: an event inside the period shows in it),
    N. actuator_force : (2,) (F_z, F_x) N.
    bone_contact : FE bone (or rigid base) contact at the period's end. bone_touch : the blade
    was on the bone (or base) at any substep of the period or at its end. bone_force_peak : the
    largest bone (or base) normal force of the period, N >= 0: over the substeps, the FE
    model's contact law as linearised for them, and the FE force at the end. fe : the FE
    :class:`StepResult` (None if the FE step failed). stiffness : (k_z, k_x, k_b, k_t) for the next period, N/m: tissue
    tangents in depth and slicing, bone normal stiffness, bone friction stick stiffness.
    healthy : the run is still healthy. warnings : MuJoCo warnings raised in this period.
    """

    time: float
    depth: float
    x: float
    velocity: NDArray[np.float64]
    force: NDArray[np.float64]
    moment: NDArray[np.float64]
    ft_force: NDArray[np.float64]
    ft_torque: NDArray[np.float64]
    ft_force_mean: NDArray[np.float64]
    actuator_force: NDArray[np.float64]
    bone_contact: bool
    bone_touch: bool
    bone_force_peak: float
    fe: StepResult | None
    stiffness: tuple[float, float, float, float]
    healthy: bool
    warnings: tuple[str, ...]


class CoupledBladeTissue:
    """MuJoCo blade scene + tissue FE model advanced together (see the module docstring).

    Parameters
    ----------
    config : the :class:`TissueConfig` (one source of truth for the blade and the blocks).
    frame_skip : MuJoCo substeps per control period (>= 1); control period T = frame_skip * h.
    timestep : substep h, s (default: the template's 1 ms). Default T = 10 ms.
    model : optional existing :class:`TissueModel` of ``config`` (default: a new one).
    force_bound : |force| (N) beyond which the run is declared unhealthy (default 50 x the
        larger servo force limit: no physical equilibrium can need more).
    implicit : True (default): the scheme above. False: the plain explicit staggered scheme
        (FE force held constant over the period, no tangent, no bone predictor), kept only to
        demonstrate its instability on stiff contact (tests, docs/coupling.md).
    scene_kwargs : passed to :class:`BladeScene` (xml, gravity_compensation, force_limit, kv).
    """

    def __init__(self, config: TissueConfig, frame_skip: int = 10, timestep: float | None = None,
                 model: TissueModel | None = None, force_bound: float | None = None,
                 implicit: bool = True, **scene_kwargs):
        try:
            fs = int(frame_skip)
        except (TypeError, ValueError):
            raise ValueError(f"frame_skip must be an integer >= 1, got {frame_skip!r}") from None
        if fs < 1 or fs != frame_skip:
            raise ValueError(f"frame_skip must be an integer >= 1, got {frame_skip!r}")
        if model is not None and (not isinstance(model, TissueModel) or model.config != config):
            raise ValueError("model must be a TissueModel built from the same config")
        self.scene = BladeScene(config, timestep=timestep, **scene_kwargs)
        self.config = config
        self.frame_skip = fs
        self._T = fs * self.scene.timestep
        self.fe = model if model is not None else TissueModel(config)
        self.force_bound = (_pos_float("force_bound", force_bound) if force_bound is not None
                            else 50.0 * float(self.scene.force_limit.max()))
        #: blade speed (m/s) beyond which the run is unhealthy: 10 x the largest command (a
        #: velocity servo cannot drive the blade faster; only a coupling blow-up can)
        self.velocity_bound = 10.0 * float(self.scene.velocity_limit.max())
        self._v_press_max = float(self.scene.velocity_limit[0])  # servo's largest |v_z|, m/s
        # a priori bound of the foundation/bone contact stiffness (penalty law of the FE model,
        # one node of tributary length h: k = penalty_factor * M * length_x); used until a
        # finite-difference probe has measured the real one
        p = self.fe.prony
        if config.has_bone:
            M = self.fe.K_bone + 4.0 / 3.0 * self.fe.G_bone
        else:
            M = p.K + 4.0 / 3.0 * p.G0
        self.k_bone_prior = float(config.penalty_factor * M * config.length_x)
        #: cap of the secant tissue tangent: the tissue's node penalty stiffness, N/m
        self.k_tissue_prior = float(config.penalty_factor * (p.K + 4.0 / 3.0 * p.G0)
                                    * config.length_x)
        #: smallest period travel (m) for a secant tangent update
        self.secant_min_travel = 1e-6
        self.implicit = bool(implicit)
        #: diagnostics: when True, every substep appends (time s, depth m, v_z m/s, applied F_z
        #: N, x m, v_x m/s, applied F_x N, bone spring on, bone spring force F_b,z N) to
        #: :attr:`substeps` (the substep's end state and the whole reaction that acted over it)
        self.record_substeps = False
        self.substeps: list[tuple] = []
        self._probe_dz = 1e-7  # m, finite-difference probe of the bone stiffness along depth
        self._probe_dx = 1e-8  # m, finite-difference probe of dF_x/dx on bone (stick spring)
        self._probe_plan = (False, False)
        self._last_nsub = 1
        # work arrays of the compiled substep loop: its record, and the state it saves
        self._record = np.zeros((fs, RECORD_COLUMNS))
        self._state = np.zeros(mujoco.mj_stateSize(self.scene.model, STATE_SIG))
        # the drives' velocity loops (run by the substep kernel): gains kp / kv and anti-windup
        # bands F_max / kp of the reference lead, z then x (a zero gain: a plain P servo)
        sc = self.scene
        self._servo = np.zeros(SERVO_ENTRIES)
        for i, (kp, kv, f) in enumerate(zip(sc.servo_kp, sc.servo_kv, sc._force_limit)):
            self._servo[2 + i] = kp / kv
            self._servo[4 + i] = f / kp if kp > 0.0 else 0.0
        self._start = np.zeros(mujoco.mj_stateSize(self.scene.model, _START_SIG))
        self.reset()

    # ------------------------------------------------------------------ properties
    @property
    def control_period(self) -> float:
        """T = frame_skip * h, s."""
        return self._T

    @property
    def healthy(self) -> bool:
        return self.health.ok

    @property
    def time(self) -> float:
        return float(self.scene.data.time)

    # ------------------------------------------------------------------ reset
    def reset(self) -> CouplingStep:
        """Reset both models to rest at the config's initial pose (FE: zero displacement and
        history; MuJoCo: the edge at ``initial_pose`` depth, default 1 mm above the surface,
        zero velocity). The FE's active element set is kept. Returns the initial state."""
        self.fe.reset()
        self.scene.reset(depth=float(self.fe.blade_pose[1]))
        self.health = Health()
        self._F = np.zeros(3)          # FE force on the blade at q_n, project, N
        self._M = np.zeros(3)
        self._F_bone = np.zeros(3)
        self._q_n = np.array([self.scene.x, self.scene.depth])  # (x, depth) at the last FE step
        self._k = np.zeros(2)          # tangent (k_x, k_z) of the tissue part, N/m
        self._k_b = self.k_bone_prior  # bone/foundation contact stiffness, N/m
        self._k_b_measured = False
        self._k_t = self.config.friction_stiffness_ratio * self._k_b  # bone stick spring, N/m
        self._k_t_measured = False
        self._kt_tries = 0
        self._reprobe = False
        self._n_contact = 0
        self._bone_n = False
        self._geo_version = -1  # the FE active-set version _geo_zc belongs to
        self.substeps = []
        if not hasattr(self, "_profile"):
            b = self.config.blade
            self._profile = _lower_profile(b.kind, b.angle_deg, b.edge_radius, b.thickness,
                                           b.width, b.corner_radius)
        self._geo_zc = float("inf")
        self._z_c = self._geo_contact_depth()
        self._last_fe: StepResult | None = None
        self._step_i = 0
        self.fe_retries = 0
        self.probes = 0
        #: diagnostics since the reset: FE probe steps of the bone contact law (_probe_touch)
        #: and the periods re-run on it
        self.touch_probes = 0
        self.touch_reruns = 0
        self.contact_redos = 0
        self._servo[6] = self.scene.data.qpos[self.scene._qz]  # references at the pose
        self._servo[7] = self.scene.data.qpos[self.scene._qx]
        self.scene.apply_cut_load(self._F, self._M)
        self.scene.forward()
        self._period_stats = (self._ft_static(), False, 0.0)
        return self._result((), None)

    # ------------------------------------------------------------------ bone geometry
    def _contact_depth_geometric(self) -> float:
        """Blade pose depth (m) at which the edge would touch the bone (or rigid base) moving
        straight down, from the current FE geometry; +inf if nothing is below the blade."""
        cfg = self.config
        if not cfg.has_bone:
            return float(cfg.tissue_thickness)
        fe = self.fe
        key = fe.active_version
        cache = getattr(self, "_bone_nodes_cache", None)
        if cache is None or cache[0] != key:
            act = fe.active
            edges = boundary_edges(fe.mesh.elements, act)
            bnodes = np.unique(edges.ravel())
            bone_nodes = np.zeros(fe.n_nodes, dtype=bool)
            bone_nodes[fe.mesh.elements[act & (fe.layer == BONE)].ravel()] = True
            nodes = bnodes[bone_nodes[bnodes]]
            # the fixed bottom of the mesh is no contact candidate of the FE model either
            nodes = nodes[fe.mesh.nodes[nodes][:, 1] < cfg.depth * (1.0 - 1e-9)]
            self._bone_nodes_cache = (key, nodes)
        nodes = self._bone_nodes_cache[1]
        if nodes.size == 0:
            return float("inf")
        ys, zlow = self._profile
        # edge depth at which each node meets the blade's lower surface (compiled: this runs
        # every period while the blade is within reach of the bone)
        return float(lowest_contact_depth(fe.deformed_positions(nodes), self.scene.y_pose, ys,
                                          zlow))

    # ------------------------------------------------------------------ stepping
    def step(self, v_z: float, v_x: float = 0.0) -> CouplingStep:
        """Advance one control period with commanded velocities (project sign: v_z > 0 presses
        deeper, v_x slices), m/s; returns a :class:`CouplingStep`. Order of operations: see the
        module docstring. After a failure (``healthy`` False) nothing is advanced any more and
        the last state is returned again (the caller ends the episode)."""
        sc = self.scene
        sc.set_command(v_z, v_x)
        if v_x != 0.0 and not self.config.slicing:
            raise ValueError("v_x must be 0 when config.slicing is False")
        if not self.health.ok:
            return self._result((), self._last_fe)
        warns: list[str] = []
        self._step_i += 1
        # ---- 1. MuJoCo substeps with the linearised reaction, stiffness implicit
        # (envs.coupling_kernels.linearised_substeps; the blade only translates, so the
        # COM-to-edge arm is constant). Three parts:
        #  * tissue, linearised: F_t,n - K (q - q_n); F_z never changes sign (the tissue cannot
        #    pull the blade in);
        #  * bone normal: a unilateral spring -k_b (z - z_c);
        #  * bone friction (slicing on bone): an elastoplastic spring -k_t (x - x_a) capped at
        #    mu |F_b,z,n| (stick / slip with the anchor x_a following in slip), the FE's
        #    regularised Coulomb law on the resultant.
        # All stiffnesses in use go to the joint damping (implicit); the on/off and stick/slip
        # states are guessed from the predicted end of the substep and, if the substep's end
        # state contradicts a guess, the substep is redone with the other state
        # (complementarity; for the linear backward-Euler step exactly one is consistent).
        m, d = sc.model, sc.data
        qz, qx, dz_, dx_, bid = sc._qz, sc._qx, sc._dz, sc._dx, sc._blade_id
        h = sc.timestep
        v0 = d.qvel.tolist()
        v0z, v0x = -v0[dz_], v0[dx_]
        # off the bone, the period may end on it: keep its start, to re-run it on the FE
        # model's own contact law if it does (_probe_touch)
        first_touch = (self.implicit and self.config.has_bone and not self._bone_n
                       and math.isfinite(self._z_c) and math.isfinite(v0z)
                       and math.isfinite(v0x))
        if first_touch:
            mujoco.mj_getState(m, d, self._start, _START_SIG)
            refs = (float(self._servo[6]), float(self._servo[7]))
        Fb = self._F_bone.tolist() if self.implicit else [0.0, 0.0, 0.0]
        F = self._F.tolist()
        Fx0, Fy0, Fz0 = F[0] - Fb[0], F[1] - Fb[1], F[2] - Fb[2]
        kx, kz = self._k.tolist()
        xn, zn = self._q_n.tolist()
        zc, kb = float(self._z_c), float(self._k_b)
        # (the FE's rigid foundation is a frictionless obstacle: no friction part there)
        fric = (self.implicit and self._bone_n and self.config.slicing and self.config.has_bone
                and self._k_t > 0.0)
        kt = float(self._k_t)
        cap = self.config.blade.mu * abs(Fb[2]) if fric else 0.0
        xa = xn + Fb[0] / kt if fric else 0.0  # anchor reproducing F_b,x,n at x_n
        if not self.implicit:
            kx = kz = kb = 0.0
            zc = math.inf
        rec = self._record
        # the sensors are read after the period, from the mj_forward of end_period: the
        # substeps skip them (they do not feed back into the dynamics; ~0.3 us per substep)
        opt = sc._opt
        flags = opt.disableflags
        opt.disableflags = flags | _NO_SENSORS
        servo = self._servo
        vlz, vlx = sc._velocity_limit
        servo[0] = -min(max(v_z, -vlz), vlz)  # (world slide sign; the servo's command range)
        servo[1] = min(max(v_x, -vlx), vlx)
        try:
            for attempt in range(2):
                n_done, redos, status = linearised_substeps(
                    *MUJOCO_C, m._address, d._address, self.frame_skip, h, d.qpos, d.qvel,
                    d.xfrc_applied[bid], m.dof_damping, sc._warn_number, sc._warn_seen, qz, qx,
                    dz_, dx_, Fx0, Fy0, Fz0, kx, kz, xn, zn, zc, kb, fric, kt, cap, xa,
                    self._M, sc._arm, self._state, STATE_SIG, TIME_SIG, rec, d.ctrl, sc._az,
                    sc._ax, servo)
                self.contact_redos += redos
                if not (attempt == 0 and first_touch and status == 0 and rec[:n_done, 7].any()):
                    break
                # the blade reached the bone: the period again, on the FE model's law
                mujoco.mj_setState(m, d, self._start, _START_SIG)
                servo[6], servo[7] = refs
                self._probe_touch(v0x)
                zc, kb = float(self._z_c), float(self._k_b)
                self.touch_reruns += 1
        finally:
            opt.disableflags = flags
        if self.record_substeps:
            self.substeps += [(*r[:7], bool(r[7]), r[8]) for r in rec[:n_done].tolist()]
        self._period_stats = self._substep_stats(rec[:n_done], Fy0, v0z, v0x)
        if status == 2:
            self.health.fail(f"step {self._step_i}: MuJoCo time did not advance in substep "
                             f"{n_done}: its state was reset")
        w = sc.new_warnings() if status else []  # (status 0: no warning since the last check)
        if w:
            warns += w
            self.health.fail(f"step {self._step_i}: MuJoCo warning(s) {w}")
        if not self.health.ok:
            sc.set_implicit_stiffness(0.0, 0.0)
            return self._result(tuple(warns), None)
        if not sc.state_finite():
            self.health.fail(f"step {self._step_i}: non-finite MuJoCo state")
            sc.set_implicit_stiffness(0.0, 0.0)
            return self._result(tuple(warns), None)
        qv = d.qvel.tolist()
        vmax = max(abs(qv[dz_]), abs(qv[dx_]))  # (= max |sc.velocity|)
        if vmax > self.velocity_bound:
            self.health.fail(f"step {self._step_i}: blade speed {vmax:.3g} m/s exceeds "
                             f"velocity_bound {self.velocity_bound:.3g} m/s")
        # ---- 2. one FE step to the pose MuJoCo reached, period-mean velocity
        T = self._T
        qp = d.qpos.tolist()
        x1, z1 = qp[qx], -qp[qz]  # (= sc.x, sc.depth)
        q = np.array([x1, z1])
        dq = (x1 - xn, z1 - zn)
        vel = (dq[0] / T if self.config.slicing else 0.0, 0.0, dq[1] / T)
        snap = self.fe.snapshot() if (self.implicit and self._needs_probe()) else None
        try:
            res = self._fe_step(T, z1, vel)
        except ContactConvergenceError as err:
            self.health.fail(f"step {self._step_i}: FE contact did not converge ({err})")
            sc.set_implicit_stiffness(0.0, 0.0)
            return self._result(tuple(warns), None)
        fm = res.force.tolist() + res.moment.tolist()  # (scalar checks: ~5x cheaper here)
        if not all(map(math.isfinite, fm)):
            self.health.fail(f"step {self._step_i}: non-finite FE force")
            return self._result(tuple(warns), res)
        f_abs = math.hypot(*fm[:3])
        if f_abs > self.force_bound:
            self.health.fail(f"step {self._step_i}: |force| {f_abs:.3g} N "
                             f"exceeds force_bound {self.force_bound:.3g} N")
        # ---- 3. tangents, new reaction, sensors
        self._update_tangent(res, dq, snap, q, vel)
        self._F = res.force.copy()
        self._M = res.moment.copy()
        self._F_bone = res.bone_force.copy()
        self._reprobe = bool(res.bone_contact and self._bone_n
                             and res.n_contact != self._n_contact)
        self._n_contact = int(res.n_contact)
        self._bone_n = bool(res.bone_contact)
        self._q_n = q
        if self._bone_n and self._k_b > 0.0:
            # anchor the unilateral spring so that it reproduces the FE bone force at q_n
            self._z_c = float(q[1] - (-self._F_bone[2]) / self._k_b)
        else:
            self._F_bone = np.zeros(3)
            self._z_c = self._geo_contact_depth()
        self._last_fe = res
        # the new load, the implicit tangents off, mj_forward and the sensors, in one call
        readings = end_period(MJ_FORWARD, m._address, d._address, d.xfrc_applied[bid], sc._arm,
                              *fm, m.dof_damping, dz_, dx_, d.sensordata, sc._s_force,
                              sc._s_torque, d.actuator_force, sc._az, sc._ax)
        # (MuJoCo's state is the one read after the substeps: the FE step and mj_forward do not
        # move it, so the pose and velocity read then are reused)
        return self._result(tuple(warns), res, readings, (z1, x1, qv[dx_], -qv[dz_]))

    def _ft_static(self) -> list[float]:
        """The F/T force (3,) at rest under the current load: F + m_tool g (project axes)."""
        g = float(-self.scene._opt.gravity[2])
        f = self._F.tolist()
        return [f[0], f[1], f[2] + self.scene.blade_mass * g]

    def _substep_stats(self, rec: NDArray[np.float64], fy: float, v0z: float, v0x: float
                       ) -> tuple[list[float], bool, float]:
        """(F/T force averaged over the substeps (3,) N, bone touched, peak bone spring force
        N) of the period from the substep record ``rec``; ``fy`` the lateral load, (v0z, v0x)
        the blade velocity at the period's start, m/s.

        The tool below the sensor (mass m) obeys m a = F_cut + m g - F_ft, so the period mean
        of the reading is mean(F_cut) + m g - m (v_end - v_start) / T exactly (the substeps'
        F_cut is what MuJoCo applied, the record's whole linearised reaction)."""
        n = rec.shape[0]
        if n == 0:
            return self._ft_static(), False, 0.0
        sc = self.scene
        m_tool = sc.blade_mass
        g = float(-sc._opt.gravity[2])
        t_span = n * sc.timestep
        fz, fx, touched, peak, v1z, v1x = period_stats(rec, n)
        ft = [fx - m_tool * (v1x - v0x) / t_span, fy,
              fz + m_tool * g - m_tool * (v1z - v0z) / t_span]
        if not all(map(math.isfinite, ft + [peak])):  # (a blown-up substep: health fails)
            return self._ft_static(), touched, 0.0
        return ft, touched, peak

    def _probe_touch(self, v_x: float) -> None:
        """The FE model's own bone contact law, for a period whose substeps reached the bone
        from off it: FE steps of the period are taken from a snapshot (each undone) to z_g + d
        for d = 0.25, 0.5, ... um below the geometric contact depth z_g (x4 while there is no
        contact) until two poses are in bone contact; the secant through them gives k_b and
        the depth z_c where the FE contact force starts (no contact within 0.25 mm: no bone
        under the blade, z_c = inf). ``v_x``: the slicing velocity, m/s.

        The a-priori bound ``k_bone_prior`` (the node penalty without the bone's compliance,
        ~300x the FE's law) stopped the blade within ~1 nm of z_g with tens of newtons that
        the FE model, at that pose, did not have (0-0.1 N)."""
        zg = float(self._z_c)
        T = self._T
        z_n = float(self._q_n[1])
        fe = self.fe
        snap = fe.snapshot()
        retries, nsub = self.fe_retries, self._last_nsub
        found: list[tuple[float, float]] = []
        d = 0.25e-6
        try:
            while d <= 0.25e-3 and len(found) < 2:
                z = zg + d
                res = self._fe_step(T, z, (v_x if self.config.slicing else 0.0, 0.0,
                                           (z - z_n) / T))
                fe.restore(snap)
                self.touch_probes += 1
                fb = -float(res.bone_force[2])
                if res.bone_contact and fb > 0.0:
                    found.append((z, fb))
                    d *= 2.0
                else:
                    d *= 4.0
        except ContactConvergenceError:
            fe.restore(snap)
            return
        finally:
            self.fe_retries, self._last_nsub = retries, nsub
        if not found:
            self._z_c = math.inf
            return
        (z2, f2) = found[-1]
        k = (f2 - found[0][1]) / (z2 - found[0][0]) if len(found) == 2 else 0.0
        if not k > 0.0:
            k = f2 / (z2 - zg)
        self._k_b = float(k)
        self._z_c = float(z2 - f2 / k)
        self._k_b_measured = True
        if not self._k_t_measured:
            self._k_t = self.config.friction_stiffness_ratio * self._k_b

    def _fe_step(self, T: float, z: float, vel: tuple[float, float, float]) -> StepResult:
        """Advance the FE model over the period T to depth ``z`` (m) with ``vel`` (v_x, v_y,
        v_z) m/s: n0 = 2^k equal sub-steps with linearly interpolated depth (see below); if the
        contact iteration fails, retry with one step of T (the FE's own split), then 2 n0 and
        4 n0 sub-steps (counted in :attr:`fe_retries`); re-raises the last
        ContactConvergenceError if all fail."""
        fe = self.fe
        cfg = self.config
        z0 = float(fe.blade_pose[1])
        # The FE model splits a step whose travel exceeds substep_travel * h_cut into n equal
        # sub-steps, each with dt = T / n: a new sparse factorization per distinct n (its cache
        # holds 4). Pre-split here into a power of two of sub-steps instead, so that dt only
        # takes the values T, T/2, T/4, T/8, ... (4 cached factors cover 1 mm of travel per
        # period at the default mesh) and the FE's own split never triggers. The travel is
        # measured as the FE measures it (TissueModel.step): the in-plane (depth) travel, or an
        # eighth of the slicing travel if larger (slicing does not move the contact geometry).
        lim = float(getattr(cfg, "substep_travel", 0.0)) * cfg.h_cut
        n0 = 1
        if lim > 0.0:
            travel = max(abs(z - z0), abs(vel[0]) * T / 8.0)
            need = min(int(getattr(cfg, "max_substeps", 1)), max(1, math.ceil(travel / lim)))
            n0 = 1 << (need - 1).bit_length()
        # a failed FE step leaves the model untouched, but earlier sub-steps of a split one
        # have advanced it: snapshot before any multi-step attempt
        last: ContactConvergenceError | None = None
        snap = fe.snapshot() if n0 > 1 else None
        tries = (n0, 1, 2 * n0, 4 * n0) if n0 > 1 else (1, 2, 4)  # 1 = the FE's own split
        for n in tries:
            if n > 1 and snap is None:
                snap = fe.snapshot()
            try:
                res = self._fe_advance(T, z0, z, vel, n)
                if n != n0:
                    self.fe_retries += 1
                self._last_nsub = n
                return res
            except ContactConvergenceError as err:
                last = err
                if snap is not None:
                    fe.restore(snap)
        raise last

    def _geo_contact_depth(self) -> float:
        """Cached :meth:`_contact_depth_geometric`: recomputed when the active element set
        changed, or when the blade is within reach of the bone (5 periods at the maximum
        pressing speed + 0.5 mm), where the bone surface's small deflection matters."""
        version = self.fe.active_version
        reach = 5.0 * self._v_press_max * self._T + 0.5e-3
        if (version != self._geo_version
                or (math.isfinite(self._geo_zc) and self._geo_zc - self.scene.depth < reach)):
            self._geo_zc = self._contact_depth_geometric()
            self._geo_version = version
        return self._geo_zc

    def _fe_advance(self, T: float, z0: float, z: float, vel, n: int) -> StepResult:
        """n equal FE sub-steps of T / n from depth z0 to z (linear), slicing velocity vel[0]."""
        y = self.scene.y_pose
        for k in range(1, n + 1):
            res = self.fe.step(T / n, pose=(y, z0 + (z - z0) * k / n), velocity=vel)
        return res

    def _needs_probe(self) -> bool:
        """Finite-difference probes (one extra FE step each, replayed from a snapshot taken
        before the period's FE step) are taken: of the bone's normal stiffness k_b on the first
        period that ends in (or very near) bone contact, and again after the number of contact
        nodes changed while on bone (k_b grows with the contact set); of the bone friction's
        stick spring k_t = d F_b,x / dx when on bone with slicing on, until a sticking contact
        has measured it (at most 5 tries; prior friction_stiffness_ratio * k_b). A secant of
        F_x lagging by a period cannot follow Coulomb stick/slip: it gave +-mu F_n chatter."""
        near = math.isfinite(self._z_c) and self.scene.depth > self._z_c - 1e-6
        need_z = near and (not self._k_b_measured or self._reprobe)
        if not (need_z or self._bone_n):  # (the common case: no probe of either kind)
            self._probe_plan = (False, False)
            return False
        # (pure pressing with no slicing command and no friction force needs no x tangent)
        sliding_or_loaded = (self.scene.data.ctrl[self.scene._ax] != 0.0
                             or self._F[0] != 0.0 or abs(self.scene.velocity[0]) > 1e-9)
        need_x = bool(self.config.slicing and self.config.has_bone and (self._bone_n or need_z)
                      and sliding_or_loaded
                      and (self._reprobe or (not self._k_t_measured and self._kt_tries < 5)))
        self._probe_plan = (need_z, need_x)
        return need_z or need_x

    def _update_tangent(self, res: StepResult, dq, snap, q, vel) -> None:
        """Secant update of the tissue tangent, FD probe of the bone stiffness; dq (dx, dz) the
        period's travel, m."""
        # (scalar code on the 3-vectors: ~5x cheaper than NumPy here)
        (fx, _, fz), (bx, _, bz) = res.force.tolist(), res.bone_force.tolist()
        (fx0, _, fz0), (bx0, _, bz0) = self._F.tolist(), self._F_bone.tolist()
        dqx, dqz = dq
        # secant over the period; only when the blade moved >= dq_min (else relaxation at a
        # fixed pose would be read as stiffness). Depth: the tissue part (the bone has its
        # spring), capped by the tissue's penalty stiffness. Slicing: the whole F_x (friction
        # on tissue and bone: a stiff stick spring, ~0 when sliding), capped by the bone's.
        if abs(dqz) >= self.secant_min_travel:
            k = -((fz - bz) - (fz0 - bz0)) / dqz
            self._k[1] = min(max(k, 0.0), self.k_tissue_prior)
        if abs(dqx) >= self.secant_min_travel:
            k = -((fx - bx) - (fx0 - bx0)) / dqx
            self._k[0] = min(max(k, 0.0), self.k_tissue_prior)
        if not res.bone_contact:
            if fz - bz == 0.0:
                self._k[1] = 0.0
            return
        if snap is None:
            return
        need_z, need_x = self._probe_plan
        after = self.fe.snapshot()
        T, z0, n = self.control_period, float(snap.arrays["blade"][1]), self._last_nsub
        try:
            if need_z:
                self.fe.restore(snap)
                pr = self._fe_advance(T, z0, q[1] + self._probe_dz, vel, n)
                kb = -(pr.bone_force[2] - res.bone_force[2]) / self._probe_dz
                if np.isfinite(kb) and kb > 0.0:
                    self._k_b = float(kb)
                    if not self._k_t_measured:
                        self._k_t = self.config.friction_stiffness_ratio * self._k_b
                    self._k_b_measured = True
                    self.probes += 1
            if need_x:
                self.fe.restore(snap)
                vx = (vel[0] + self._probe_dx / T, vel[1], vel[2])
                pr = self._fe_advance(T, z0, q[1], vx, n)
                kt = -(pr.bone_force[0] - res.bone_force[0]) / self._probe_dx
                self.probes += 1
                self._kt_tries += 1
                # only a sticking contact measures the stick spring (sliding gives ~0)
                if np.isfinite(kt) and kt > 1e-3 * self._k_b:
                    self._k_t = float(min(kt, self.k_bone_prior))
                    self._k_t_measured = True
        except ContactConvergenceError:
            pass
        self.fe.restore(after)

    def _result(self, warns, res, readings=None, state=None) -> CouplingStep:
        """The period's CouplingStep; ``readings``: the F/T reading and servo forces of
        :func:`envs.coupling_kernels.end_period`, ``state``: (depth m, x m, v_x, v_z m/s) of
        the blade (None: read them here)."""
        sc = self.scene
        if readings is None:
            ftf, ftt = sc.read_ft()
            act = sc.actuator_force()
        else:
            r = np.array(readings)
            ftf, ftt, act = r[:3], r[3:6], r[6:]
        if state is None:
            depth, x, velocity = sc.depth, sc.x, sc.velocity
        else:
            depth, x = state[0], state[1]
            velocity = np.array([state[2], 0.0, state[3]])
        ft_mean, touched, peak = self._period_stats
        if self._bone_n:
            peak = max(peak, abs(float(self._F_bone[2])))
        return CouplingStep(time=self.time, depth=depth, x=x, velocity=velocity,
                            force=self._F.copy(), moment=self._M.copy(), ft_force=ftf,
                            ft_torque=ftt, ft_force_mean=np.array(ft_mean),
                            actuator_force=act, bone_contact=self._bone_n,
                            bone_touch=touched or self._bone_n, bone_force_peak=peak, fe=res,
                            stiffness=(float(self._k[1]), float(self._k[0]), float(self._k_b),
                                       float(self._k_t)),
                            healthy=self.health.ok, warnings=tuple(warns))
