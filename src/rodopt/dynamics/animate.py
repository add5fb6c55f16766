"""Pictures of a motion: animated GIF (MP4 with ffmpeg) and energy against time.

Only reads :class:`~rodopt.dynamics.Trajectory` objects; matplotlib is imported
when a picture is drawn.
"""

import shutil

import numpy as np

from ..errors import InputError

__all__ = ["write_animation", "energy_figure", "has_ffmpeg"]


def has_ffmpeg():
    """True when an ``ffmpeg`` executable is on the PATH (MP4 output)."""
    return shutil.which("ffmpeg") is not None


def _bounds(trajectories, extra):
    pts = [tr.nodes().reshape(-1, 2) for tr in trajectories] + [np.asarray(e) for e in extra]
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.06 * max(float(np.max(hi - lo)), 1e-12)
    return lo - pad, hi + pad


def write_animation(trajectories, path, *, fps=25, titles=None, sketch=None, rest=None,
                    dpi=80, size=3.2):
    """Draw one or more motions side by side into an animated GIF or MP4.

    Parameters
    ----------
    trajectories : Trajectory or sequence of Trajectory
        Drawn side by side, each on its own axes, at the same times.
    path : path-like
        ``.gif`` (Pillow) or ``.mp4`` (ffmpeg).
    fps : int
        Frames per second of the picture (frames are the trajectory's nearest
        to ``k / fps``).
    titles : sequence of str, optional
    sketch, rest : ArcSpline or sequence of ArcSpline, optional
        Drawn under the rod (the sketch grey, the rest shape dashed), one per
        trajectory or one for all.

    Returns
    -------
    int
        Frames written.
    """
    from matplotlib import animation

    from ..plot import _COLORS, _figure

    if not isinstance(trajectories, (list, tuple)):
        trajectories = [trajectories]
    path = str(path)
    if not (path.endswith(".gif") or path.endswith(".mp4")):
        raise InputError(f"path: expected a .gif or .mp4 file, got {path!r}")
    if path.endswith(".mp4") and not has_ffmpeg():
        raise InputError("path: writing .mp4 needs ffmpeg on the PATH")
    count = len(trajectories)

    def each(value):
        if value is None or isinstance(value, (list, tuple)):
            return list(value) if value is not None else [None] * count
        return [value] * count

    sketches, rests = each(sketch), each(rest)
    titles = list(titles) if titles is not None else [None] * count
    extra = [s.nodes() for s in sketches + rests if s is not None]
    lo, hi = _bounds(trajectories, extra)
    frames = trajectories[0].frames(fps)
    times = trajectories[0].t[frames]
    fig = _figure((size * count, size))
    axes = fig.subplots(1, count, squeeze=False)
    lines, labels = [], []
    for ax, tr, sk, rs, title in zip(axes[0], trajectories, sketches, rests, titles):
        if sk is not None:
            xy = sk.sample(200)
            ax.plot(xy[:, 0], xy[:, 1], color=_COLORS["sketch"], lw=4, alpha=0.35)
        if rs is not None:
            xy = rs.sample(200)
            ax.plot(xy[:, 0], xy[:, 1], "--", color=_COLORS["rest"], lw=1)
        ax.plot(*tr.origin[0], "s", color="k", ms=6)
        (line,) = ax.plot([], [], color=_COLORS["eq"], lw=2.2)
        lines.append(line)
        labels.append(ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", fontsize=8))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        if title:
            ax.set_title(title, fontsize=9)
    nodes = [tr.nodes() for tr in trajectories]

    def draw(i):
        for line, label, tr, nd in zip(lines, labels, trajectories, nodes):
            k = int(np.searchsorted(tr.t, times[i] - 1e-12))
            k = min(k, tr.t.size - 1)
            line.set_data(nd[k, :, 0], nd[k, :, 1])
            label.set_text(f"t = {tr.t[k]:.2f} s")
        return lines + labels

    anim = animation.FuncAnimation(fig, draw, frames=len(times), blit=False)
    writer = (animation.PillowWriter(fps=fps) if path.endswith(".gif")
              else animation.FFMpegWriter(fps=fps))
    anim.save(path, writer=writer, dpi=dpi)
    return len(times)


def energy_figure(trajectory):
    """Kinetic, potential and total energy against time (a matplotlib Figure)."""
    from ..plot import _figure

    fig = _figure((6.4, 3.6))
    ax = fig.subplots()
    t = trajectory.t
    ref = float(trajectory.potential[-1])
    ax.plot(t, trajectory.kinetic, label="kinetic")
    ax.plot(t, trajectory.potential - ref, label="E_p - E_p(end)")
    ax.plot(t, trajectory.energy() - ref, "k", lw=1.2, label="total - E_p(end)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("energy (J)")
    stats = trajectory.stats
    ax.set_title(f"{stats.get('integrator', '')}, dt = {stats.get('dt', float('nan')):.3g} s, "
                 f"damping rate {stats.get('damping_rate', 0.0):.3g} 1/s", fontsize=9)
    ax.legend(fontsize=8)
    return fig
