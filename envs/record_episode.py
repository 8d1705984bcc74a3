"""Record one BladeCut-v0 episode of a scripted baseline as an animated GIF.

    python -m envs.record_episode --out out/episode.gif
    python -m envs.record_episode --out out/oracle.gif --policy oracle --thickness 6e-3

Each frame: the MuJoCo scene (left) and the FE cross-section coloured by Tresca stress (right).
Headless machines render through MuJoCo's EGL context (chosen by the environment when there is
no display).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
from PIL import Image

import envs  # noqa: F401  (registers BladeCut-v0)
from analytics.argtypes import integer, number
from envs.baselines import BASELINES
from envs.bladecut_v0 import MIN_THICKNESS
from envs.tissue.presets import FIDELITIES


def record(out: str | Path, policy: str = "oracle", fidelity: str = "fast",
           thickness: float | None = 5e-3, seed: int = 0, every: int = 2,
           max_frames: int = 80, width: int = 960, height: int = 480) -> Path:
    """Run one episode of the baseline ``policy`` (a key of :data:`BASELINES`) and write every
    ``every``-th frame (at most ``max_frames``) to the GIF ``out``, played at real time.
    ``thickness`` (m) fixes the tissue thickness (None: drawn). Returns the path written."""
    if policy not in BASELINES:
        raise ValueError(f"policy must be one of {sorted(BASELINES)}, got {policy!r}")
    if every < 1 or max_frames < 1:
        raise ValueError(f"every and max_frames must be >= 1, got {every!r}, {max_frames!r}")
    env = gym.make("BladeCut-v0", fidelity=fidelity, render_mode="rgb_array", width=width,
                   height=height)
    pi = BASELINES[policy](env)
    options = None if thickness is None else {"tissue_thickness": thickness}
    obs, _ = env.reset(seed=seed, options=options)
    frames = [env.render()]
    step = 0
    done = False
    while not done and len(frames) < max_frames:
        action, _ = pi.predict(obs)
        obs, _r, terminated, truncated, _info = env.step(action)
        step += 1
        done = terminated or truncated
        if step % every == 0 or done:
            frames.append(env.render())
    dt_ms = 1000.0 * env.unwrapped.dt * every
    env.close()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=max(int(dt_ms), 20),
                   loop=0)
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line (``python -m envs.record_episode --help``); exit status 2 on bad input."""
    ap = argparse.ArgumentParser(prog="python -m envs.record_episode",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/episode.gif", help="GIF path (default %(default)s)")
    ap.add_argument("--policy", default="oracle", choices=sorted(BASELINES),
                    help="scripted baseline that drives the blade (default %(default)s)")
    ap.add_argument("--fidelity", default="fast", choices=sorted(FIDELITIES),
                    help="cutting-model preset (default %(default)s)")
    ap.add_argument("--thickness", type=number(0.0), default=5e-3,
                    help=f"tissue thickness, m: 0 (drawn at random) or from {MIN_THICKNESS:g} "
                         f"to the blade height, 0.02 (default %(default)s)")
    ap.add_argument("--seed", type=integer(0), default=0,
                    help="reset seed: the randomized parameters (default %(default)s)")
    ap.add_argument("--every", type=integer(1), default=2,
                    help="keep every N-th step as a frame (default %(default)s)")
    ap.add_argument("--max-frames", type=integer(1), default=80,
                    help="stop after this many frames (default %(default)s)")
    ap.add_argument("--width", type=integer(64), default=960,
                    help="frame width in pixels, >= 64 (default %(default)s)")
    ap.add_argument("--height", type=integer(64), default=480,
                    help="frame height in pixels, >= 64 (default %(default)s)")
    a = ap.parse_args(argv)
    try:
        path = record(a.out, a.policy, a.fidelity, a.thickness or None, a.seed, a.every,
                      a.max_frames, a.width, a.height)
    except ValueError as e:  # the environment's own checks (a tissue deeper than the blade)
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
