"""BladeCut-v0: cut as deep as possible through tissue on bone without chipping the bone.

A deboning robot presses (and slices) a blade through a tissue layer of unknown thickness on
bone. It senses the bone's proximity only through the blade forces. The blade is a MuJoCo body on
a two-axis mount driven by velocity servos; the tissue is the cutting finite-element model of
:mod:`envs.tissue` (fidelity presets of :mod:`envs.tissue.presets`); the two are advanced
together by :class:`envs.blade_mujoco.CoupledBladeTissue`, one control period per env step
(the coupling scheme and its stability: docs/coupling.md). The environment itself is described
in docs/environment.md.

Conventions: SI units; project axes x along the blade (slicing), y across it, z = depth, pointing
down into the material from the tissue surface; forces are those on the blade (F_z < 0 while the
tissue pushes the blade up).

Action: Box([-1, 1]^2), float32, clipped to the box: (a_z, a_x) -> commanded blade velocities
v_z = a_z * max_press_speed (> 0 presses deeper, < 0 withdraws) and v_x = a_x * max_slice_speed.
The drives are proportional-integral velocity servos with force limits (docs/coupling.md): in
free motion and in steady cutting the blade moves at the commanded speed; against the bone the
force rises with the servo's compliance (1 / kp = 4 um/N along z) up to its force limit.
A non-finite or non-real action (complex, text) raises ValueError naming ``action``.

Observation (float64, see :attr:`BladeCutEnv.observation_structure` and
:attr:`BladeCutEnv.obs_slices`), only what a real robot measures:

* ``depth``: blade travel along z since the first contact with the tissue surface, m (0 before
  it), from the z encoder zeroed at the first period in which the blade touches the tissue;
* ``contact``: 1.0 once that first contact has happened, else 0.0;
* ``x``: slicing travel from the x encoder, m;
* ``velocity``: (v_z, v_x), m/s;
* ``force``: the F/T sensor's force averaged over the control period (its 1 kHz readings
  behind a period-long boxcar anti-aliasing filter, so a touch inside the period shows in that
  period), tared for the tool weight, as (F_z pressing, F_y lateral, F_x slicing), N, with
  Gaussian noise of standard deviation ``force_noise`` N per component;
* ``previous_action``: the (clipped) action of the previous step (0 after reset);
* ``force_history``: the measured ``force`` of the ``force_history`` previous periods, newest
  first, 3 components each (zeros before the first steps);
* ``force_slope``: the slope of the measured pressing force (-F_z, N) against the encoder depth
  (m) over the last ``force_slope_windows[k]`` of new depth, N/m, one per window: a least-squares
  line through the readings of the periods that took the blade deeper than it had been, from
  ``FORCE_SLOPE_START`` = 0.5 mm on (past the cut initiation; :func:`pressing_force_slopes`);
  0 until the readings in a window span half of it; saturating at +-``FORCE_SLOPE_RANGE``. The
  remaining layer stiffens as it thins, so this slope rises near the bone (docs/cutting.md
  section 6a); over a window of 0.5-1 mm it averages the sensor noise of a slow approach
  (25-50 readings at 1 mm/s), which the ``force_history`` of a few periods cannot.

The tissue thickness, the bone position, the true (noise-free) force, the cut depth, the bone's
strength and every other randomized parameter are privileged: they are in ``info`` only.

Bone chip: the FE mesh resolves the edge's contact with the bone over one node, so the edge
pressure is a sub-grid estimate (:mod:`analytics.edge_contact`): the Hertz line contact of the
edge, a cylinder of radius ``edge_radius``, on the bone (its modulus and Poisson's ratio from
the tissue configuration, the steel blade's compliance included), loaded by the period's peak
FE bone force spread along the blade length ``length_x``:
``p_edge = sqrt((F_bone / length_x) E* / (pi edge_radius))`` (``info["edge_pressure_peak"]``,
Pa). The bone chips in the first period in which ``p_edge`` exceeds the episode's strength
``bone_strength`` (drawn per episode from ``bone_strength_range``; ``info["chip_pressure"]``).
``info["bone_touched"]`` and ``info["bone_chipped"]`` say whether the blade has touched,
chipped, the bone at any period of the episode so far; ``info["bone_contact"]`` whether it
touches it in this period.

Reward (each term is an ``info`` entry; every weight a constructor argument, >= 0):
``reward_progress = progress_weight * (increase of the cut depth in m)``,
``reward_chip = -chip_weight`` in the period in which the bone chips,
``reward_bone_force = -bone_force_weight * F_bone`` (N, the period's peak bone contact force,
``info["bone_force"]``; the FE force at the period's end is ``info["bone_force_end"]``),
``reward_time = -time_weight * dt`` and ``reward_ctrl = -ctrl_cost_weight * dt * |a|^2``
(``dt`` = control period, s: time and effort are priced per second, so the balance does not
change with ``frame_skip``); ``reward`` is their sum.

Episode end: ``terminated`` on a bone chip (``terminate_on="chip"``, the default) or on any
touch of the bone (``terminate_on="touch"``; None: neither), on a cut through to within
``cut_through_margin`` of the bone (``terminate_on_cut_through``, off by default: the
termination itself would tell the policy where the bone is), when the blade is withdrawn more
than ``withdraw_height`` above the tissue surface (the robot's way of saying "done"), or when the
slicing travel leaves ``|x| <= slice_limit``. ``truncated`` when the simulation becomes
unhealthy (MuJoCo warning or non-finite state, FE contact non-convergence, force or speed
bound: ``info["sim_failure"]`` True and the reason in ``info["sim_failure_reason"]``), and by
``max_episode_steps`` of the registration (TimeLimit). Success (``info["is_success"]``): the
uncut tissue under the cut is at most ``cut_through_margin`` and the bone is not chipped.

Version history:

* v0, second task, observation with the force slope (current): the ``force_slope`` entry
  (``force_slope_windows``), the signal of the slope baseline: a feed-forward policy could not
  compute it from four past readings. Models trained without it do not load.
* v0, second task: the failure is a bone chip, not a touch: a sub-grid Hertz
  estimate of the edge pressure against a per-episode bone strength; episodes end on a chip by
  default (``terminate_on``), success needs no chip instead of no touch, the flat per-touch
  penalty gave way to a chip penalty (``chip_weight``), time is priced at 0.5 per second
  instead of 0.1.
  The id stays ``BladeCut-v0`` (pre-release).
* v0, first task: any touch of the bone ended the episode with a flat penalty
  (``bone_contact_weight``) and counted as the failure.
"""

from __future__ import annotations

import math
import os
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import replace

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from numpy.typing import NDArray

from analytics import edge_contact
from analytics.validation import finite_array, in_range
from envs.blade_mujoco import CoupledBladeTissue, CouplingStep, world_to_project
from envs.tissue.config import TissueConfig
from envs.tissue.mesh import TISSUE as TISSUE_LAYER
from envs.tissue.presets import (CUTTING_BLADE, FIDELITIES, ROWS_MIN, cutting_config,
                                 preset_h_cut)

__all__ = ["BladeCutEnv", "pressing_force_slopes", "RANDOMIZED", "RANDOMIZATION_BOUNDS", "REWARD_TERMS", "END_FLAGS",
           "TERMINATE_ON"]

#: Parameters drawn at every reset (in this order), each from its ``<name>_range`` constructor
#: argument; ``reset(options={name: value})`` fixes any of them. (A new parameter goes last:
#: the draws of the others from a seed stay those of before.)
RANDOMIZED: tuple[str, ...] = ("tissue_thickness", "modulus_scale", "relaxation_time_scale",
                               "tau_c", "G_c", "mu", "force_noise", "bone_strength")

#: The reward terms (``info`` keys, in summation order).
REWARD_TERMS: tuple[str, ...] = ("reward_progress", "reward_chip", "reward_bone_force",
                                 "reward_time", "reward_ctrl")

#: The termination causes (``info`` flags).
END_FLAGS: tuple[str, ...] = ("bone_chip_end", "bone_contact_end", "cut_through", "withdrawn",
                              "out_of_workspace")

#: The bone events an episode can end on (``terminate_on``; None: neither).
TERMINATE_ON: tuple[str | None, ...] = ("chip", "touch", None)

#: allowed values of each randomized parameter but tissue_thickness (whose bounds are
#: MIN_THICKNESS and the blade height): (lower bound, whether it is allowed, upper bound,
#: allowed). The upper bounds are physical limits, each a factor of several beyond the soft
#: tissues it could stand for (docs/environment.md, "Domain randomization"): tissue 10 times
#: stiffer than the preset (E(0) = 6.9 MPa, cartilage), relaxation 100 times slower (times of
#: hours: elastic within an episode), a Tresca initiation stress of 10 MPa (400 times the
#: preset's), a fracture energy of 10 kJ/m^2 (above the highest reported for muscle, 8), a
#: friction coefficient of 0.6 (1.5 times the default range's top; knife-food fits reach 1,
#: but from mu = 0.73 on the step's frictional contact problem can fail to converge, on the
#: finer meshes first: benchmarks/stress_sim_failures.py), a sensor noise of 1 N rms (of the
#: order of the cutting force) and a bone strength of 500 MPa (twice cortical bone's).
RANDOMIZATION_BOUNDS: dict[str, tuple[float, bool, float, bool]] = {
    "modulus_scale": (0.0, False, 10.0, True),
    "relaxation_time_scale": (0.0, False, 100.0, True),
    "tau_c": (0.0, False, 10e6, True),
    "G_c": (0.0, False, 10e3, True),
    "mu": (0.0, True, 0.6, True),
    "force_noise": (0.0, True, 1.0, True),
    "bone_strength": (0.0, False, 500e6, True)}

#: thinnest tissue a scene accepts, m: ROWS_MIN rows of the finest preset's elements (a tissue
#: thinner than ROWS_MIN h_cut of the chosen preset is meshed with ROWS_MIN rows)
MIN_THICKNESS = ROWS_MIN * min(f.h_cut for f in FIDELITIES.values())

#: range of the position encoders (m): far beyond the workspace
ENCODER_RANGE = 0.1

#: largest ``reset_noise_scale``, m: the edge starts 1 mm above the tissue, so with at most
#: 0.5 mm of noise it starts 0.5-1.5 mm above (never in it)
MAX_RESET_NOISE = 0.5e-3

#: encoder depth from which the readings enter the force slope, m: the cut initiates within
#: the first 0.2-0.5 mm, where the force climbs from 0 to its plateau at 10-30 N/mm; in the
#: record, that climb would dominate the slopes' scale (and VecNormalize's statistics of them)
#: against the 0.3-4 N/mm of the approach
FORCE_SLOPE_START = 0.5e-3

#: range of the force slope entries, N/m (they saturate there): 2.5 times the bone approach's
#: 4 N/mm
FORCE_SLOPE_RANGE = 1e4

#: the scene's cameras (assets/bladecut.xml), by name
CAMERAS = ("section", "oblique")

_WEIGHTS = ("progress_weight", "chip_weight", "bone_force_weight", "time_weight",
            "ctrl_cost_weight")


def _number(name: str, value, low: float, high: float = np.inf, *, low_open: bool = True,
            high_open: bool = True) -> float:
    """``value`` as a float inside (low, high) (bounds closed where asked); ValueError naming
    ``name`` and the allowed interval otherwise (also for a non-number)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    return in_range(name, v, low, high, low_open=low_open, high_open=high_open)


def _windows(name: str, value) -> tuple[float, ...]:
    """A tuple of depth windows, each in (0, 0.01] m; ValueError naming ``name`` otherwise."""
    try:
        a = finite_array(name, value).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a tuple of depths in (0, 0.01] m, "
                         f"got {value!r}") from None
    for v in a:
        in_range(name, v, 0.0, 0.01, high_open=False)
    return tuple(float(v) for v in a)


def pressing_force_slopes(depth: NDArray[np.float64], force: NDArray[np.float64],
                          windows: tuple[float, ...]) -> NDArray[np.float64]:
    """Least-squares slope of ``force`` against ``depth`` over the readings within each of
    ``windows`` (m) of the last depth, N/m ((len(windows),); 0 where fewer than two readings, or
    readings spanning less than half the window, lie in it).

    depth : (n,) strictly increasing depths, m. force : (n,) forces at them, N."""
    out = np.zeros(len(windows))
    n = depth.shape[0]
    if n < 2:
        return out
    last = depth[-1]
    for k, w in enumerate(windows):
        i = int(np.searchsorted(depth, last - w))
        if n - i < 2 or last - depth[i] < 0.5 * w:
            continue
        z = depth[i:] - depth[i:].mean()
        out[k] = float(z @ force[i:]) / float(z @ z)
    return out


def _range(name: str, value, low: float, high: float, low_closed: bool,
           high_closed: bool = True) -> tuple[float, float]:
    """Validate a (low, high) pair with low <= high inside [low, high] (each bound open unless
    ``low_closed``, ``high_closed``); ValueError naming ``name`` and the allowed interval."""
    try:
        a = finite_array(name, value).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high) of finite numbers, "
                         f"got {value!r}") from None
    if a.shape != (2,) or a[0] > a[1]:
        raise ValueError(f"{name} must be a pair (low, high) with low <= high, got {value!r}")
    for v in a:
        in_range(name, v, low, high, low_open=not low_closed, high_open=not high_closed)
    return float(a[0]), float(a[1])


class BladeCutEnv(gym.Env, EzPickle):
    """The BladeCut-v0 environment (module docstring: spaces, reward, episode end).

    Parameters
    ----------
    fidelity : cutting-model preset, a key of ``envs.tissue.presets.FIDELITIES``: "fast",
        "train", "default" or "accurate" (element size at the cut 0.625 / 0.25 / 0.25 /
        0.125 mm, finer for a tissue thinner than 8 elements: see ``thickness_range``; `train`
        grades its rows toward the bone and releases the cut front gradually, keeping the
        bone-approach signal of `accurate`: the training configs' preset, docs/cutting.md
        section 6a).
    frame_skip : MuJoCo substeps of 1 ms per env step (integer >= 1, not a bool); control period
        dt = frame_skip ms (default 10 ms).
    max_press_speed : blade speed along z at |a_z| = 1, m/s, in (0, 0.05] (the z servo's command
        range); default 0.02 (0.2 mm per 10 ms period).
    max_slice_speed : blade speed along x at |a_x| = 1, m/s, in (0, 0.1] (the x servo's command
        range); default 0.05.
    progress_weight : reward per metre of new cut depth, >= 0; default 1000 (1 per mm).
    chip_weight : penalty for chipping the bone (once, in the period it chips), >= 0; default
        10 (more than the whole progress reward of the thickest tissue, 8).
    bone_force_weight : penalty per newton of the period's peak bone contact force, >= 0;
        default 0.1 (a light touch of 1-3 N costs 0.1-0.3, pressing at the drive's 100 N 10 a
        period).
    time_weight : penalty per second of episode time, >= 0; default 0.5.
    ctrl_cost_weight : penalty per second per unit |a|^2, >= 0; default 0.1.
    terminate_on : end the episode at the first bone chip ("chip", the default), at the first
        touch of the bone ("touch": the first task's rule) or on neither (None).
    edge_radius : radius of the blade's edge in the chip model, m, > 0; default 25e-6, the
        preset blade's (``envs.tissue.presets.CUTTING_BLADE``; docs/environment.md).
    bone_strength_range : compressive strength of the bone (the chip threshold of the edge
        pressure), Pa, in (0, 500e6], drawn uniformly at reset; default (100e6, 200e6),
        cortical bone (docs/environment.md, "Bone chip").
    terminate_on_cut_through : end the episode once the uncut tissue under the cut is at most
        ``cut_through_margin`` (True or False; default False: that end would reveal the
        bone's position).
    cut_through_margin : uncut tissue thickness, m, >= 0, below which the cut counts as through
        (``info["is_success"]`` and the optional termination); default 0.2e-3.
    withdraw_height : the episode ends when the edge is more than this above the undeformed
        tissue surface, m, > 1e-3 (the blade starts 1 mm above it); default 3e-3.
    slice_limit : the episode ends when |x| (slicing travel) exceeds this, m, > 0; default
        0.02 (the tissue block is 4 blade lengths = 60 mm long, the blade 15 mm).
    thickness_range : tissue thickness, m, drawn uniformly at reset; default (3e-3, 8e-3). Both
        ends in [``MIN_THICKNESS`` = 1 mm, blade height = 20 mm]. The cutting model needs >= 8
        element rows: a tissue thinner than 8 h_cut of the preset (fast: 5 mm, default: 2 mm,
        accurate: 1 mm) is meshed with 8 rows (``envs.tissue.presets.preset_h_cut``).
    modulus_scale_range : factor on every Prony modulus (E_inf and the E_i; K if given) of the
        preset tissue, in (0, 10]; default (0.7, 1.3): piece-to-piece stiffness scatter.
    relaxation_time_scale_range : factor on the Prony relaxation times, in (0, 100]; default
        (0.5, 2).
    tau_c_range : critical Tresca stress of cut initiation, Pa, in (0, 10e6]; default
        (15e3, 35e3) around the preset's 25 kPa.
    G_c_range : fracture energy, J/m^2, in (0, 10e3]; default (300, 700) around the preset's
        500.
    mu_range : blade-tissue Coulomb friction coefficient, in [0, 2]; default (0.2, 0.4) around
        0.3.
    force_noise_range : standard deviation of the force sensor noise, N, in [0, 1]; default
        (0.01, 0.1) (a small F/T sensor's resolution to a noisy cell).
    force_history : number of previous force readings in the observation, integer >= 0;
        default 4.
    force_slope_windows : depth windows of the ``force_slope`` entries, m, each in (0, 0.01]
        (a tuple; empty: no entry); default (0.25e-3, 0.5e-3, 1e-3): the slope baseline's
        0.3 mm and two longer ones that average the noise of a slow approach.
    model_cache_size : coupled models (MuJoCo scene + FE model with its factorizations) kept
        for reuse, keyed by the tissue configuration, integer >= 1; default 4. A reset with a
        configuration seen before (e.g. parameters fixed by ``options``) skips the build.
    reset_noise_scale : half-width, m, of a uniform random offset of the blade's starting
        height (1 mm above the tissue) at every reset, in [0, ``MAX_RESET_NOISE`` = 0.5e-3];
        default 0 (no offset: the same start as without it, and no extra random draw). As in
        Gymnasium's MuJoCo v5 environments, drawn from ``self.np_random`` after the episode's
        parameters; each distinct start builds its coupled model anew (20-50 ms).
    render_mode : None, "rgb_array", "depth_array" or "human" (a pygame window; without a
        display it draws into SDL's dummy video driver). "depth_array": an (height, width)
        float32 depth image of the MuJoCo scene alone, m from the camera (the FE section has
        no depth).
    width, height : frame size in pixels (integers >= 64): the left half is the MuJoCo view
        from the camera, the right half the FE cross-section coloured by Tresca stress.
        Defaults 960 x 480.
    camera_name : MuJoCo camera of the left panel, one of :data:`CAMERAS`: "oblique" (the
        default when neither ``camera_name`` nor ``camera_id`` is given) or "section".
    camera_id : the same by index into :data:`CAMERAS`, or -1 for MuJoCo's free camera (set by
        ``default_camera_config``); give at most one of ``camera_name`` and ``camera_id``.
    default_camera_config : attributes of the free camera (``mujoco.MjvCamera``: "distance",
        "azimuth", "elevation", "lookat", ...), applied over MuJoCo's default free camera of
        the scene; given alone, it selects the free camera (as in Gymnasium's v5 envs).
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 100}

    def __init__(self, fidelity: str = "default", frame_skip: int = 10,
                 max_press_speed: float = 0.02, max_slice_speed: float = 0.05,
                 progress_weight: float = 1000.0, chip_weight: float = 10.0,
                 bone_force_weight: float = 0.1, time_weight: float = 0.5,
                 ctrl_cost_weight: float = 0.1, terminate_on: str | None = "chip",
                 terminate_on_cut_through: bool = False, cut_through_margin: float = 0.2e-3,
                 withdraw_height: float = 3e-3, slice_limit: float = 0.02,
                 thickness_range: tuple[float, float] = (3e-3, 8e-3),
                 modulus_scale_range: tuple[float, float] = (0.7, 1.3),
                 relaxation_time_scale_range: tuple[float, float] = (0.5, 2.0),
                 tau_c_range: tuple[float, float] = (15e3, 35e3),
                 G_c_range: tuple[float, float] = (300.0, 700.0),
                 mu_range: tuple[float, float] = (0.2, 0.4),
                 force_noise_range: tuple[float, float] = (0.01, 0.1),
                 bone_strength_range: tuple[float, float] = (100e6, 200e6),
                 edge_radius: float = CUTTING_BLADE.edge_radius,
                 force_history: int = 4,
                 force_slope_windows: tuple[float, ...] = (0.25e-3, 0.5e-3, 1e-3),
                 model_cache_size: int = 4,
                 reset_noise_scale: float = 0.0,
                 render_mode: str | None = None, width: int = 960, height: int = 480,
                 camera_name: str | None = None, camera_id: int | None = None,
                 default_camera_config: dict | None = None):
        args = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        EzPickle.__init__(self, **args)
        if not isinstance(fidelity, str) or fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {sorted(FIDELITIES)}, got {fidelity!r}")
        self.fidelity = fidelity
        self._base = cutting_config(fidelity)
        for name in _WEIGHTS:
            setattr(self, name, _number(name, args[name], 0.0, low_open=False))
        if terminate_on not in TERMINATE_ON:
            raise ValueError(f"terminate_on must be one of {list(TERMINATE_ON)}, "
                             f"got {terminate_on!r}")
        self.terminate_on = terminate_on
        self.edge_radius = _number("edge_radius", edge_radius, 0.0)
        b = self._base
        #: contact modulus of the steel blade on the bone, Pa
        self.contact_modulus = edge_contact.contact_modulus(
            edge_contact.STEEL_E, edge_contact.STEEL_NU, b.bone_E, b.bone_nu)
        if not isinstance(terminate_on_cut_through, (bool, np.bool_)):
            raise ValueError(f"terminate_on_cut_through must be True or False, "
                             f"got {terminate_on_cut_through!r}")
        self.terminate_on_cut_through = bool(terminate_on_cut_through)
        self.cut_through_margin = _number("cut_through_margin", cut_through_margin, 0.0,
                                          low_open=False)
        self.withdraw_height = _number("withdraw_height", withdraw_height, 1e-3)
        self.slice_limit = _number("slice_limit", slice_limit, 0.0)
        self.force_history = self._count("force_history", force_history, 0)
        self.force_slope_windows = _windows("force_slope_windows", force_slope_windows)
        self.model_cache_size = self._count("model_cache_size", model_cache_size, 1)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.width = self._count("width", width, 64)
        self.height = self._count("height", height, 64)
        self.camera_id, self.default_camera_config = _camera(camera_name, camera_id,
                                                             default_camera_config)
        self.reset_noise_scale = _number("reset_noise_scale", reset_noise_scale, 0.0,
                                         MAX_RESET_NOISE, low_open=False, high_open=False)
        # ranges; the thickness range is checked against the scene (blade height) below
        h_min = MIN_THICKNESS
        th = _range("thickness_range", thickness_range, h_min, np.inf, True)
        self._ranges: dict[str, tuple[float, float]] = {"tissue_thickness": th}
        for name, (low, low_closed, high, high_closed) in RANDOMIZATION_BOUNDS.items():
            self._ranges[name] = _range(f"{name}_range", args[f"{name}_range"], low, high,
                                        low_closed, high_closed)
        frame_skip = self._count("frame_skip", frame_skip, 1)
        self._cache: OrderedDict[TissueConfig, CoupledBladeTissue] = OrderedDict()
        # a first model (the thinnest tissue, the cheapest) for the scene's constants
        self._params = {k: float(0.5 * (lo + hi)) for k, (lo, hi) in self._ranges.items()}
        self._params["tissue_thickness"] = float(th[0])
        self._coupled = self._coupled_for(self._tissue_config(self._params), frame_skip)
        scene = self._coupled.scene
        self._max_thickness = float(scene.blade_height)
        _range("thickness_range", th, h_min, self._max_thickness, True)
        vlim = scene.velocity_limit
        self.max_press_speed = _number("max_press_speed", max_press_speed, 0.0, vlim[0],
                                       high_open=False)
        self.max_slice_speed = _number("max_slice_speed", max_slice_speed, 0.0, vlim[1],
                                       high_open=False)
        self.frame_skip = self._coupled.frame_skip
        self.dt = float(self._coupled.control_period)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        #: tare of the F/T sensor: the tool weight in project axes, N
        self._tare = scene.blade_mass * world_to_project(scene.model.opt.gravity)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        #: observation layout: name -> number of entries, in order (as Gymnasium's MuJoCo v5)
        self.observation_structure = {"depth": 1, "contact": 1, "x": 1, "velocity": 2,
                                      "force": 3, "previous_action": 2,
                                      "force_history": 3 * self.force_history,
                                      "force_slope": len(self.force_slope_windows)}
        ends = np.cumsum(list(self.observation_structure.values()))
        #: name -> slice of the observation vector
        self.obs_slices = {k: slice(int(e - n), int(e)) for (k, n), e in
                           zip(self.observation_structure.items(), ends)}
        # sensor ranges (readings saturate there): encoders +-ENCODER_RANGE, velocities the
        # coupling's health bound (10 x the largest servo command), forces its force bound
        # (50 x the largest servo force); an episode ends long before the first two are reached
        bound = {"depth": ENCODER_RANGE, "contact": 1.0, "x": ENCODER_RANGE,
                 "velocity": self._coupled.velocity_bound, "force": self._coupled.force_bound,
                 "previous_action": 1.0, "force_history": self._coupled.force_bound,
                 "force_slope": FORCE_SLOPE_RANGE}
        high = np.concatenate([np.full(n, bound[k]) for k, n in
                               self.observation_structure.items()])
        low = -high
        low[self.obs_slices["contact"]] = 0.0
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self._obs_low, self._obs_high = low, high
        self._renderer = None
        self._renderer_model = None
        self._section = None
        self._window = None
        self._start_episode(self._coupled.reset())

    @staticmethod
    def _count(name: str, value, low: int) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        return int(value)

    # ------------------------------------------------------------------ models
    def _tissue_config(self, p: dict[str, float]) -> TissueConfig:
        """The cutting configuration of the fidelity preset with the parameters ``p``."""
        b = self._base
        mat = b.material
        s, ts = p["modulus_scale"], p["relaxation_time_scale"]
        material = replace(mat, E_inf=mat.E_inf * s, E_i=tuple(e * s for e in mat.E_i),
                           tau_i=tuple(t * ts for t in mat.tau_i),
                           K=None if mat.K is None else mat.K * s)
        th = p["tissue_thickness"]
        return replace(b, tissue_thickness=th, h_cut=preset_h_cut(self.fidelity, th, b.depth_ratio),
                       material=material,
                       fracture=replace(b.fracture, tau_c=p["tau_c"], G_c=p["G_c"]),
                       blade=replace(b.blade, mu=p["mu"]))

    def _coupled_for(self, cfg: TissueConfig, frame_skip: int) -> CoupledBladeTissue:
        """The coupled model of ``cfg`` from the LRU cache, built on a miss."""
        c = self._cache.pop(cfg, None)
        if c is None:
            c = CoupledBladeTissue(cfg, frame_skip=frame_skip)
            while len(self._cache) >= self.model_cache_size:
                self._cache.popitem(last=False)
        self._cache[cfg] = c
        return c

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Draw the episode's parameters (:data:`RANDOMIZED`, each uniform in its range, from
        ``self.np_random``; ``options`` = {name: value} fixes any of them, within the bounds of
        the corresponding ``*_range`` argument) and reset the blade 1 mm above the tissue."""
        super().reset(seed=seed)
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"options must be None or a mapping {{name: value}} of parameters "
                             f"of {list(RANDOMIZED)}, got {options!r}")
        fixed = dict(options or {})
        unknown = sorted(set(fixed) - set(RANDOMIZED))
        if unknown:
            raise ValueError(f"options has unknown keys {unknown}; allowed: {list(RANDOMIZED)}")
        u = self.np_random.uniform(size=len(RANDOMIZED))  # always all: same stream per seed
        p = {k: float(lo + ui * (hi - lo)) for (k, (lo, hi)), ui in zip(self._ranges.items(), u)}
        for k, v in fixed.items():
            if k == "tissue_thickness":
                lo, hi = MIN_THICKNESS, self._max_thickness
                p[k] = _number(k, v, lo, hi, low_open=False, high_open=False)
            else:
                low, low_closed, high, high_closed = RANDOMIZATION_BOUNDS[k]
                p[k] = _number(k, v, low, high, low_open=not low_closed,
                               high_open=not high_closed)
        self._params = {k: float(v) for k, v in p.items()}  # (floats: copied into info)
        cfg = self._tissue_config(p)
        if self.reset_noise_scale > 0.0:  # (no draw at 0: the default's stream is unchanged)
            s = self.reset_noise_scale
            cfg = replace(cfg, initial_pose=(cfg.y_cut, -1e-3 + self.np_random.uniform(-s, s)))
        self._coupled = self._coupled_for(cfg, self.frame_skip)
        self._start_episode(self._coupled.reset())
        if self.render_mode == "human":
            self.render()
        return self._get_obs(), self._get_info()

    def _start_episode(self, cs: CouplingStep) -> None:
        self._cs = cs
        self._contact_depth: float | None = None
        self._cut_depth = 0.0
        self._bone_touched = False
        self._bone_chipped = False
        self._edge_pressure = 0.0
        self._prev_action = np.zeros(2)
        self._history = np.zeros((self.force_history, 3))
        self._press_depth = np.empty(64)  # (encoder depth, pressing force) of the new depths
        self._press_force = np.empty(64)
        self._n_press = 0
        self._slopes = np.zeros(len(self.force_slope_windows))
        self._measured = self._measure(cs)
        self._terms = dict.fromkeys(REWARD_TERMS, 0.0)
        self._ends = dict.fromkeys(END_FLAGS, False)

    def step(self, action):
        a = np.asarray(action)
        if a.dtype.kind not in "iuf":  # a cast would drop an imaginary part, or fail unnamed
            raise ValueError(f"action must be 2 real numbers in [-1, 1], got {action!r}")
        a = a.astype(np.float64, copy=False)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got shape {a.shape}")
        a0, a1 = a.tolist()
        if not (math.isfinite(a0) and math.isfinite(a1)):
            raise ValueError(f"action must be finite (in [-1, 1]^2), got {a.tolist()!r}")
        a0, a1 = min(max(a0, -1.0), 1.0), min(max(a1, -1.0), 1.0)  # (np.clip: 10x the cost)
        a = np.array([a0, a1])
        cs = self._coupled.step(a0 * self.max_press_speed, a1 * self.max_slice_speed)
        self._cs = cs
        fe = cs.fe
        if fe is not None:
            if self._contact_depth is None and fe.n_contact > 0:
                self._contact_depth = cs.depth
            new_cut = float(fe.cut_depth)
        else:
            new_cut = self._cut_depth
        progress = max(new_cut - self._cut_depth, 0.0)
        self._cut_depth = max(new_cut, self._cut_depth)
        self._bone_touched |= cs.bone_touch
        self._edge_pressure = edge_contact.peak_pressure(
            cs.bone_force_peak / self._base.length_x, self.edge_radius, self.contact_modulus)
        chip = not self._bone_chipped and self._edge_pressure > self._params["bone_strength"]
        self._bone_chipped |= chip
        self._terms = {
            "reward_progress": self.progress_weight * progress,
            "reward_chip": -self.chip_weight * float(chip),
            "reward_bone_force": -self.bone_force_weight * cs.bone_force_peak,
            "reward_time": -self.time_weight * self.dt,
            "reward_ctrl": -self.ctrl_cost_weight * self.dt * (a0 * a0 + a1 * a1),
        }
        reward = float(sum(self._terms.values()))
        self._ends = {
            "bone_chip_end": self.terminate_on == "chip" and chip,
            "bone_contact_end": self.terminate_on == "touch" and cs.bone_touch,
            "cut_through": self.terminate_on_cut_through and self._uncut <= self.cut_through_margin,
            "withdrawn": cs.depth < -self.withdraw_height,
            "out_of_workspace": abs(cs.x) > self.slice_limit,
        }
        terminated = bool(any(self._ends.values()))
        truncated = not cs.healthy
        # the previous reading goes into the history, then the new one is taken
        if self.force_history:
            self._history[1:] = self._history[:-1]  # (np.roll costs 10x more)
            self._history[0] = self._measured
        self._measured = self._measure(cs)
        if self.force_slope_windows and self._encoder_depth >= FORCE_SLOPE_START:
            self._record_press(self._encoder_depth, -self._measured[0])
        self._prev_action = a
        if self.render_mode == "human":
            self.render()
        return self._get_obs(), reward, terminated, truncated, self._get_info()

    # ------------------------------------------------------------------ privileged state
    @property
    def episode_parameters(self) -> dict[str, float]:
        """The current episode's parameters, :data:`RANDOMIZED` name -> value (privileged)."""
        return dict(self._params)

    @property
    def blade_depth(self) -> float:
        """True depth of the blade edge below the undeformed tissue surface, m (privileged)."""
        return self._coupled.scene.depth

    @property
    def true_force(self) -> NDArray[np.float64]:
        """(3,) noise-free cutting force on the blade (F_x, F_y, F_z), N (privileged)."""
        return self._cs.force.copy()

    @property
    def servo_gain(self) -> NDArray[np.float64]:
        """(2,) velocity gains (kv_z, kv_x) of the servos, N s/m."""
        m = self._coupled.scene.model
        return np.array([m.actuator("v_z").gainprm[0], m.actuator("v_x").gainprm[0]])

    # ------------------------------------------------------------------ observation, info
    def _measure(self, cs: CouplingStep) -> NDArray[np.float64]:
        """Tared, noisy F/T force as (F_z, F_y, F_x), N: the period mean of the sensor's
        substep readings (:attr:`CouplingStep.ft_force_mean`) plus the noise."""
        fx, fy, fz = cs.ft_force_mean.tolist()  # (scalar code: ~3x cheaper on 3-vectors)
        tx, ty, tz = self._tare.tolist()
        s = self._params["force_noise"]
        n0, n1, n2 = self.np_random.standard_normal(3).tolist()
        return np.array([(fz - tz) + s * n0, (fy - ty) + s * n1, (fx - tx) + s * n2])

    @property
    def _encoder_depth(self) -> float:
        """The z encoder's reading: blade travel since the first contact, m (0 before it)."""
        c = self._contact_depth
        return self._cs.depth - c if c is not None else 0.0

    def _record_press(self, depth: float, force: float) -> None:
        """Keep (depth, pressing force) of a period that took the blade deeper than before
        and refit the ``force_slope`` entries."""
        n = self._n_press
        if n and depth <= self._press_depth[n - 1]:
            return
        if n == self._press_depth.shape[0]:
            self._press_depth = np.concatenate((self._press_depth, np.empty(n)))
            self._press_force = np.concatenate((self._press_force, np.empty(n)))
        self._press_depth[n] = depth
        self._press_force[n] = force
        self._n_press = n + 1
        self._slopes = pressing_force_slopes(self._press_depth[:n + 1], self._press_force[:n + 1],
                                             self.force_slope_windows)

    @property
    def _uncut(self) -> float:
        """Tissue left under the cut, m (privileged)."""
        return max(self._params["tissue_thickness"] - self._cut_depth, 0.0)

    def _get_obs(self) -> NDArray[np.float64]:
        cs = self._cs
        touched = self._contact_depth is not None
        obs = np.concatenate(([self._encoder_depth, float(touched), cs.x, cs.velocity[2],
                               cs.velocity[0]], self._measured, self._prev_action, self._history.ravel(),
                              self._slopes))
        # (np.clip's Python wrapper costs ~4x the two ufuncs)
        return np.minimum(np.maximum(obs, self._obs_low), self._obs_high)

    def _get_info(self) -> dict:
        cs = self._cs
        fe = cs.fe
        th = self._params["tissue_thickness"]
        info = {
            **self._terms,
            **self._params,
            "cut_depth": self._cut_depth,
            "uncut_thickness": self._uncut,
            "blade_depth": cs.depth,
            "remaining_thickness": th - cs.depth,
            "bone_depth": th,
            "bone_contact": bool(cs.bone_touch),
            "bone_force": cs.bone_force_peak,
            "bone_force_end": math.hypot(*fe.bone_force.tolist()) if fe is not None else 0.0,
            "true_force": cs.force.copy(),
            "bone_touched": self._bone_touched,
            "bone_chipped": self._bone_chipped,
            "edge_pressure_peak": self._edge_pressure,
            "chip_pressure": self._params["bone_strength"],
            "is_success": bool(self._uncut <= self.cut_through_margin and not self._bone_chipped),
            **self._ends,
            "sim_failure": not cs.healthy,
            "sim_failure_reason": "; ".join(self._coupled.health.reasons),
        }
        return info

    # ------------------------------------------------------------------ rendering
    def render(self):
        """rgb_array: an (height, width, 3) uint8 frame; depth_array: an (height, width)
        float32 depth image of the MuJoCo scene, m; human: shows the rgb frame (returns None)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode="
                            "'rgb_array', 'depth_array' or 'human' to the constructor")
            return None
        if self.render_mode == "depth_array":
            return self._scene_image()
        frame = np.concatenate([self._scene_image(), self._section_image()], axis=1)
        if self.render_mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def _scene_image(self) -> NDArray[np.uint8] | NDArray[np.float32]:
        """The MuJoCo panel: (height, width // 2, 3) uint8, or for depth_array the
        (height, width) float32 depth, m."""
        import mujoco

        model = self._coupled.scene.model
        depth = self.render_mode == "depth_array"
        w = self.width if depth else self.width // 2
        if self._renderer is None or self._renderer_model is not model:
            if self._renderer is not None:
                self._renderer.close()
            _use_egl_without_display()
            model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), w)
            model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
            self._renderer = mujoco.Renderer(model, self.height, w)
            if depth:
                self._renderer.enable_depth_rendering()
            self._renderer_model = model
            self._camera = self.camera_id
            if self.camera_id == -1:  # the free camera of this scene, then the user's settings
                self._camera = mujoco.MjvCamera()
                mujoco.mjv_defaultFreeCamera(model, self._camera)
                _set_camera(self._camera, self.default_camera_config)
        self._renderer.update_scene(self._coupled.scene.data, camera=self._camera)
        _draw_fe_tissue(self._renderer.scene, self._coupled, self._params["tau_c"])
        return self._renderer.render().copy()

    def _section_image(self) -> NDArray[np.uint8]:
        if self._section is None:
            self._section = _SectionPanel(self.width - self.width // 2, self.height)
        return self._section.draw(self._coupled, self._params)

    def _show(self, frame: NDArray[np.uint8]) -> None:
        if self._window is None:
            os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
            if not _has_display():
                os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
            import pygame

            pygame.display.init()
            pygame.display.set_caption("BladeCut-v0")
            self._window = pygame.display.set_mode((frame.shape[1], frame.shape[0]))
            self._clock = pygame.time.Clock()
        import pygame

        self._window.blit(pygame.surfarray.make_surface(frame.swapaxes(0, 1)), (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.metadata["render_fps"])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._window is not None:
            import pygame

            pygame.display.quit()
            self._window = None
        self._section = None


def _camera(camera_name: str | None, camera_id: int | None,
            default_camera_config: dict | None) -> tuple[int, dict]:
    """The panel's camera as Gymnasium's MuJoCo v5 environments take it: (index into
    :data:`CAMERAS` or -1 for the free camera, the free camera's settings)."""
    import mujoco

    if camera_name is not None and camera_id is not None:
        raise ValueError(f"give at most one of camera_name and camera_id, got {camera_name!r} "
                         f"and {camera_id!r}")
    config = {} if default_camera_config is None else default_camera_config
    if not isinstance(config, dict):
        raise ValueError(f"default_camera_config must be a dict of mujoco.MjvCamera "
                         f"attributes, got {default_camera_config!r}")
    allowed = [k for k in dir(mujoco.MjvCamera) if not k.startswith("_")]
    unknown = sorted(set(config) - set(allowed))
    if unknown:
        raise ValueError(f"default_camera_config has unknown keys {unknown}; allowed: "
                         f"{allowed}")
    scratch = mujoco.MjvCamera()  # the values' types and shapes, checked on a scratch camera
    for key, value in config.items():
        try:
            _set_camera(scratch, {key: value})
        except (TypeError, ValueError):
            raise ValueError(f"default_camera_config[{key!r}] = {value!r} is not a value of "
                             f"mujoco.MjvCamera.{key} (now {getattr(scratch, key)!r})") from None
    if camera_name is not None:
        if camera_name not in CAMERAS:
            raise ValueError(f"camera_name must be one of {list(CAMERAS)}, got {camera_name!r}")
        camera_id = CAMERAS.index(camera_name)
    elif camera_id is None:
        camera_id = -1 if default_camera_config is not None else CAMERAS.index("oblique")
    if (isinstance(camera_id, bool) or not isinstance(camera_id, (int, np.integer))
            or not -1 <= camera_id < len(CAMERAS)):
        raise ValueError(f"camera_id must be an integer in [-1, {len(CAMERAS) - 1}] (-1: the "
                         f"free camera), got {camera_id!r}")
    if default_camera_config is not None and camera_id != -1:
        raise ValueError(f"default_camera_config sets the free camera (camera_id=-1), but "
                         f"camera {CAMERAS[camera_id]!r} was chosen")
    return int(camera_id), dict(config)


def _tissue_boxes(coupled: CoupledBladeTissue) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """The deformed FE tissue as world-frame boxes extruded along the block's length: each
    active tissue element of the meshed half and its mirror image (the model is symmetric
    about the cut plane) as the rectangle that spans its mean edge vectors. Returns centres
    (n, 3) m, half sizes (n, 3) m, rotations (n, 3, 3) (columns: the box axes in world) and the
    elements' Tresca stress (n,) Pa."""
    fe, sc = coupled.fe, coupled.scene
    m = sc.model
    g = m.geom("tissue").id
    keep = fe.active & (fe.layer == TISSUE_LAYER)
    quads = (fe.mesh.nodes + fe.displacements()[:, 1:])[fe.mesh.elements[keep]]  # (n, 4, 2)
    y_cut = coupled.config.y_cut
    halves = []
    for side in (-1.0, 1.0):  # world y = -(y - y_cut) for the meshed half, + for its mirror
        wy = side * (quads[..., 0] - y_cut)
        wz = sc.surface_height - quads[..., 1]
        halves.append(np.stack([wy, wz], axis=-1))
    q = np.concatenate(halves)  # (2n, 4, 2) in the world (y, z) plane
    u = 0.5 * ((q[:, 1] - q[:, 0]) + (q[:, 2] - q[:, 3]))
    v = 0.5 * ((q[:, 3] - q[:, 0]) + (q[:, 2] - q[:, 1]))
    lu = np.linalg.norm(u, axis=1)
    eu = u / lu[:, None]
    ev = np.stack([-eu[:, 1], eu[:, 0]], axis=1)  # x cross eu: a right-handed box frame
    hv = np.abs(np.einsum("ij,ij->i", ev, v))  # (the mirror half's quads turn the other way)
    n = q.shape[0]
    centre = np.column_stack([np.full(n, m.geom_pos[g, 0]), q.mean(axis=1)])
    half = np.column_stack([np.full(n, m.geom_size[g, 0]), 0.5 * lu, 0.5 * hv])
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0] = 1.0
    rot[:, 1:, 1] = eu
    rot[:, 1:, 2] = ev
    tresca = np.tile(fe.tresca()[keep], 2)
    return centre, half, rot, tresca


def _draw_fe_tissue(scene, coupled: CoupledBladeTissue, tau_c: float) -> None:
    """Replace the scene's fixed tissue box by the deformed FE tissue (:func:`_tissue_boxes`),
    coloured by Tresca stress as the section panel (viridis, 0 to 2 tau_c): the cut opens and
    the blade shows in it. The box geom stays in the model (its contact-free placeholder) and
    is made transparent in this scene only; boxes beyond the scene's capacity are left out."""
    import mujoco
    from matplotlib import colormaps

    g = coupled.scene.model.geom("tissue").id
    geoms = scene.geoms  # (a view of all maxgeom geoms: built once, not per index)
    for i in range(scene.ngeom):
        if geoms[i].objtype == mujoco.mjtObj.mjOBJ_GEOM and geoms[i].objid == g:
            geoms[i].rgba[3] = 0.0
    centre, half, rot, tresca = _tissue_boxes(coupled)
    rgba = colormaps["viridis"](np.clip(tresca / (2.0 * tau_c), 0.0, 1.0)).astype(np.float32)
    mats = rot.reshape(-1, 9)
    box = mujoco.mjtGeom.mjGEOM_BOX
    first = scene.ngeom
    n = min(len(centre), scene.maxgeom - first)
    for k in range(n):
        mujoco.mjv_initGeom(geoms[first + k], box, half[k], centre[k], mats[k], rgba[k])
    scene.ngeom = first + n


def _set_camera(camera, config: dict) -> None:
    """Set the ``mujoco.MjvCamera`` attributes of ``config`` (arrays such as "lookat" in
    place)."""
    for key, value in config.items():
        if isinstance(value, (list, tuple, np.ndarray)):
            getattr(camera, key)[:] = value
        else:
            setattr(camera, key, value)


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _use_egl_without_display() -> None:
    """Headless rendering whatever the import order: MuJoCo picks its OpenGL backend from
    MUJOCO_GL when it is first imported (GLFW when unset), and GLFW needs a display. Without
    one, point the Renderer's context class at MuJoCo's EGL context instead."""
    import sys

    import mujoco

    if _has_display():
        return
    gl = sys.modules[mujoco.Renderer.__module__].gl_context
    if getattr(gl, "GLContext", None) is not None and gl.GLContext.__module__.startswith(
            "mujoco.glfw"):
        from mujoco.egl import GLContext

        gl.GLContext = GLContext


class _SectionPanel:
    """The FE cross-section as an image: the deformed mesh (the meshed half y <= y_cut and its
    mirror image: the scene is symmetric about the cut plane) with the tissue coloured by the
    element Tresca stress (0 to twice the initiation stress tau_c), the bone in bone colour,
    the blade outline at its pose."""

    def __init__(self, width: int, height: int, dpi: int = 100):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import PolyCollection
        from matplotlib.figure import Figure

        self.fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.15, 0.1, 0.65, 0.82))
        self.cax = self.fig.add_axes((0.85, 0.08, 0.03, 0.84))
        self.tissue = PolyCollection([], cmap="viridis", edgecolors="none")
        self.bone = PolyCollection([], facecolors=(0.93, 0.9, 0.8), edgecolors=(0.6, 0.6, 0.6),
                                   linewidths=0.2)
        self.blade = PolyCollection([], facecolors=(0.78, 0.8, 0.84), edgecolors="r",
                                    linewidths=0.8)
        for c in (self.tissue, self.bone, self.blade):
            self.ax.add_collection(c)
        self.fig.colorbar(self.tissue, cax=self.cax, label="Tresca stress (kPa)")
        self.ax.set_aspect("equal", adjustable="box")
        self.ax.set_xlabel("y (mm)")
        self.ax.set_ylabel("depth z (mm)")
        self._limits = None

    def draw(self, coupled: CoupledBladeTissue, params: dict[str, float]) -> NDArray[np.uint8]:
        fe, cfg = coupled.fe, coupled.config
        X = fe.mesh.nodes + fe.displacements()[:, 1:]
        act = fe.active
        polys = X[fe.mesh.elements[act]] * 1e3
        mirror = polys.copy()
        mirror[..., 0] = 2e3 * cfg.y_cut - mirror[..., 0]
        bone = np.tile(fe.layer[act] == 1, 2)
        polys = np.concatenate([polys, mirror])
        tr = np.tile(fe.tresca()[act] / 1e3, 2)
        self.tissue.set_verts(list(polys[~bone]))
        self.tissue.set_array(tr[~bone])
        self.tissue.set_clim(0.0, 2.0 * params["tau_c"] / 1e3)
        self.bone.set_verts(list(polys[bone]))
        sc = coupled.scene
        self.blade.set_verts([(sc.blade_outline + [sc.y_pose, sc.depth]) * 1e3])
        half = min(4e-3, 0.5 * cfg.width)  # the 8 mm around the cut
        limits = ((cfg.y_cut - half) * 1e3, (cfg.y_cut + half) * 1e3, cfg.depth * 1e3, -3.0)
        if limits != self._limits:
            self.ax.set_xlim(limits[0], limits[1])
            self.ax.set_ylim(limits[2], limits[3])
            self._limits = limits
        self.ax.set_title(f"t = {coupled.time:.2f} s, cut {fe.cut_depth * 1e3:.2f} of "
                          f"{cfg.tissue_thickness * 1e3:.2f} mm", fontsize=9)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()
