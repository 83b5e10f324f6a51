"""A replay as a video: the map, the particle cloud, the estimate and the scan seen from it.

:class:`ReplayRecorder` is an ``on_scan`` callback of :func:`localizer.replay.replay_log` that keeps
a small sample of each scan's cloud; :meth:`ReplayRecorder.save` renders an evenly spaced subset
of the scans as frames, to MP4 through the ffmpeg binary that the ``imageio-ffmpeg`` package
ships (a system ffmpeg is not needed), or to an animated GIF when asked for a ``.gif``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from localizer.core.grid_map import Map
from localizer.plots import draw_map, plt
from localizer.replay import ReplayStep
from localizer.core.se2 import scan_endpoints

import matplotlib  # noqa: E402
from matplotlib.animation import FFMpegWriter, PillowWriter  # noqa: E402  (after plots set Agg)

from localizer.errors import LocalizerError  # noqa: E402
from localizer.outputs import atomic_path  # noqa: E402


def ffmpeg_path() -> str:
    """The ffmpeg binary of ``imageio-ffmpeg`` (a dependency), for matplotlib's video writer.

    Raises
    ------
    LocalizerError
        When the package is missing (a broken install), with how to install it.
    """
    try:
        import imageio_ffmpeg
    except ImportError:
        raise LocalizerError("--animate needs the imageio-ffmpeg package: pip install imageio-ffmpeg") from None
    return str(imageio_ffmpeg.get_ffmpeg_exe())


@dataclass(frozen=True)
class Frame:
    """One recorded scan: estimate (3,), sampled particles (M, 2) float32, scan endpoints (P, 2)."""

    t: float
    pose: np.ndarray
    particles: np.ndarray
    scan_points: np.ndarray


class ReplayRecorder:
    """Records what a video needs after each scan (call it as ``on_scan``).

    Each scan's beams are drawn from its own laser geometry (mount pose, range_max: saturated
    beams are not drawn).

    Parameters
    ----------
    particles : int
        Particles kept per frame (a random sample).
    seed : int
        Seed of that sample.
    """

    def __init__(self, particles: int = 500, seed: int = 0) -> None:
        self.sample_size = particles
        self.rng = np.random.default_rng(seed)
        self.frames: list[Frame] = []

    def __call__(self, step: ReplayStep) -> None:
        cloud = step.filter.particles
        sample = cloud[self.rng.integers(len(cloud), size=min(self.sample_size, len(cloud))), :2]
        scan = step.scan
        points = scan_endpoints(step.pose, scan.ranges, scan.angles, scan.laser_pose, scan.range_max)
        self.frames.append(Frame(scan.stamp, step.pose.copy(), sample.astype(np.float32), points.astype(np.float32)))

    def save(self, path: str | Path, map: Map, *, max_frames: int = 100, fps: int = 12, dpi: int = 80,
             progress: bool = False) -> Path:
        """Render the recording (written atomically: complete or not at all); returns ``path``.

        Parameters
        ----------
        path : path
            The file: ``.gif`` for an animated GIF, anything else becomes ``.mp4`` (H.264).
        map : Map
        max_frames : int
            At most this many frames, evenly spaced over the scans (keeps rendering quick).
        fps : int
            Frames per second of the video.
        dpi : int
            Resolution of the 8 x 8 inch frames.
        """
        if not self.frames:
            raise ValueError("nothing recorded")
        path = Path(path)
        writer: FFMpegWriter | PillowWriter
        if path.suffix.lower() == ".gif":
            writer = PillowWriter(fps=fps)
        else:
            path = path.with_suffix(".mp4")
            matplotlib.rcParams["animation.ffmpeg_path"] = ffmpeg_path()
            writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
        chosen = np.unique(np.linspace(0, len(self.frames) - 1, min(max_frames, len(self.frames))).round().astype(int))
        trajectory = np.array([frame.pose for frame in self.frames])
        fig, ax = plt.subplots(figsize=(8, 8), dpi=dpi)
        try:
            draw_map(ax, map)
            cloud = ax.scatter([], [], s=2, c="tab:blue", alpha=0.5, lw=0, zorder=2, label="particles")
            (track,) = ax.plot([], [], "-", color="tab:green", lw=1.2, zorder=3, label="estimate")
            scan = ax.scatter([], [], s=4, c="tab:orange", lw=0, zorder=4, label="scan")
            (heading,) = ax.plot([], [], "-", color="tab:red", lw=2.5, zorder=5)
            ax.legend(loc="upper right", markerscale=4)
            title = ax.set_title("")
            fig.tight_layout()
            from tqdm import tqdm

            frames = tqdm(chosen, desc=f"writing {path.name}", unit="frame", disable=not progress, leave=False)
            with atomic_path(path) as temporary, writer.saving(fig, str(temporary), dpi):
                for index in frames:
                    frame = self.frames[index]
                    x, y, theta = frame.pose
                    cloud.set_offsets(frame.particles)
                    scan.set_offsets(frame.scan_points if len(frame.scan_points) else np.empty((0, 2)))
                    track.set_data(trajectory[: index + 1, 0], trajectory[: index + 1, 1])
                    heading.set_data([x, x + 1.0 * np.cos(theta)], [y, y + 1.0 * np.sin(theta)])
                    title.set_text(f"scan {index + 1}/{len(self.frames)}   t = {frame.t:.1f} s")
                    writer.grab_frame()
        finally:
            plt.close(fig)
        return path
