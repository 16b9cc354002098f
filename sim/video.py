"""MP4 of a co-simulation run: the head camera's view beside a top-down map.

Drawn with OpenCV (no extra dependency): the map is centred on the head and oriented as
``dwmod render``'s, the robot's forward axis at rest +x to the right and +y (its left) up,
so azimuths turn counter-clockwise on screen; objects sit on a circle at their true
azimuth, coloured when present; the head's direction and field of view are drawn as a
wedge, DWmod's order as a line, the focused object ringed. Each object has its body's
colour, as on that map (a person's clothing, a fire's flames).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from sim.scenario import Scenario
from sim.scene import resolve_scene

_MAP_PX = 360
_CAMERA_SCALE = 3
_FPS = 25.0


def _point(centre: int, radius: float, azimuth: float) -> tuple[int, int]:
    # +x to the right, +y up (screen rows grow downward): screen x = x, screen y = -y.
    return (int(round(centre + radius * math.cos(azimuth))),
            int(round(centre - radius * math.sin(azimuth))))


def _body_colours(scenario: Scenario) -> list[tuple[int, int, int]]:
    """Each object's body colour (:func:`sim.scene.resolve_scene`), OpenCV's BGR."""
    _, bodies = resolve_scene(scenario)
    return [tuple(round(255 * c) for c in body.appearance.rgb[::-1]) for body in bodies]


def _text(image, text: str, centre: tuple[int, int], scale: float, colour) -> None:
    """``text`` centred on ``centre``."""
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    cv2.putText(image, text, (centre[0] - w // 2, centre[1] + h // 2),
                cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


def _map(scenario: Scenario, run, n: int, colours: list) -> np.ndarray:
    """The map of frame ``n``: each object's id beside its marker, outward, and its
    current labels in the legend at the top left (labels beside the markers overlap when
    objects stand close together)."""
    image = np.full((_MAP_PX, _MAP_PX, 3), 245, dtype=np.uint8)
    c = _MAP_PX // 2
    ring = 0.33 * _MAP_PX
    cv2.circle(image, (c, c), int(ring), (210, 210, 210), 1, cv2.LINE_AA)
    yaw, half = run.yaw[n], 0.5 * scenario.field_of_view
    wedge = np.array([(c, c), _point(c, ring * 1.15, yaw + half), _point(c, ring * 1.15, yaw - half)])
    cv2.fillConvexPoly(image, wedge, (200, 235, 250), cv2.LINE_AA)
    for k, obj in enumerate(scenario.objects):
        azimuth = run.true_azimuth[n, k]
        present = bool(np.isfinite(azimuth))
        labels = ", ".join(m.labels[int(t[min(n, t.size - 1)])] for m, t in
                           zip(scenario.modalities, obj.labels) if t[min(n, t.size - 1)])
        row = (14, 16 + 16 * k)
        cv2.circle(image, row, 5, colours[k] if present else (200, 200, 200), -1, cv2.LINE_AA)
        cv2.putText(image, f"o{obj.id} {labels if present else '(absent)'}", (24, row[1] + 4),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.38, (40, 40, 40) if present else (150, 150, 150),
                    1, cv2.LINE_AA)
        if not present:
            continue
        p = _point(c, ring, azimuth)
        cv2.circle(image, p, 9, colours[k], -1, cv2.LINE_AA)
        if run.focus_object[n] == obj.id:
            cv2.circle(image, p, 14, (0, 0, 0), 2, cv2.LINE_AA)
        _text(image, f"o{obj.id}", _point(c, ring + 24, azimuth), 0.4, (40, 40, 40))
    cv2.line(image, (c, c), _point(c, ring * 0.9, run.motor[n]), (90, 90, 90), 1, cv2.LINE_AA)
    cv2.arrowedLine(image, (c, c), _point(c, ring * 0.6, yaw), (20, 20, 20), 2, cv2.LINE_AA,
                    tipLength=0.2)
    cv2.circle(image, (c, c), 6, (30, 30, 30), -1, cv2.LINE_AA)
    cv2.putText(image, f"t = {n * scenario.frame_s:5.2f} s   yaw {math.degrees(yaw):6.1f} deg",
                (8, _MAP_PX - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (30, 30, 30), 1, cv2.LINE_AA)
    return image


def write_video(path, scenario: Scenario, run) -> None:
    """Write ``run`` (a :class:`sim.cosim_run.RunResult` with images) as an MP4 file.

    Parameters
    ----------
    path : path-like
        Destination (``.mp4``; MPEG-4 part 2, OpenCV's built-in encoder).
    """
    frames = [n for n, _ in run.images]
    images = [rgb for _, rgb in run.images]
    step = max(1, int(round(1.0 / (_FPS * scenario.frame_s))))
    fps = 1.0 / (step * scenario.frame_s)   # real time: 25 frames a second at 20 ms frames
    h, w = images[0].shape[:2]
    cam_h, cam_w = h * _CAMERA_SCALE, w * _CAMERA_SCALE
    height = max(_MAP_PX, cam_h)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps,
                             (cam_w + _MAP_PX, height))
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot write an MP4 file at {path}")
    colours = _body_colours(scenario)
    try:
        latest = 0
        for n in range(0, run.yaw.size, step):
            while latest + 1 < len(frames) and frames[latest + 1] <= n:
                latest += 1
            canvas = np.full((height, cam_w + _MAP_PX, 3), 255, dtype=np.uint8)
            camera = cv2.resize(images[latest], (cam_w, cam_h), interpolation=cv2.INTER_NEAREST)
            canvas[:cam_h, :cam_w] = camera[:, :, ::-1]  # RGB -> BGR
            canvas[:_MAP_PX, cam_w:] = _map(scenario, run, n, colours)
            writer.write(canvas)
    finally:
        writer.release()
