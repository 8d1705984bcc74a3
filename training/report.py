"""The evaluation report: figures (matplotlib, Agg), a self-contained HTML page with every
figure embedded as a base64 PNG, ``metrics.json`` and a plain-text summary.

The page opens with two charts of every controller at every evaluated fidelity: yield against
chip rate (the trade-off; 95 % intervals on both axes) and the return. Then the results text
and tables, and the figures of the training preset: the learning curve (training episode
return and validation return against environment steps, per seed, with the baselines' test-set
returns as dashed lines), yield and chip rate against
tissue thickness per controller, pressing force against blade depth of typical episodes with
the bone depth marked, and a rendered frame of the cut (MuJoCo scene and the FE cross-section
coloured by Tresca stress). The resolved configuration and the library versions close the page,
folded (``<details>``).

``records`` throughout: fidelity -> controller label -> the episodes in test-set order, the
training preset first.
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from training.config import RunConfig  # noqa: E402
from training.history import RUN_STEPS, monitor_episodes  # noqa: E402
from training.rollout import EpisodeRecord, PolicySpec, controller_for, make_env  # noqa: E402
from training.scenarios import Scenario  # noqa: E402

__all__ = ["learning_curves", "cut_frame", "thickness_bins", "results_text", "write_report"]

_COLORS = {"plunge": "tab:orange", "threshold": "tab:green", "two_phase": "tab:red",
           "slope": "tab:brown", "oracle": "0.35"}
_PPO_COLORS = ("tab:blue", "tab:purple", "tab:cyan", "navy", "tab:pink")
#: marker of each fidelity's points in the return chart (the trade-off has a panel each)
_FIDELITY_MARKERS = ("o", "s", "^", "D")

Records = dict[str, dict[str, list[EpisodeRecord]]]


def _color(label: str, labels: list[str]) -> str:
    if label in _COLORS:
        return _COLORS[label]
    ppo = [k for k in labels if k not in _COLORS]
    return _PPO_COLORS[ppo.index(label) % len(_PPO_COLORS)]


# ---------------------------------------------------------------------------- data
def learning_curves(run_dir: Path, config: RunConfig) -> dict[int, dict[str, list[float]]]:
    """Seed -> the training episodes (``train_steps``: the run's cumulative env steps at each
    episode's end, the Monitor files' ``run_steps``, which a resume continues; ``train_return``)
    in step order, and the validation evaluations (``val_steps``, ``val_return`` mean and
    ``val_return_std`` over the validation scenarios, ``val_success`` rate) from EvalCallback's
    ``evaluations.npz``. Seeds without data are left out."""
    import pandas as pd

    out = {}
    for seed in config.seeds:
        d = Path(run_dir) / f"seed_{seed}"
        c: dict[str, list[float]] = {}
        monitors = sorted((d / "monitor").glob("*.monitor.csv"))
        if monitors:
            df = pd.concat([monitor_episodes(m, config.n_envs)[1] for m in monitors])
            df = df.sort_values(RUN_STEPS, kind="stable")
            c["train_steps"] = df[RUN_STEPS].astype(float).tolist()
            c["train_return"] = df["r"].astype(float).tolist()
        npz = d / "eval" / "evaluations.npz"
        if npz.is_file():
            with np.load(npz) as e:
                c["val_steps"] = e["timesteps"].astype(float).tolist()
                c["val_return"] = e["results"].mean(axis=1).tolist()
                c["val_return_std"] = e["results"].std(axis=1).tolist()
                if "successes" in e and e["successes"].size:
                    c["val_success"] = e["successes"].mean(axis=1).tolist()
        if c:
            out[seed] = c
    return out


def cut_frame(config: RunConfig, spec: PolicySpec | str, scenarios: list[Scenario],
              records: list[EpisodeRecord], label: str) -> tuple[NDArray[np.uint8], str]:
    """A rendered frame (``(height, width, 3)`` uint8) of ``label``'s episode on the test
    scenario of median thickness, at the period where the blade was deepest, and its caption.
    The episode is replayed (deterministic) in a rendering environment; ``spec`` is the
    baseline's name or the policy's (model, VecNormalize) pair."""
    i = len(scenarios) // 2
    s, rec = scenarios[i], records[i]
    k = int(np.argmax(rec.depth))
    env = make_env(config, render_mode="rgb_array")
    try:
        ctrl = controller_for(spec, env, config.algo, config.residual)
        obs, _ = env.reset(seed=s.seed, options=dict(s.options))
        ctrl.reset()
        for _ in range(k):
            obs, *_ = env.step(ctrl(obs))
        frame = env.render()
    finally:
        env.close()
    caption = (f"{label} on test scenario {s.index} (tissue {s.thickness * 1e3:.2f} mm), "
               f"t = {k * env.unwrapped.dt:.2f} s, the deepest blade position "
               f"({rec.depth[k] * 1e3:.2f} mm). Left: MuJoCo scene; right: FE cross-section "
               f"coloured by element Tresca stress (0 to 2 tau_c), bone in bone colour.")
    return frame, caption


def thickness_bins(records: list[EpisodeRecord], edges: NDArray[np.float64]) -> dict[str, list]:
    """Per thickness bin (``edges`` in m, the last bin closed): bin centres (mm), episode
    counts, chip rate, bone-touch rate and mean yield (NaN for an empty bin)."""
    th = np.array([r.thickness for r in records])
    b = np.clip(np.searchsorted(edges, th, side="right") - 1, 0, len(edges) - 2)
    n = np.bincount(b, minlength=len(edges) - 1)

    def mean(field: str) -> list[float]:
        v = np.array([float(getattr(r, field)) for r in records])
        with np.errstate(invalid="ignore", divide="ignore"):
            return (np.bincount(b, v, len(edges) - 1) / n).tolist()

    return {"centre_mm": (0.5e3 * (edges[1:] + edges[:-1])).tolist(), "n": n.tolist(),
            "chip_rate": mean("bone_chipped"), "touch_rate": mean("bone_touched"),
            "yield": mean("cut_yield")}


def _edges(records: dict[str, list[EpisodeRecord]], n_bins: int = 5) -> NDArray[np.float64]:
    th = [r.thickness for recs in records.values() for r in recs]
    return np.linspace(min(th), max(th) + 1e-12, n_bins + 1)


# ---------------------------------------------------------------------------- figures
def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _fig_learning_curve(curves: dict[int, dict[str, list[float]]],
                        baselines: dict[str, float]) -> bytes:
    """Training and validation returns per seed, with the scripted ``baselines``' mean test-set
    returns (name -> return) as horizontal lines on both panels."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.8))
    for name, ret in baselines.items():
        for ax in (a, b):
            ax.axhline(ret, color=_COLORS[name], ls="--", lw=1.0,
                       label=f"{name} (test set)" if ax is a else None)
    for seed, c in curves.items():
        if "train_return" in c:
            r = np.asarray(c["train_return"])
            w = max(1, min(20, r.size // 5))
            smooth = np.convolve(r, np.ones(w) / w, mode="valid")
            a.plot(c["train_steps"][w - 1:], smooth, label=f"seed {seed}")
        if "val_return" in c:
            m, sd = np.asarray(c["val_return"]), np.asarray(c["val_return_std"])
            b.errorbar(c["val_steps"], m, yerr=sd, marker="o", capsize=3, label=f"seed {seed}")
    a.set(xlabel="environment steps", ylabel="episode return",
          title="training episodes (running mean)")
    b.set(xlabel="environment steps", ylabel="return (mean ± std over scenarios)",
          title="validation set (deterministic)")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    if a.lines:  # one legend for both panels (the baselines' lines are the same)
        a.legend(fontsize=7, ncol=2)
    if b.containers:
        b.legend(handles=list(b.containers), fontsize=7)
    return _png(fig)


def _interval(s: dict[str, Any], scale: float = 1.0) -> tuple[float, list[list[float]]]:
    """(value, [[below], [above]]) of a summary (mean or aggregate value with ``ci``) for
    matplotlib's ``errorbar``, times ``scale``."""
    v = s["mean"] if "mean" in s else s["value"]
    lo, hi = s["ci"]
    # max(0, .): a bootstrap CI of equal values may miss the mean by rounding
    return scale * v, [[scale * max(v - lo, 0.0)], [scale * max(hi - v, 0.0)]]


def _points(section: dict[str, Any], algo: str) -> list[tuple[str, dict[str, Any], bool]]:
    """(label, summaries, is the aggregate over seeds) of every controller of a fidelity."""
    pts = [(k, m, False) for k, m in section["controllers"].items()]
    agg = section["policy_over_seeds"]
    if agg:
        pts.append((f"{algo}, IQM of {agg['seeds']} seeds", agg, True))
    return pts


def _fig_tradeoff(sections: dict[str, dict[str, Any]], algo: str,
                  goal: dict[str, float]) -> bytes:
    """Yield against chip rate, one panel per fidelity, 95 % intervals on both axes."""
    fig, axes = plt.subplots(1, len(sections), figsize=(5.6 * len(sections), 4.4),
                             sharey=True, squeeze=False)
    labels = list(next(iter(sections.values()))["controllers"])
    for ax, (fid, sec) in zip(axes[0], sections.items()):
        ax.add_patch(plt.Rectangle((-100, goal["min_yield"]), 100 + 100 * goal["max_chip_rate"],
                                   1, color="tab:green", alpha=0.12, lw=0, label="goal"))
        for label, m, agg in _points(sec, algo):
            col = "k" if agg else _color(label, labels)
            x, xerr = _interval(m["bone_chipped"], 100.0)
            y, yerr = _interval(m["cut_yield"])
            ax.errorbar(x, y, xerr=xerr, yerr=yerr, fmt="*" if agg else "o", ms=11 if agg else 6,
                        color=col, capsize=3, label=label)
        ax.set(xlabel="chip rate (%), 95% Wilson CI", title=f"fidelity {fid} ({sec['role']})",
               xlim=(-3, 103), ylim=(-0.02, 1.05))
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("yield, 95% bootstrap CI of the mean")
    axes[0][-1].legend(fontsize=8, loc="lower right")
    return _png(fig)


def _fig_returns(sections: dict[str, dict[str, Any]], algo: str) -> bytes:
    """Return per controller (95 % CI), one marker per fidelity."""
    first = next(iter(sections.values()))
    names = [label for label, _, _ in _points(first, algo)]
    labels = list(first["controllers"])
    fig, ax = plt.subplots(figsize=(8, 0.45 * len(names) + 1.4))
    offsets = np.linspace(-0.18, 0.18, len(sections)) if len(sections) > 1 else [0.0]
    for (fid, sec), dy, marker in zip(sections.items(), offsets, _FIDELITY_MARKERS):
        for label, m, agg in _points(sec, algo):
            x, xerr = _interval(m["return"])
            ax.errorbar(x, names.index(label) + dy, xerr=xerr, fmt=marker, capsize=3,
                        color="k" if agg else _color(label, labels),
                        mfc="none" if dy > 0 else None)
        ax.plot([], [], marker, color="0.3", mfc="none" if dy > 0 else None,
                label=f"{fid} ({sec['role']})")
    ax.set_yticks(range(len(names)), names)
    ax.invert_yaxis()
    ax.set(xlabel="episode return (mean, or IQM over seeds; 95% CI)",
           title="return per controller on the test set")
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=8)
    return _png(fig)


def _fig_thickness(records: dict[str, list[EpisodeRecord]]) -> bytes:
    labels = list(records)
    edges = _edges(records)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for label, recs in records.items():
        col = _color(label, labels)
        th = np.array([r.thickness for r in recs]) * 1e3
        a.scatter(th, [r.cut_yield for r in recs], s=8, alpha=0.35, color=col)
        bins = thickness_bins(recs, edges)
        a.plot(bins["centre_mm"], bins["yield"], "-o", color=col, label=label)
        b.plot(bins["centre_mm"], np.asarray(bins["chip_rate"]) * 100, "-o", color=col,
               label=label)
        b.plot(bins["centre_mm"], np.asarray(bins["touch_rate"]) * 100, ":", color=col)
    a.set(xlabel="tissue thickness (mm)", ylabel="yield = cut depth / thickness",
          title="yield (dots: episodes; lines: bin means)", ylim=(-0.02, 1.05))
    b.set(xlabel="tissue thickness (mm)", ylabel="rate (%)",
          title="chip rate (solid) and bone-touch rate (dotted) per thickness bin",
          ylim=(-3, 103))
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _png(fig)


def _typical(scenarios: list[Scenario]) -> list[int]:
    """Indices of the scenarios at the quartiles of the thickness (the test set is sorted)."""
    n = len(scenarios)
    return sorted({min(n - 1, round(q * (n - 1))) for q in (0.25, 0.5, 0.75)})


def _fig_traces(records: dict[str, list[EpisodeRecord]], scenarios: list[Scenario]) -> bytes:
    """One panel per controller (shared axes): the typical scenarios' pressing force against
    depth, one colour per scenario with its bone depth dashed in the same colour. (Drawn in one
    panel, the baselines' traces lie on top of one another until each stops.)"""
    labels = list(records)
    idx = _typical(scenarios)
    ncol = min(3, len(labels))
    nrow = -(-len(labels) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), sharex=True,
                             sharey=True, squeeze=False)
    colours = plt.cm.viridis(np.linspace(0.0, 0.8, len(idx)))
    for ax, label in zip(axes.flat, labels):
        for i, col in zip(idx, colours):
            r = records[label][i]
            k = int(np.argmax(r.depth)) + 1  # pressing up to the deepest point, then withdrawal
            ax.plot(r.depth[:k] * 1e3, r.force_z[:k], color=col, lw=1.4,
                    label=f"{scenarios[i].thickness * 1e3:.2f} mm")
            ax.plot(r.depth[k - 1:] * 1e3, r.force_z[k - 1:], color=col, lw=0.8, ls=":")
            hit = r.bone_force > 0
            if hit.any():
                ax.plot(r.depth[hit] * 1e3, r.force_z[hit], "x", color=col, ms=7)
            ax.axvline(scenarios[i].thickness * 1e3, color=col, ls="--", lw=1)
        ax.set_title(label, color=_color(label, labels), fontsize=11)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(labels):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("blade depth (mm)")
    for row in axes:
        row[0].set_ylabel("|F_z| (N)")
    axes[0][0].legend(title="tissue (dashed: bone)", fontsize=7, title_fontsize=7)
    return _png(fig)


def _fig_frame(frame: NDArray[np.uint8]) -> bytes:
    buf = io.BytesIO()
    plt.imsave(buf, frame, format="png")
    return buf.getvalue()


# ---------------------------------------------------------------------------- text
def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def _pct1(x: float) -> str:
    """A chip rate to 0.1 %: the goal's 2 % and a 100-episode Wilson bound of 3.7 % need it."""
    return f"{100 * x:.1f}%"


def _number(x: float, digits: int) -> str:
    """``digits`` decimals, or two significant digits where that would show a nonzero value
    as 0 (a peak bone force of 0.004 N reads 0.004, not 0.00)."""
    if x != 0.0 and abs(x) < 0.5 * 10.0 ** -digits:
        return f"{x:.2g}"
    return f"{x:.{digits}f}"


def _line(label: str, m: dict[str, Any]) -> str:
    y, c, t, sev = m["cut_yield"], m["bone_chipped"], m["bone_touched"], m["severity_given_contact"]
    sev_txt = (f"peak bone force {sev['mean']:.2f} N (mean over the {sev['n']} touch "
               f"episodes)" if sev else "no bone touch")
    ends = ", ".join(f"{k} {v}" for k, v in sorted(m["ends"].items()))
    return (f"{label}: yield {y['mean']:.3f} [{y['ci'][0]:.3f}, {y['ci'][1]:.3f}], chip "
            f"{_pct1(c['mean'])} [{_pct1(c['ci'][0])}, {_pct1(c['ci'][1])}], bone touch "
            f"{_pct(t['mean'])}, {sev_txt}, mean peak edge pressure "
            f"{m['edge_pressure_peak']['mean'] / 1e6:.0f} MPa, time {m['duration']['mean']:.2f} "
            f"s, blade work {m['blade_work']['mean']:.3f} J, return {m['return']['mean']:.2f} "
            f"[{m['return']['ci'][0]:.2f}, {m['return']['ci'][1]:.2f}]; episodes ended: {ends}.")


def _goal_text(fid: str, goal: dict[str, Any], limits: dict[str, float]) -> str:
    lo, hi = goal["policy_return_ci"]
    blo, bhi = goal["best_baseline_return_ci"]
    return (f"Goal at {fid}: {'MET' if goal['met'] else 'NOT MET'}. Policy: chip rate "
            f"{100 * goal['policy_chip_rate']:.1f}% ({'ok' if goal['chip_ok'] else 'above'} "
            f"{100 * limits['max_chip_rate']:.0f}%), yield {goal['policy_yield']:.3f} "
            f"({'ok' if goal['yield_ok'] else 'below'} {limits['min_yield']:.2f}), return CI "
            f"[{lo:.2f}, {hi:.2f}] against [{blo:.2f}, {bhi:.2f}] of the best non-privileged "
            f"baseline, {goal['best_baseline']} (return {goal['best_baseline_return']:.2f}, "
            f"yield {goal['best_baseline_yield']:.3f}, chip rate "
            f"{100 * goal['best_baseline_chip_rate']:.1f}%): "
            f"{'above' if goal['beats_best_baseline'] else 'not above'}.")


def results_text(result: dict[str, Any], records: Records) -> str:
    """The plain statement of the results: protocol, then per fidelity every controller's
    metrics (mean and 95 % CI) and the goal check, and where the policy fails at the training
    preset (thickness bins, failures)."""
    ev, goal = result["evaluation"], result["goal"]
    limits = goal["limits"]
    th = [s["tissue_thickness"] * 1e3 for s in result["scenarios"]]
    out = [f"Test set: {ev['test_scenarios']} held-out scenarios (tissue {min(th):.2f}-"
           f"{max(th):.2f} mm, every randomized parameter varied), the same for every "
           f"controller, at the fidelity presets {', '.join(ev['fidelities'])} (trained at "
           f"{ev['training_fidelity']}); policies deterministic ({result['algo']}), "
           f"VecNormalize statistics frozen"
           + (f"; the policies were warm-started from the {ev['warm_start']} baseline "
              f"(training.pretrain), which they must beat" if ev.get("warm_start") else "")
           + (f"; the policies' actions are corrections to the {ev['residual_on']} "
              f"baseline's (training.residual), which they must beat"
              if ev.get("residual_on") else "")
           + ". Values: mean [95% CI over the scenarios: bootstrap; Wilson for the rates].",
           f"Goal (chip rate <= {100 * limits['max_chip_rate']:.0f}%, yield >= "
           f"{limits['min_yield']:.2f}, return CI above the best non-privileged baseline's, at "
           f"every fidelity): {'MET' if goal['met'] else 'NOT MET'} ("
           + ", ".join(f"{f}: {'met' if v else 'not met'}" for f, v in goal["met_at"].items())
           + ")."]
    for fid, sec in result["fidelities"].items():
        out += ["", f"== fidelity {fid} ({sec['role']}) =="]
        out += [_line(k, m) for k, m in sec["controllers"].items()]
        agg = sec["policy_over_seeds"]
        if agg:
            y, c, r = agg["cut_yield"], agg["bone_chipped"], agg["return"]
            out += [f"{result['algo']} over {agg['seeds']} seeds: yield IQM {y['value']:.3f} "
                    f"[{y['ci'][0]:.3f}, {y['ci'][1]:.3f}], chip rate {_pct1(c['value'])} "
                    f"[{_pct1(c['ci'][0])}, {_pct1(c['ci'][1])}], return IQM {r['value']:.2f} "
                    f"[{r['ci'][0]:.2f}, {r['ci'][1]:.2f}] (stratified bootstrap); per-seed "
                    f"yields {', '.join(f'{v:.3f}' for v in y['per_seed'])}."]
        out.append(_goal_text(fid, sec["goal"], limits))
    train = records[ev["training_fidelity"]]
    for label in (k for k in train if k not in _COLORS):
        recs = train[label]
        bins = thickness_bins(recs, _edges(train))
        worst_c = int(np.nanargmax(bins["chip_rate"]))
        worst_y = int(np.nanargmin(bins["yield"]))
        fails = sum(r.end == "sim_failure" for r in recs)
        chips = (f"chips are most frequent at {bins['centre_mm'][worst_c]:.1f} mm "
                 f"({_pct(bins['chip_rate'][worst_c])} of {bins['n'][worst_c]} episodes)"
                 if any(r.bone_chipped for r in recs) else "no chip")
        out += ["", f"Where {label} fails (at {ev['training_fidelity']}): {chips}, the "
                    f"yield lowest at {bins['centre_mm'][worst_y]:.1f} mm "
                    f"({bins['yield'][worst_y]:.3f}); {fails} simulation failure(s), "
                    f"{sum(r.end == 'time_limit' for r in recs)} episode(s) hit the time limit."]
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------------------- writing
def _table(metrics: dict[str, dict[str, Any]], agg: dict[str, Any] | None, algo: str) -> str:
    def cell(s: dict[str, Any] | None, pct: bool = False, digits: int = 3,
             scale: float = 1.0) -> str:
        if s is None:
            return "–"
        f = _pct1 if pct else (lambda v: _number(scale * v, digits))
        return (f"{f(s['mean'])} <span class=ci>[{f(s['ci'][0])}, {f(s['ci'][1])}]</span>"
                f"<br><span class=sd>sd {f(s['std'])}</span>")

    head = ("<tr><th>controller</th><th>yield</th><th>chip rate</th><th>bone-touch rate</th>"
            "<th>peak bone force (N), all episodes</th><th>peak bone force (N), touch "
            "episodes</th><th>peak edge pressure (MPa)</th><th>time to finish (s)</th>"
            "<th>blade work (J)</th><th>return</th><th>success</th></tr>")
    rows = [f"<tr><td>{html.escape(k)}</td><td>{cell(m['cut_yield'])}</td>"
            f"<td>{cell(m['bone_chipped'], pct=True)}</td>"
            f"<td>{cell(m['bone_touched'], pct=True)}</td>"
            f"<td>{cell(m['peak_bone_force'], digits=2)}</td>"
            f"<td>{cell(m['severity_given_contact'], digits=2)}</td>"
            f"<td>{cell(m['edge_pressure_peak'], digits=0, scale=1e-6)}</td>"
            f"<td>{cell(m['duration'], digits=2)}</td><td>{cell(m['blade_work'])}</td>"
            f"<td>{cell(m['return'], digits=2)}</td><td>{100 * m['success_rate']:.0f}%</td>"
            "</tr>" for k, m in metrics.items()]
    if agg:
        def a(m: str, pct: bool = False, digits: int = 3, scale: float = 1.0) -> str:
            v = agg[m]
            f = _pct1 if pct else (lambda x: _number(scale * x, digits))
            return (f"{f(v['value'])} <span class=ci>[{f(v['ci'][0])}, {f(v['ci'][1])}]</span>"
                    f"<br><span class=sd>{v['aggregate']}</span>")
        rows.append(f"<tr class=agg><td>{html.escape(algo)}, {agg['seeds']} seeds</td>"
                    f"<td>{a('cut_yield')}</td><td>{a('bone_chipped', True)}</td>"
                    f"<td>{a('bone_touched', True)}</td><td>{a('peak_bone_force')}</td><td>–"
                    f"</td><td>{a('edge_pressure_peak', digits=0, scale=1e-6)}</td>"
                    f"<td>{a('duration')}</td><td>{a('blade_work')}</td>"
                    f"<td>{a('return', digits=2)}</td><td>–</td></tr>")
    return f"<table>{head}{''.join(rows)}</table>"


_CSS = """body{font-family:sans-serif;max-width:1150px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:13px;display:block;overflow-x:auto}td,th{border:1px
solid #ccc;padding:4px 7px;text-align:right}td:first-child{text-align:left}.ci{color:#555;
font-size:11px;white-space:nowrap}.sd{color:#888;font-size:11px}tr.agg{background:#eef}
img{max-width:100%}pre{background:#f6f6f6;padding:1em;white-space:pre-wrap;font-size:13px}
figcaption{font-size:13px;color:#444;margin-bottom:1.5em}summary{cursor:pointer;
font-weight:bold;margin:1em 0}"""


def _text_html(text: str) -> str:
    """:func:`results_text` as HTML: its ``== ... ==`` lines as headings, the others as
    paragraphs (prose that wraps, not a monospace block)."""
    out = []
    for line in text.splitlines():
        if line.startswith("== ") and line.endswith(" =="):
            out.append(f"<h3>{html.escape(line[3:-3])}</h3>")
        elif line:
            out.append(f"<p>{html.escape(line)}</p>")
    return "".join(out)


def _figure_html(name: str, png: bytes, caption: str) -> str:
    return (f"<figure><img alt='{name}' src='data:image/png;base64,"
            f"{base64.b64encode(png).decode()}'><figcaption>{html.escape(caption)}"
            f"</figcaption></figure>")


def write_report(out_dir: Path, result: dict[str, Any], records: Records,
                 curves: dict[int, dict[str, list[float]]],
                 frame: tuple[NDArray[np.uint8], str]) -> dict[str, Path]:
    """Write ``report.html``, ``metrics.json``, ``summary.txt`` and ``figures/*.png`` into
    ``out_dir``; returns name -> path ("html", "json", "text", and one per figure)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "figures").mkdir(exist_ok=True)
    scenarios = [Scenario(s["index"], s["seed"], {k: v for k, v in s.items()
                                                  if k not in ("index", "seed")})
                 for s in result["scenarios"]]
    ev, sections, algo = result["evaluation"], result["fidelities"], result["algo"]
    goal = result["goal"]["limits"]
    train_fid = ev["training_fidelity"]
    train = records[train_fid]
    # the charts that open the page: every controller at every fidelity
    charts = {
        "tradeoff": (_fig_tradeoff(sections, algo, goal), "Yield against chip rate of every "
                     "controller on the test set, one panel per fidelity preset: mean yield "
                     "with its 95% bootstrap CI, chip rate with its 95% Wilson interval (a "
                     "star: the IQM over training seeds with stratified-bootstrap intervals). "
                     f"Green: the goal (chip rate <= {100 * goal['max_chip_rate']:.0f}%, yield "
                     f">= {goal['min_yield']:.2f})."),
        "returns": (_fig_returns(sections, algo), "Episode return per controller with its 95% "
                    "CI, one marker per fidelity preset (filled: the training preset).")}
    figures = {
        "thickness": (_fig_thickness(train), f"Yield (left), chip and bone-touch rate (right) "
                      f"against tissue thickness, per controller, on the test set at "
                      f"{train_fid}."),
        "traces": (_fig_traces(train, scenarios), f"Measured pressing force against the true "
                   f"blade depth (below the undeformed surface), one panel per controller, for "
                   f"the test scenarios at the quartiles of the thickness (one colour each), at "
                   f"{train_fid}: solid while pressing down to the deepest point, dotted while "
                   f"withdrawing; dashed: that scenario's bone surface; x: periods in bone "
                   f"contact."),
        "frame": (_fig_frame(frame[0]), frame[1])}
    if curves:
        baselines = {b: m["return"]["mean"] for b, m in
                     sections[train_fid]["controllers"].items() if b in _COLORS}
        figures = {"learning_curve": (_fig_learning_curve(curves, baselines), "Learning curve: "
                   "training episode returns (running mean) and the return on the validation "
                   "set (EvalCallback, deterministic), per seed; dashed: each scripted "
                   f"baseline's mean return on the test set at {train_fid}."), **figures}
    paths = {}
    for name, (png, _) in {**charts, **figures}.items():
        paths[name] = out_dir / "figures" / f"{name}.png"
        paths[name].write_bytes(png)
    text = results_text(result, records)
    traces = {label: {str(i): {"depth_m": recs[i].depth.tolist(),
                               "force_z_N": recs[i].force_z.tolist(),
                               "bone_force_N": recs[i].bone_force.tolist()}
                      for i in _typical(scenarios)} for label, recs in train.items()}
    data = {**result, "learning_curves": {str(k): v for k, v in curves.items()},
            "typical_traces": {"fidelity": train_fid, "controllers": traces}, "summary": text}
    paths["json"] = out_dir / "metrics.json"
    paths["json"].write_text(json.dumps(data, indent=1, allow_nan=False,
                                        default=_json_default) + "\n")
    paths["text"] = out_dir / "summary.txt"
    paths["text"].write_text(text)
    models = "; ".join(f"{html.escape(k)}: <code>{html.escape(v[0])}</code>"
                       for k, v in result["policies"].items())
    tables = "".join(f"<h3>Fidelity {html.escape(f)} ({html.escape(sec['role'])})</h3>"
                     f"{_table(sec['controllers'], sec['policy_over_seeds'], algo)}"
                     for f, sec in sections.items())
    page = (f"<!doctype html><html><head><meta charset=utf-8><meta name=viewport "
            f"content='width=device-width, initial-scale=1'><title>BladeCut-v0 evaluation"
            f"</title><style>{_CSS}</style></head><body><h1>BladeCut-v0: {html.escape(algo)} "
            f"against the scripted baselines</h1>"
            f"{''.join(_figure_html(n, *v) for n, v in charts.items())}"
            f"<p>Run: <code>{html.escape(str(result['run']))}</code>; policy {models} "
            f"(deterministic actions, VecNormalize frozen); {ev['test_scenarios']} test "
            f"scenarios at {', '.join(ev['fidelities'])}, episodes run in "
            f"{ev['wall_time_s']:.0f} s on {ev['workers']} process(es).</p><h2>Results</h2>"
            f"{_text_html(text)}<h2>Metrics</h2><p>Mean [95% CI of the mean: "
            f"bootstrap; Wilson for the rates], standard deviation; yield = final cut depth / "
            f"tissue thickness.</p>{tables}<h2>Figures (training preset {html.escape(train_fid)})"
            f"</h2>{''.join(_figure_html(n, *v) for n, v in figures.items())}"
            f"<details><summary>Configuration (resolved)</summary><pre>"
            f"{html.escape(yaml.safe_dump(result['config'], sort_keys=False))}</pre></details>"
            f"<details><summary>Versions</summary><pre>"
            f"{html.escape(yaml.safe_dump(result['versions']))}</pre></details>"
            f"</body></html>")
    paths["html"] = out_dir / "report.html"
    paths["html"].write_text(page)
    return paths


def _json_default(o):
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")
