"""The paper's figures from a recorded session, as PNG files (matplotlib, Agg backend)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hubot.report.session import Episode, Session  # noqa: E402

DPI = 96


def _save(fig, path: Path) -> str:
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path.name


def person_path(s: Session, ep: Episode) -> tuple[np.ndarray, np.ndarray]:
    """The glove's pixel path (n, 2) and sim times (n,) over the episode's frames, from the sim's truth."""
    rows = [(t["glove"]["u"], t["glove"]["v"], t["sim_time_s"]) for t in s.truth_of_frames(*ep.frames)
            if t.get("glove") and t["glove"].get("visible")]
    a = np.array(rows, dtype=float).reshape(-1, 3)
    return a[:, :2], a[:, 2]


def robot_path(s: Session, ep: Episode) -> tuple[str, np.ndarray, np.ndarray, list[dict]]:
    """The arm that played the gesture's motion: (arm, xyz (n, 3) m, sim times, truths). For an answer it is
    the first arm the motion's ``answering`` event names; for a trial, the arm that moved most.

    The window is the played gesture itself, from the motion's events: it starts after the approach to
    the first configuration (an answer's ``approach_s``; a trial's clip ends ``HOLD_END_S`` before its
    ``reproduced`` event) and lasts the clip's duration as played, an arm's phase delay added. A
    recording without those fields falls back to the middle ``duration_s`` of the played window.
    """
    if ep.result_t_ns is None or ep.played_t_ns is None:
        return "right", np.zeros((0, 3)), np.zeros(0), []
    best: tuple[str, np.ndarray, list[dict]] = ("right", np.zeros((0, 3)), [])
    # An answer's first arm plays this node's motion (the other one, in a combination, another motion).
    arms = list(ep.delays_s)[:1] or ["right", "left"]
    for arm in arms:
        if ep.play_start_t_ns is not None and ep.play_s:
            t0 = ep.play_start_t_ns + int(ep.delays_s.get(arm, 0.0) * 1e9)
            truths = s.truth_between(t0, t0 + int(ep.play_s * 1e9))
        else:
            mid_ns, half_ns = (ep.result_t_ns + ep.played_t_ns) // 2, int(ep.duration_s * 5e8)
            truths = s.truth_between(max(ep.result_t_ns, mid_ns - half_ns), min(ep.played_t_ns, mid_ns + half_ns))
        xyz = np.array([t["end_effectors"][arm] for t in truths if arm in t.get("end_effectors", {})], dtype=float)
        if len(xyz) and (not len(best[1]) or np.abs(np.diff(xyz, axis=0)).sum() > np.abs(np.diff(best[1], axis=0)).sum()):
            best = (arm, xyz, truths)
    times = np.array([t["sim_time_s"] for t in best[2]], dtype=float)[:len(best[1])]
    return best[0], best[1], times, best[2]


def compared_path(s: Session, ep: Episode) -> tuple[str, np.ndarray, np.ndarray, str]:
    """The robot hand path to compare with the person's: (arm of the learned motion, xyz, sim times, label).

    An answer played on the other arm is the learned motion mirrored through the body's sagittal
    plane (``docs/behaviour.md``): that hand's path is mirrored back (y -> -y) before it is compared,
    or a square drawn by the left hand would read as a square drawn backwards.
    """
    arm, xyz, times, _ = robot_path(s, ep)
    own = ep.detail.get("arm") if ep.result == "recognised" else None
    if own in ("right", "left") and own != arm and len(xyz):
        return own, xyz * np.array([1.0, -1.0, 1.0]), times, f"robot's {arm} hand, mirrored back"
    return arm, xyz, times, f"robot's {arm} hand"


def reach_axes(ax, arm: str, xyz: np.ndarray, plane_x_m: float | None = None, colour: str = "tab:orange") -> None:
    """The robot hand's path (n, 3) on fixed axes: the arm's reachable region in the target plane (grey,
    ``motion_cpu/planning/reach.py``), seen from the front, so its size reads against what the arm can reach."""
    from common.config.learning import Ssga2Config
    from motion_cpu.planning import reach

    region = reach.region(arm, Ssga2Config().target_plane_x_m if plane_x_m is None else plane_x_m)
    y0, y1, z0, z1 = region.extent_m()
    ax.contourf(region.ys, region.zs, region.mask.T.astype(float), levels=[0.5, 1.5], colors=["0.9"])
    ax.contour(region.ys, region.zs, region.mask.T.astype(float), levels=[0.5], colors=["0.6"], linewidths=0.8)
    if len(xyz):
        ax.plot(xyz[:, 1], xyz[:, 2], "-", color=colour)
        ax.plot(xyz[0, 1], xyz[0, 2], "o", color="tab:green")
        size = reach.plane_extent_m(xyz) * 100.0
        ax.text(0.02, 0.02, f"{size:.0f} cm across", transform=ax.transAxes, fontsize=7)
    pad = 0.04
    # Seen from the front, facing the robot: its left (+y) on the viewer's right.
    ax.set_xlim(y0 - pad, y1 + pad)
    ax.set_ylim(z0 - pad, z1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("y (m, robot's left)", fontsize=7)
    ax.set_ylabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)


def fig7(s: Session, ep: Episode, out: Path, n: int = 4) -> str:
    """Head-camera frames with the detected hand marked, beside the robot reproducing it (outside view);
    in the last column the person's hand path (image) above the robot hand's path on the arm's reach."""
    frames = [f for f in range(ep.frames[0], ep.frames[1] + 1) if f in s.camera]
    picks = [frames[int(i)] for i in np.linspace(0, len(frames) - 1, n)] if frames else []
    _, _, _, truths = robot_path(s, ep)
    poses = [truths[int(i)] for i in np.linspace(0, len(truths) - 1, n)] if truths else []
    fig, all_axes = plt.subplots(2, n + 1, figsize=(2.6 * (n + 1), 4.6))
    axes = all_axes[:, :n]
    uv, _ = person_path(s, ep)
    a = all_axes[0, n]
    if len(uv):
        a.plot(uv[:, 0], uv[:, 1], "-", color="tab:blue")
        a.plot(uv[0, 0], uv[0, 1], "o", color="tab:green")
    a.set_xlim(0, 160)
    a.set_ylim(120, 0)
    a.set_aspect("equal")
    a.set_title("person's hand (px)", fontsize=8)
    a.tick_params(labelsize=6)
    arm, xyz, _, label = compared_path(s, ep)
    reach_axes(all_axes[1, n], arm, xyz)
    all_axes[1, n].set_title(f"{label}, on its reach", fontsize=8)
    for k in range(n):
        ax = axes[0, k]
        if k < len(picks):
            ax.imshow(s.frame_image(picks[k]))
            h = s.hands.get(picks[k])
            if h and h.get("found"):
                ax.add_patch(plt.Circle((h["u"], h["v"]), 6, fill=False, color="red", lw=1.5))
            ax.set_title(f"frame {picks[k]}", fontsize=8)
        ax.axis("off")
        ax = axes[1, k]
        ax.axis("off")
    if poses:
        from hubot.report.robot_view import RobotView  # PyBullet loads only when a robot is drawn
        with RobotView() as view:
            for k, t in enumerate(poses):
                axes[1, k].imshow(view.render(t.get("joints", {})))
                axes[1, k].set_title(f"robot, t={t['sim_time_s']:.1f} s", fontsize=8)
    fig.suptitle(f"Fig. 7: the person draws {ep.name} (head camera, detected hand in red); "
                 f"the robot reproduces it", fontsize=9)
    return _save(fig, out)


def fig8(s: Session, out: Path) -> str:
    """The SOM node selected at each trial, by gesture (filled: a new node, hollow: a known one)."""
    eps = [e for e in s.episodes if e.result in ("trial", "recognised")]
    names = sorted({e.name or "?" for e in eps})
    colours = {n: plt.cm.tab10(i % 10) for i, n in enumerate(names)}
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    for k, e in enumerate(eps):
        new = bool(e.detail.get("new"))
        ax.scatter(k + 1, e.node, s=60, color=colours[e.name or "?"] if new else "none",
                   edgecolors=colours[e.name or "?"], linewidths=1.8, zorder=3)
    for n in names:
        ax.scatter([], [], color=colours[n], label=n)
    ax.set_xlabel("trial (in this session)")
    ax.set_ylabel("SOM node")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("Fig. 8: SOM node per trial (filled = new node, hollow = known)", fontsize=9)
    return _save(fig, out)


def fig9_10(s: Session, ep: Episode, out: Path, fidelity: dict[str, Any] | None, note: str) -> str:
    """The person's hand path (image) beside the robot hand's path (front view), with the fidelity."""
    uv, _ = person_path(s, ep)
    arm, xyz, _, label = compared_path(s, ep)
    fig, (a, b) = plt.subplots(1, 2, figsize=(7.6, 3.4))
    if len(uv):
        a.plot(uv[:, 0], uv[:, 1], "-", color="tab:blue")
        a.plot(uv[0, 0], uv[0, 1], "o", color="tab:green", label="start")
    a.set_xlim(0, 160)
    a.set_ylim(120, 0)
    a.set_aspect("equal")
    a.set_title(f"person: {ep.name} (head camera, px)", fontsize=8)
    a.legend(fontsize=7)
    reach_axes(b, arm, xyz)  # fixed axes: the arm's reach in the target plane, not the path's own box
    b.set_title(f"{label} (sim truth, seen from the front, on the arm's reach)", fontsize=8)
    text = (f"disparity {fidelity['disparity']:.3f}, timing error {fidelity['timing_error']:.3f}, "
            f"direction kept: {fidelity['direction_kept']}" if fidelity else note)
    if ep.detail.get("gave_up"):  # what the trial gave up to fit the arm at the person's tempo
        text += f"; gave up: {ep.detail['gave_up']} (size {ep.detail.get('scale')}, lateness {ep.detail.get('lateness')})"
        if ep.detail.get("moved_cm"):  # drawn elsewhere in reach, where the arm keeps the tempo better
            text += f"; moved {ep.detail['moved_cm']} cm"
    fig.suptitle(f"Figs. 9-10: {ep.name} (node {ep.node}) - {text}", fontsize=9)
    return _save(fig, out)


def fig11(trials: list[Any], names: dict[int, str], out: Path) -> str:
    """SSGA-2's best fitness over evaluations, one line per trial of this session."""
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for t in trials:
        h = np.asarray(t.fitness_history, dtype=float).reshape(-1, 2)
        if len(h):
            ax.plot(h[:, 0], h[:, 1], lw=1.2, label=f"trial {t.id}: {names.get(t.id, '?')} (node {t.node})")
    ax.set_yscale("log")
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best fitness f = f_p + eta f_d (eq. 7)")
    ax.grid(alpha=0.3, which="both")
    if trials:
        ax.legend(fontsize=6, loc="upper right")
    ax.set_title("Fig. 11: SSGA-2 best fitness per trial", fontsize=9)
    return _save(fig, out)


#: Fig. 3's panels, in order: the paper's A-D, the memory the frame is compared with, and E.
FIG3_PANELS = ("A: original image", "B: reduced colours", "long-term memory, same colours",
               "C: difference from the memory", "D: filtered (threshold, morphology)", "E: detected person")
#: Fig. 4's panels, in order.
FIG4_PANELS = ("the hand (camera frame)", "glove mask (HSV thresholds; white: searched)", "SSGA-1 templates")


def loop_rows(trials: list[tuple[int, dict, str | None]]) -> list[dict[str, Any]]:
    """Each committed trial as a repetition of its node: node, repetition (1 = the node's first trial in
    this session), gesture, source (imitation, refine), score, the node's stored score after it, evaluations, warm start."""
    seen: dict[Any, int] = {}
    rows = []
    for _, d, name in trials:
        node = d.get("node")
        if d.get("new"):
            seen[node] = 0  # a new gesture on this node: its repetitions start again
        seen[node] = seen.get(node, 0) + 1
        rows.append({"node": node, "repetition": seen[node], "gesture": name, "source": d.get("source") or "imitation",
                     "score": d.get("score"), "best_score": d.get("best_score"), "fitness": d.get("fitness"),
                     "evaluations": d.get("evaluations"), "warm_start": d.get("warm_start")})
    return rows


def fig_loop(trials: list[tuple[int, dict, str | None]], out: Path) -> str:
    """The trial loop: per node, each repetition's score and the node's stored best (left), and SSGA-2's
    evaluations (right); filled = imitation's trial, hollow = a background refinement (eq. 6's warm start)."""
    rows = loop_rows(trials)
    fig, (a, b) = plt.subplots(1, 2, figsize=(8.4, 3.4))
    nodes = sorted({r["node"] for r in rows if r["node"] is not None})
    for i, node in enumerate(nodes):
        colour = plt.cm.tab10(i % 10)
        mine = [r for r in rows if r["node"] == node]
        name = next((r["gesture"] for r in mine if r["gesture"]), "?")
        best = [(r["repetition"], r["best_score"]) for r in mine if r["best_score"] is not None]
        if best:
            a.plot(*zip(*best), "-", color=colour, lw=1.2, label=f"node {node}: {name}")
        for r in mine:
            face = colour if r["source"] != "refine" else "none"
            if r["score"] is not None:
                a.scatter(r["repetition"], r["score"], s=36, color=face, edgecolors=colour, linewidths=1.4, zorder=3)
            if r["evaluations"] is not None:
                b.scatter(r["repetition"], r["evaluations"], s=36, color=face, edgecolors=colour, linewidths=1.4,
                          zorder=3)
    for ax in (a, b):
        ax.set_xlabel("repetition of the node's gesture (in this session)")
        ax.grid(alpha=0.3)
    a.set_ylabel("score (size-free, per configuration)")
    b.set_ylabel("SSGA-2 evaluations")
    if nodes:
        a.legend(fontsize=6, loc="best")
    else:
        a.text(0.5, 0.5, "no trial in this session", ha="center", va="center", transform=a.transAxes)
    fig.suptitle("The trial loop: score per repetition (line: the node's stored best), evaluations used; "
                 "filled = imitation, hollow = refinement", fontsize=9)
    return _save(fig, out)


def fig3_figure(st: Any) -> Any:
    """Human search's stages at one frame (``hubot.report.stages.Stages``), as the paper's Fig. 3, on one figure."""
    import matplotlib.patches as patches

    on = st.levels not in (0, 256)
    fig, axes = plt.subplots(2, 3, figsize=(8.4, 4.9))
    shown = (st.image, st.reduced, st.memory, st.difference, st.foreground, st.image)
    titles = list(FIG3_PANELS)
    titles[1] += f" ({st.levels} per channel)" if on else " (off: colour_levels = 0)"
    titles[3] += f", threshold {st.threshold}"
    for ax, img, title in zip(axes.ravel(), shown, titles):
        grey = {"cmap": "gray", "vmin": 0, "vmax": 1 if img is st.foreground else 255} if img.ndim == 2 else {}
        ax.imshow(img, interpolation="nearest", **grey)
        ax.set_title(title, fontsize=7)
        ax.axis("off")
    ax = axes[1, 2]
    if st.person_mask is not None:
        tint = np.zeros((*st.person_mask.shape, 4))
        tint[st.person_mask > 0] = (0.1, 0.9, 0.1, 0.35)
        ax.imshow(tint, interpolation="nearest")
    if st.bbox is not None:
        x, y, w, h = st.bbox
        ax.add_patch(patches.Rectangle((x - 0.5, y - 0.5), w, h, fill=False, color="lime", lw=1.5))
    fig.suptitle(f"Fig. 3: human search on frame {st.frame} (recorded frames replayed into a fresh pipeline)",
                 fontsize=9)
    return fig


def fig3(st: Any, out: Path) -> str:
    return _save(fig3_figure(st), out)


def fig4_figure(st: Any) -> Any:
    """The glove at one frame: the crop around the hand, its mask, and SSGA-1's population of square templates
    (the best one thick, its ring dashed, the refined centre a cross)."""
    import matplotlib.patches as patches
    from sensing_cpu.ssga1 import RING

    h, w = st.image.shape[:2]
    if st.glove is not None:
        cu, cv, r = st.glove[0], st.glove[1], st.glove[2]
    elif st.region is not None:
        x0, y0, x1, y1 = st.region
        cu, cv, r = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 6
    else:
        cu, cv, r = w / 2, h / 2, w / 8
    half = max(3.0 * RING * r, 16.0)
    x0, x1 = int(max(0, np.floor(cu - half))), int(min(w, np.ceil(cu + half)))
    y0, y1 = int(max(0, np.floor(cv - half))), int(min(h, np.ceil(cv + half)))
    extent = (x0, x1, y1, y0)  # pixel j spans [j, j + 1): templates are drawn in image coordinates
    mask = np.zeros((y1 - y0, x1 - x0, 3))
    mask[st.glove_colour[y0:y1, x0:x1] > 0] = (0.25, 0.35, 0.9)
    mask[st.glove_mask[y0:y1, x0:x1] > 0] = (1.0, 1.0, 1.0)
    fig, axes = plt.subplots(1, 3, figsize=(8.4, 3.2))
    for ax, img, title in zip(axes, (st.image[y0:y1, x0:x1], mask, st.image[y0:y1, x0:x1]), FIG4_PANELS):
        ax.imshow(img, extent=extent, interpolation="nearest")
        ax.set_xlim(x0, x1)
        ax.set_ylim(y1, y0)
        ax.set_title(title, fontsize=7)
        ax.tick_params(labelsize=6)
    ax = axes[2]
    if st.population is not None and len(st.population):
        best = int(np.argmax(st.fitness)) if st.fitness is not None else 0
        for k, (u, v, rr) in enumerate(st.population):
            if k != best:
                ax.add_patch(patches.Rectangle((u - rr, v - rr), 2 * rr, 2 * rr, fill=False, color="yellow",
                                               lw=0.4, alpha=0.4))
        u, v, rr = st.population[best]
        ax.add_patch(patches.Rectangle((u - rr, v - rr), 2 * rr, 2 * rr, fill=False, color="red", lw=2.0))
        ax.add_patch(patches.Rectangle((u - RING * rr, v - RING * rr), 2 * RING * rr, 2 * RING * rr, fill=False,
                                       color="red", lw=1.0, ls="--"))
    if st.glove is not None:
        ax.plot(st.glove[0], st.glove[1], "+", color="cyan", ms=10, mew=1.5)
    n = 0 if st.population is None else len(st.population)
    found = (f"glove at ({st.glove[0]:.1f}, {st.glove[1]:.1f}) px, score {st.glove[3]:.2f}" if st.glove
             else "glove not found")
    fig.suptitle(f"Fig. 4: the glove on frame {st.frame}: {n} templates of SSGA-1 (yellow), the best (red; "
                 f"dashed: its ring), {found}", fontsize=8)
    return fig


def fig4(st: Any, out: Path) -> str:
    return _save(fig4_figure(st), out)


BEHAVIOURS = ("idle", "search", "interaction", "imitation")


def timeline(s: Session, out: Path) -> str:
    """What ran when: the behaviour over the session, with each gesture the robot cut (named by the sim)."""
    fig, ax = plt.subplots(figsize=(7.6, 2.8))
    changes = [((t - s.t0_ns) / 1e9, d.get("behaviour")) for t, k, d in s.events if k == "behaviour_changed"]
    if s.behaviours and (not changes or (s.behaviours[0][0] - s.t0_ns) / 1e9 < changes[0][0]):
        changes.insert(0, ((s.behaviours[0][0] - s.t0_ns) / 1e9, s.behaviours[0][2]))  # what ran before the first change
    levels = {b: i for i, b in enumerate(BEHAVIOURS)}
    if changes:
        xs = [c[0] for c in changes] + [s.duration_s]
        ys = [levels.get(c[1], len(BEHAVIOURS)) for c in changes]
        ax.step(xs, ys + ys[-1:], where="post", color="tab:purple")
    names = sorted({e.name or "?" for e in s.episodes})
    colours = {n: plt.cm.tab10(i % 10) for i, n in enumerate(names)}
    marks = {"trial": ("imitation", "o"), "recognised": ("interaction", "s"), "unknown_gesture": ("interaction", "x")}
    for e in s.episodes:
        row, marker = marks.get(e.result or "", ("interaction", "."))
        ax.scatter((e.t_ns - s.t0_ns) / 1e9, levels[row] + 0.18, marker=marker, s=28, color=colours[e.name or "?"],
                   zorder=3)
    for n in names:
        ax.scatter([], [], color=colours[n], marker="o", label=n)
    if names:
        ax.legend(fontsize=6, loc="lower right", ncol=min(4, len(names)))
    ax.set_yticks(range(len(BEHAVIOURS)), BEHAVIOURS)
    ax.set_ylim(-0.5, len(BEHAVIOURS) - 0.4)
    ax.set_xlim(0, max(s.duration_s, 1.0))
    ax.set_xlabel("time in the session (s)")
    ax.set_title("The story: behaviour over time; each gesture (sim's name): o learned, square recognised, "
                 "x not known", fontsize=9)
    return _save(fig, out)
