"""Headless video: frames from a fixed camera (PyBullet's TinyRenderer) into an MP4."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb


@dataclass(frozen=True)
class Camera:
    """A fixed camera looking at ``target`` from ``distance`` (m), yaw/pitch in degrees."""

    target: tuple[float, float, float] = (0.0, 0.0, 1.05)
    distance: float = 2.6
    yaw_deg: float = 50.0
    pitch_deg: float = -12.0
    width: int = 640
    height: int = 480
    fov_deg: float = 50.0


def render_frame(world, camera: Camera) -> np.ndarray:
    """An RGB image (H, W, 3) uint8 of ``world`` seen by ``camera``."""
    view = pb.computeViewMatrixFromYawPitchRoll(
        camera.target, camera.distance, camera.yaw_deg, camera.pitch_deg, 0.0, 2
    )
    proj = pb.computeProjectionMatrixFOV(camera.fov_deg, camera.width / camera.height, 0.05, 20.0)
    _, _, rgba, _, _ = pb.getCameraImage(
        camera.width,
        camera.height,
        view,
        proj,
        renderer=pb.ER_TINY_RENDERER,
        lightDirection=(1.0, 1.0, 2.0),
        shadow=0,
        physicsClientId=world.client,
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(camera.height, camera.width, 4)[:, :, :3]


class VideoWriter:
    """Appends frames to an MP4 (H.264 through imageio-ffmpeg); writes to a temp name
    and moves it into place on close, so that a crash never leaves a broken file behind
    under the final name."""

    def __init__(self, path: str | Path, fps: float) -> None:
        import imageio.v2 as imageio

        self.path = Path(path)
        self._tmp = self.path.with_name(f".{self.path.stem}.partial{self.path.suffix}")
        self._writer = imageio.get_writer(
            str(self._tmp), fps=fps, codec="libx264", quality=7, macro_block_size=8
        )
        self.frames = 0

    def append(self, frame: np.ndarray) -> None:
        self._writer.append_data(frame)
        self.frames += 1

    def close(self) -> Path | None:
        """Finish the file; returns its path, or None if no frame was written."""
        self._writer.close()
        if self.frames == 0:
            self._tmp.unlink(missing_ok=True)
            return None
        self._tmp.replace(self.path)
        return self.path
