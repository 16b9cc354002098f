"""The visual-label expert: persons and fires in the head camera's RGB image, with errors.

Each frame, :class:`VisualLabelExpert` takes the head camera's colour image (only that:
the renderer's segmentation mask is ground truth for evaluation, never an input), the
camera's pose and the world azimuths of the audio tracks, and

1. splits the image into colour classes in HSV (OpenCV's ``cv2.cvtColor``, a hue lookup
   table and ``cv2.inRange``): saturated colour, by hue — one *warm* class (red, orange,
   yellow: flames and warm clothing alike) and the cooler hues in bins of
   ``hue_bin_deg`` —, skin, and dark (trousers, embers); the walls, floor and ceiling of
   a room are unsaturated or too dull to fall in any of them;
2. finds the connected regions of each class (outer contours, ``cv2.findContours``, after
   closing one-pixel seams between a torso and its arms; flame tongues that the image's
   bottom edge cuts apart are joined again) and keeps the saturated ones of at least
   ``min_area_fraction`` of the image as candidate objects;
3. classifies each candidate by more than its colour:

   - **person**: a skin-coloured region (the head) sitting on top of it, centred over it
     and narrower than it; or, when its top is cut off by the image border (a person
     close by: the head is above the view), a compact, single-hue region (fill ratio of
     its bounding box ≥ ``person_min_fill``, not flame-like) with dark trousers below it
     or running off the bottom of the image;
   - **fire**: a warm region with no head on it that is *flame-like*: its hue spreads
     over several tongues of different colour (standard deviation of the hue ≥
     ``fire_min_hue_spread_deg``) or it narrows to points at the top (the mean width of its
     top quarter over its greatest width, the *taper*, ≤ ``fire_max_taper``). A person in
     orange clothing has the fire's colour but one hue, a rectangular outline and a head;
   - **unknown** otherwise, and also when its apparent size does not fit the class at the
     distance the ground contact gives (below);

4. takes the bearing of each detection from its pixel column (the head's for a person, the
   region's centroid otherwise) and the camera intrinsics, as a ray in the camera link's
   frame ``(1, (c_x − u)/f, (c_y − v)/f)`` turned into the world with the camera's
   orientation; the distance from where the object meets the floor (its lowest row, when
   above the image's bottom edge: the ray through it hits the floor plane), else from its
   apparent size and the size of the class (head diameter, body width); and the world
   azimuth of the object as seen from ``origin`` (the head centre: the audio tracks'
   origin), which corrects the parallax of the camera sitting ahead of it;
5. associates detections with audio tracks by azimuth: a one-to-one assignment
   (Hungarian, on the wrapped azimuth difference) within ``gate``. A track with no
   detection — its source out of view, hidden behind another object, or not seen — gets
   the empty label ∅;
6. injects the classification errors of Eq. (11) at ε(v) (:mod:`robot.label_errors`),
   from the ``np.random.Generator`` passed in.

Class names map to the scenario modality's label tuple (``labels[0] == "none"``); a class
that is not in it (``unknown``, or ``fire`` in a scenario without fires) gives ∅.

Frames follow REP-103 (x forward, y left, z up); azimuths are radians, counter-clockwise
from +x. Images are ``(H, W, 3)`` uint8 RGB, row 0 at the top, column 0 at the robot's left.
This module imports nothing from :mod:`sim`.

References
----------
.. [1] B. Cohen-Lhyver, S. Argentieri, B. Gas, "Modulating the Auditory Turn-to Reflex on
   the Basis of Multimodal Feedback Loops: the Dynamic Weighting Model," IEEE ROBIO 2015,
   §III-B.1 (audiovisual experts), §IV-A and Eq. (11) (their error rates).
.. [2] R. Hartley and A. Zisserman, *Multiple View Geometry in Computer Vision*, 2nd ed.,
   Cambridge University Press, 2004, §6.1 (pinhole camera, back-projection of a pixel).
.. [3] T. Çelik and H. Demirel, "Fire detection in video sequences using a generic color
   model," *Fire Safety Journal* 44(2), 147-158, 2009 (flame colour as a first cue, to be
   confirmed by others).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from robot.binaural_model import wrap_angle_float
from robot.camera import CameraIntrinsics
from robot.checks import all_finite, is_number
from robot.label_errors import LabelFrame, check_error_rate, check_label_set, corrupt

#: Class names the detector gives.
PERSON, FIRE, UNKNOWN = "person", "fire", "unknown"
CLASSES = (PERSON, FIRE, UNKNOWN)

#: Colour-class codes in the class image.
_BACKGROUND, _WARM = 0, 1


def _is_number(value) -> bool:
    """A finite real number, not a bool."""
    return is_number(value) and math.isfinite(value)


def _check(name: str, value, low: float, high: float) -> None:
    if not _is_number(value) or not low <= value <= high:
        raise ValueError(f"VisionConfig.{name} must be a number in [{low:g}, {high:g}], got {value!r}")


def _check_pair(name: str, value, low: float, high: float, ordered: bool = True) -> None:
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ValueError(f"VisionConfig.{name} must be a pair (low, high), got {value!r}")
    for v in value:
        _check(name, v, low, high)
    if ordered and not value[0] < value[1]:
        raise ValueError(f"VisionConfig.{name} must have low < high, got {value!r}")


@dataclass(frozen=True)
class VisionConfig:
    """Configuration of the visual-label expert.

    Colours are HSV with hue in degrees ``[0, 360)`` and saturation and value in ``[0,
    1]``. The defaults are tuned on the co-simulation's bodies (:mod:`sim.world`: flat-shaded
    clothing, skin and trousers, self-lit flame tongues) in its room; sizes are those of its
    default bodies (a 1.75 m person, a fire of radius 0.3 m).

    Attributes
    ----------
    labels : tuple[str, ...]
        The visual modality's label set, ``labels[0] == "none"`` (the scenario's
        ``Modality.labels``, e.g. ``("none", "person", "fire")``).
    error_rate : float or tuple[float, ...]
        ε(v) in [0, 1] (Eq. 11): one number, or one per true label (``len(labels)``).
    corrupt_empty : bool
        Whether ∅ (no detection for the track) may be corrupted too; default False, as
        :class:`sim.gepe.LabelGenerator`.
    gate : float
        Largest azimuth difference between a detection and the track it is given to, rad,
        in (0, π].
    min_saturation, min_value : float
        A pixel is of a saturated colour class when ``S >= min_saturation`` and
        ``V >= min_value``.
    warm_hue_deg : tuple[float, float]
        Hue interval of the warm class, degrees, wrapping through 0: ``(340, 62)`` is
        hue ≥ 340° or ≤ 62°.
    hue_bin_deg : float
        Width of the hue bins of the other saturated colours, degrees.
    skin_hue_deg, skin_saturation : tuple[float, float]
        Hue (degrees) and saturation intervals of skin.
    skin_min_value : float
        Smallest value of skin.
    dark_max_value : float
        Pixels with ``V <= dark_max_value`` are dark (trousers, embers).
    min_area_fraction : float
        Smallest candidate region, as a fraction of the image's pixels.
    fire_min_hue_spread_deg : float
        A warm region whose hue has at least this standard deviation, degrees, is
        flame-like.
    fire_max_taper : float
        A warm region whose taper (mean width of its top quarter over its greatest
        width) is at most this is flame-like.
    person_min_fill : float
        Smallest fill ratio (area over bounding box) of a person's clothing when the head
        is out of view.
    part_gap_fraction : float
        Largest vertical gap between a person's head and clothing, or between an object and
        the dark region under it, as a fraction of the object's height in pixels (at least
        2 pixels).
    merge_gap_fraction : float
        Warm regions that run off the bottom of the image side by side, closer than this
        fraction of the taller one's height, are one (flame tongues cut apart by the
        image's bottom edge).
    person_head_diameter_m, person_width_m, fire_width_m, fire_height_m : float
        Sizes of the classes, m (head; clothing with arms; width and height of the
        flames), for distances from apparent size.
    person_half_depth_m, fire_half_depth_m : float
        From the front of the body (what the ground contact and the widths measure) to its
        axis, m.
    person_width_range_m, fire_width_range_m : tuple[float, float]
        Plausible widths, m; a detection whose width at the ground-contact distance is
        outside is unknown.
    floor_height_m : float
        Height of the floor in the world frame, m.
    default_distance_m : float
        Distance assumed when neither the ground contact nor the size gives one, m.
    """

    labels: tuple[str, ...] = ("none", PERSON, FIRE)
    error_rate: float | tuple[float, ...] = 0.0
    corrupt_empty: bool = False
    gate: float = math.radians(10.0)
    min_saturation: float = 0.45
    min_value: float = 0.35
    warm_hue_deg: tuple[float, float] = (340.0, 62.0)
    hue_bin_deg: float = 30.0
    skin_hue_deg: tuple[float, float] = (10.0, 45.0)
    skin_saturation: tuple[float, float] = (0.31, 0.44)
    skin_min_value: float = 0.58
    dark_max_value: float = 0.3
    min_area_fraction: float = 0.0015
    fire_min_hue_spread_deg: float = 4.0
    fire_max_taper: float = 0.5
    person_min_fill: float = 0.55
    part_gap_fraction: float = 0.12
    merge_gap_fraction: float = 0.6
    person_head_diameter_m: float = 0.2275
    person_width_m: float = 0.57
    fire_width_m: float = 0.58
    fire_height_m: float = 0.8
    person_half_depth_m: float = 0.1
    fire_half_depth_m: float = 0.25
    person_width_range_m: tuple[float, float] = (0.25, 1.2)
    fire_width_range_m: tuple[float, float] = (0.15, 2.0)
    floor_height_m: float = 0.0
    default_distance_m: float = 2.0

    def __post_init__(self):
        object.__setattr__(self, "labels", check_label_set(self.labels, "VisionConfig.labels"))
        rate = check_error_rate(self.error_rate, "VisionConfig.error_rate", len(self.labels))
        object.__setattr__(self, "error_rate",
                           float(rate) if rate.ndim == 0 else tuple(rate.tolist()))
        if not isinstance(self.corrupt_empty, (bool, np.bool_)):
            raise ValueError(f"VisionConfig.corrupt_empty must be a bool, got {self.corrupt_empty!r}")
        if not _is_number(self.gate) or not 0.0 < self.gate <= math.pi:
            raise ValueError(f"VisionConfig.gate must be in (0, π] radians, got {self.gate!r}")
        for name in ("min_saturation", "min_value", "skin_min_value", "dark_max_value",
                     "fire_max_taper", "person_min_fill", "part_gap_fraction"):
            _check(name, getattr(self, name), 0.0, 1.0)
        _check("min_area_fraction", self.min_area_fraction, 1e-6, 0.5)
        _check("hue_bin_deg", self.hue_bin_deg, 1.0, 360.0)
        _check("fire_min_hue_spread_deg", self.fire_min_hue_spread_deg, 0.0, 180.0)
        _check_pair("warm_hue_deg", self.warm_hue_deg, 0.0, 360.0, ordered=False)
        _check_pair("skin_hue_deg", self.skin_hue_deg, 0.0, 360.0)
        _check_pair("skin_saturation", self.skin_saturation, 0.0, 1.0)
        _check("merge_gap_fraction", self.merge_gap_fraction, 0.0, 10.0)
        for name in ("person_head_diameter_m", "person_width_m", "fire_width_m",
                     "fire_height_m", "default_distance_m"):
            _check(name, getattr(self, name), 1e-3, 100.0)
        for name in ("person_half_depth_m", "fire_half_depth_m"):
            _check(name, getattr(self, name), 0.0, 10.0)
        _check_pair("person_width_range_m", self.person_width_range_m, 0.0, 100.0)
        _check_pair("fire_width_range_m", self.fire_width_range_m, 0.0, 100.0)
        _check("floor_height_m", self.floor_height_m, -100.0, 100.0)
        if self.dark_max_value >= self.min_value:
            raise ValueError(f"VisionConfig.dark_max_value ({self.dark_max_value}) must be below "
                             f"min_value ({self.min_value}): a pixel cannot be dark and coloured")


@dataclass(frozen=True)
class Detection:
    """One object found in the image.

    Attributes
    ----------
    label : str
        ``"person"``, ``"fire"`` or ``"unknown"``.
    label_index : int
        Index of ``label`` in the modality's label tuple; 0 (∅) when not in it.
    azimuth_world : float
        World azimuth of the object seen from the ``origin`` given to
        :meth:`VisualLabelExpert.detect`, rad, in ``[-π, π)``.
    azimuth_camera : float
        Bearing of the detection's column in the camera frame, rad (+ left of the optical
        axis): ``atan((c_x − u) / f)``, the principal point ``c_x`` the renderer's,
        ``W/2 + 1/2``.
    distance : float
        Estimated horizontal distance from ``origin``, m.
    distance_cue : str
        Where ``distance`` came from: ``"ground"`` (the ray through its lowest row hits the
        floor), ``"size"`` (apparent size and the class's size) or ``"default"``.
    column : float
        Pixel column the bearing is taken from (continuous: the left edge of the image is
        0, its right edge ``W``).
    bbox : tuple[int, int, int, int]
        ``(x, y, w, h)`` of the candidate region (the clothing of a person), pixels.
    area_px : int
        Pixels of the candidate region.
    has_head : bool
        A skin region sits on top of it.
    hue_spread_deg : float
        Standard deviation of the region's hue, degrees.
    taper : float
        Mean width of its top quarter over its greatest width.
    fill : float
        Area over bounding-box area.
    """

    label: str
    label_index: int
    azimuth_world: float
    azimuth_camera: float
    distance: float
    distance_cue: str
    column: float
    bbox: tuple[int, int, int, int]
    area_px: int
    has_head: bool
    hue_spread_deg: float
    taper: float
    fill: float


@dataclass(frozen=True)
class VisualLabelFrame(LabelFrame):
    """The visual expert's output for one frame.

    Attributes
    ----------
    labels, clean_labels, sensed : np.ndarray
        As :class:`robot.label_errors.LabelFrame`, one per track, ``(n_tracks,)``.
    detections : tuple[Detection, ...]
        Everything found in the image.
    assignment : np.ndarray
        Index into ``detections`` of the detection given to each track, -1 for none,
        ``(n_tracks,)``, int64.
    """

    detections: tuple[Detection, ...] = ()
    assignment: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def wrap_angle(angle):
    """Wrap radians to ``[-π, π)``."""
    return (np.asarray(angle, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi


def check_image(rgb, intrinsics: CameraIntrinsics | None = None, name: str = "rgb") -> np.ndarray:
    """Validate a camera image: ``(H, W, 3)`` uint8, non-empty, of the camera's size.

    Returns
    -------
    np.ndarray
        The image, C-contiguous.

    Raises
    ------
    ValueError
        Naming ``name``, the expected shape and dtype, and what was given.
    """
    if not isinstance(rgb, np.ndarray):
        raise ValueError(f"{name} must be a numpy array of shape (H, W, 3), uint8, got "
                         f"{type(rgb).__name__}")
    if rgb.size == 0:
        raise ValueError(f"{name} is empty (shape {rgb.shape}); expected an (H, W, 3) uint8 image")
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"{name} must have shape (H, W, 3) (RGB), got {rgb.shape}")
    if rgb.dtype != np.uint8:
        raise ValueError(f"{name} must be uint8 (0-255 per channel), got {rgb.dtype}")
    if intrinsics is not None and rgb.shape[:2] != (intrinsics.height, intrinsics.width):
        raise ValueError(f"{name} has shape {rgb.shape}, but the camera is "
                         f"{intrinsics.width} x {intrinsics.height}: expected "
                         f"({intrinsics.height}, {intrinsics.width}, 3)")
    return np.ascontiguousarray(rgb)


def _check_pose(position, rotation) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(position, dtype=float)
    r = np.asarray(rotation, dtype=float)
    if p.shape != (3,) or not all_finite(p):
        raise ValueError(f"camera_position must be 3 finite numbers (m), got {position!r}")
    if r.shape != (3, 3) or not all_finite(r):
        raise ValueError(f"camera_rotation must be a finite (3, 3) rotation matrix, got shape {r.shape}")
    return p, r


class VisualLabelExpert:
    """Labels of the objects in the head camera's image, for each audio track.

    Parameters
    ----------
    config : VisionConfig
    intrinsics : CameraIntrinsics
        The head camera's (image size, field of view).

    Notes
    -----
    Per frame, in the closed loop (see :meth:`label`)::

        image = world.camera_image()                    # or world.render()
        position, rotation = world.head.camera_pose_world()
        origin, _ = world.head.head_pose_world()
        frame = expert.label(image.rgb, position, rotation, track_azimuths, rng, origin=origin)
        visual_labels = frame.labels                    # (n_tracks,), 0 = ∅

    References
    ----------
    Cohen-Lhyver et al. (2015), §III-B.1 and Eq. (11).
    """

    def __init__(self, config: VisionConfig, intrinsics: CameraIntrinsics):
        if not isinstance(config, VisionConfig):
            raise ValueError(f"config must be a VisionConfig, got {type(config).__name__}")
        if not isinstance(intrinsics, CameraIntrinsics):
            raise ValueError(f"intrinsics must be a CameraIntrinsics, got {type(intrinsics).__name__}")
        self.config = config
        self.intrinsics = intrinsics
        self.labels = config.labels
        self._error_rate = np.asarray(config.error_rate, dtype=float)
        self._class_index = {name: (self.labels.index(name) if name in self.labels else 0)
                             for name in CLASSES}
        c = config
        # OpenCV HSV, uint8: H in [0, 180) (degrees / 2), S and V in [0, 255]
        hue = np.arange(256) * 2.0
        low, high = c.warm_hue_deg
        warm = (hue >= low) | (hue <= high) if low > high else (hue >= low) & (hue <= high)
        bins = 2 + np.floor(((hue - high) % 360.0) / c.hue_bin_deg)
        self._hue_lut = np.where(warm, _WARM, bins).clip(0, 255).astype(np.uint8)
        self._n_classes = int(self._hue_lut[:180].max()) + 1
        self._saturated = (np.array([0, round(255 * c.min_saturation), round(255 * c.min_value)]),
                           np.array([179, 255, 255]))
        self._skin = (np.array([math.floor(c.skin_hue_deg[0] / 2), round(255 * c.skin_saturation[0]),
                                round(255 * c.skin_min_value)]),
                      np.array([math.ceil(c.skin_hue_deg[1] / 2), round(255 * c.skin_saturation[1]), 255]))
        self._dark = (np.array([0, 0, 0]), np.array([179, 255, round(255 * c.dark_max_value)]))
        width, height = intrinsics.width, intrinsics.height
        self._min_area = max(4, int(round(c.min_area_fraction * width * height)))
        self._min_part_area = max(2, self._min_area // 12)
        self._seam = max(1, int(round(width / 160)))
        self._closing = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * self._seam + 1, 1))
        self._warm_shift = ((np.arange(256) + 20) % 180).astype(np.uint8)
        self._ramp = np.arange(max(width, height), dtype=np.float64)
        self._f = intrinsics.focal_length_px
        # The principal point, in pixel coordinates (pixel i covers [i, i + 1)): the tiny
        # renderer samples column i at x_ndc = 2 i / W - 1 and row j at
        # y_ndc = 1 - 2 (j + 1) / H (measured; sim/room.py casts its rays alike), so its
        # optical axis passes through the centre of pixel (W/2, H/2 - 1), half a pixel
        # right of and above the image's centre.
        self._cx, self._cy = width / 2.0 + 0.5, height / 2.0 - 0.5
        self._last: tuple | None = None  # (image, pose and origin, detections) of the last call

    # -- detection --------------------------------------------------------------------

    def detect(self, rgb: np.ndarray, camera_position, camera_rotation,
               origin=None) -> tuple[Detection, ...]:
        """Find and classify the objects in one image (no injected errors).

        Parameters
        ----------
        rgb : np.ndarray
            The head camera's image, shape ``(H, W, 3)``, uint8, of the intrinsics' size.
        camera_position : array_like
            Camera link origin, world frame, m, shape ``(3,)``.
        camera_rotation : array_like
            Camera link orientation (its axes as columns, world coordinates), ``(3, 3)``;
            the camera looks along the first column (``Head.camera_pose_world()``).
        origin : array_like, optional
            Point the azimuths and distances are measured from, world frame, m, ``(3,)``:
            the head centre (``Head.head_pose_world()[0]``), where the audio tracks are
            measured from. Default: the camera position (no parallax correction).

        Returns
        -------
        tuple[Detection, ...]
            Left to right in the image. The same image from the same pose as the last call
            gives the last call's detections again, without looking (a still head and
            scene gives the same image; see ``World.render``).

        Raises
        ------
        ValueError
            When the image is empty, of the wrong shape or dtype, or the pose is malformed.
        """
        rgb = check_image(rgb, self.intrinsics)
        position, rotation = _check_pose(camera_position, camera_rotation)
        origin = position if origin is None else np.asarray(origin, dtype=float)
        if origin.shape != (3,) or not all_finite(origin):
            raise ValueError(f"origin must be 3 finite numbers (m), got {origin!r}")
        where = (position.tobytes(), rotation.tobytes(), origin.tobytes())
        if self._last is not None and self._last[1] == where and np.array_equal(self._last[0], rgb):
            return self._last[2]
        detections = self._look(rgb, position, rotation, origin)
        self._last = (rgb.copy(), where, detections)
        return detections

    def forget_last_image(self) -> None:
        """Make the next :meth:`detect` look at its image, even the same one again."""
        self._last = None

    def _look(self, rgb: np.ndarray, position: np.ndarray, rotation: np.ndarray,
              origin: np.ndarray) -> tuple[Detection, ...]:
        """:meth:`detect` on checked inputs."""
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        hue = np.ascontiguousarray(hsv[..., 0])
        saturated = cv2.inRange(hsv, *self._saturated)
        classes = cv2.bitwise_and(cv2.LUT(hue, self._hue_lut), saturated)
        skin_mask = cv2.inRange(hsv, *self._skin)
        skin = _boxes(skin_mask, self._min_part_area)
        dark = _boxes(cv2.inRange(hsv, *self._dark), self._min_part_area)
        pose = (position, rotation.tolist(), origin)

        # pixels per class: most are unsaturated (0), and counting only the others is
        # several times faster than cv2.calcHist over all of them
        counts = np.bincount(classes[classes > 0], minlength=self._n_classes)
        present = np.flatnonzero(counts[1:] >= self._min_area) + 1
        # hue shifted by 40° (20 OpenCV units) so that the warm hues do not wrap through 0
        warm_hue = cv2.LUT(hue, self._warm_shift) if _WARM in present else None
        detections = []
        for colour in present:
            original = cv2.compare(classes, int(colour), cv2.CMP_EQ)
            mask = cv2.morphologyEx(original, cv2.MORPH_CLOSE, self._closing)
            # closing fills the gap between a region and the image's side: undo that there
            mask[:, :self._seam] = original[:, :self._seam]
            mask[:, -self._seam:] = original[:, -self._seam:]
            boxes = _boxes(mask, self._min_part_area)
            if colour == _WARM:  # flame tongues cut apart by the image's bottom edge
                boxes = _merge_boxes(boxes, hue.shape[0], self.config.merge_gap_fraction)
            for box in boxes:
                if box[2] * box[3] < self._min_area:
                    continue
                x, y, w, h = box
                crop = mask[y:y + h, x:x + w]
                if cv2.countNonZero(crop) >= self._min_area:
                    detections.append(self._describe(
                        box, crop, warm_hue if colour == _WARM else hue, colour == _WARM,
                        skin, skin_mask, dark, pose))
        detections.sort(key=lambda d: d.column)
        return tuple(detections)

    def _describe(self, box, crop, hue, warm, skin, skin_mask, dark, pose) -> Detection:
        """Cues, class, bearing and distance of one candidate region.

        ``box`` is its ``(x, y, w, h)``, ``crop`` its mask within the box, ``(h, w)``
        uint8 (255 on it); ``hue`` the hue image (shifted by 40° for a warm region);
        ``skin`` and ``dark`` the boxes of the skin and dark regions.
        """
        c = self.config
        height, width = hue.shape
        x, y, w, h = box
        rows = cv2.reduce(crop, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel()  # 255 × pixels
        columns = cv2.reduce(crop, 0, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel()
        total = float(np.add.reduce(rows, dtype=np.int64))
        area = int(total) // 255
        centre_x = x + float(columns @ self._ramp[:w]) / total
        centre_y = y + float(rows @ self._ramp[:h]) / total
        top = max(1, h // 4)
        # the mean of the top quarter's rows over the widest row (ufunc reductions: the
        # ndarray methods add microseconds of Python to each)
        taper = float(np.add.reduce(rows[:top], dtype=np.float64) / top / np.maximum.reduce(rows))
        fill = area / float(w * h)
        spread = 2.0 * float(cv2.meanStdDev(hue[y:y + h, x:x + w], mask=crop)[1][0, 0])
        gap = max(2, int(math.ceil(c.part_gap_fraction * h)))
        clipped_top, clipped_bottom = y == 0, y + h >= height
        head = _head_on(skin, x, y, w, gap)
        below = _part_below(dark, x, y + h, w, gap)

        flame_like = warm and (spread >= c.fire_min_hue_spread_deg or taper <= c.fire_max_taper)
        if head is not None:
            label = PERSON
        elif flame_like:
            label = FIRE
        elif clipped_top and fill >= c.person_min_fill and (below is not None or clipped_bottom):
            label = PERSON
        else:
            label = UNKNOWN

        head_area = 0
        if label == PERSON and head is not None:
            hx, hy, hw, hh = head
            head_columns = cv2.reduce(skin_mask[hy:hy + hh, hx:hx + hw], 0, cv2.REDUCE_SUM,
                                      dtype=cv2.CV_32S).ravel()
            head_area = int(head_columns.sum()) // 255
            column = hx + float(head_columns @ self._ramp[:hw]) / (255.0 * head_area)
            # the row of the same region: with the camera pitched, a pixel's azimuth
            # depends on its row too, and the clothing's row beside the head's column
            # points off to the side
            head_rows = cv2.reduce(skin_mask[hy:hy + hh, hx:hx + hw], 1, cv2.REDUCE_SUM,
                                   dtype=cv2.CV_32S).ravel()
            row = hy + float(head_rows @ self._ramp[:hh]) / (255.0 * head_area)
        else:
            column, row = centre_x, centre_y
        column += 0.5  # pixel index i covers [i, i + 1)
        position, rotation, origin = pose
        lateral = (self._cx - column) / self._f
        ray = _rotate(rotation, lateral, (self._cy - (row + 0.5)) / self._f)
        norm = math.hypot(ray[0], ray[1])
        horizontal = (ray[0] / norm, ray[1] / norm)

        # distance: ground contact, else apparent size, else the default
        bottom = (below[1] + below[3]) if below is not None else y + h
        distance, cue, distance_to_axis = None, "default", False
        drop = c.floor_height_m - float(position[2])
        if bottom < height - 1 and drop < 0.0:
            foot = _rotate(rotation, lateral, (self._cy - bottom) / self._f)
            if foot[2] < 0.0:
                # the ray p + t·r meets the floor z = z_floor at t = (z_floor − p_z) / r_z
                distance, cue = drop / foot[2] * math.hypot(foot[0], foot[1]), "ground"
        if distance is None and label == FIRE:
            # the flames' tip at the fire's height: the ray through the top row meets the
            # plane z = z_floor + fire height
            tip = _rotate(rotation, lateral, (self._cy - y) / self._f)
            drop = c.floor_height_m + c.fire_height_m - float(position[2])
            if y > 0 and tip[2] < 0.0 and drop < 0.0:
                distance, cue = drop / tip[2] * math.hypot(tip[0], tip[1]), "size"
                distance_to_axis = True
        if distance is None:
            size_m = size_px = 0.0
            if head_area and head[1] > 0 and head[0] > 0 and head[0] + head[2] < width:
                # diameter of a disc of the head's area, px
                size_m, size_px = c.person_head_diameter_m, 2.0 * math.sqrt(head_area / math.pi)
            elif x > 0 and x + w < width and label != UNKNOWN:
                size_m = c.person_width_m if label == PERSON else c.fire_width_m
                size_px = float(w)
            if size_px > 0:
                distance, cue = size_m * self._f / size_px, "size"
        if distance is not None and label != UNKNOWN and not distance_to_axis:
            # the ground contact and the widths are those of the body's front: its axis
            # is half its depth farther
            distance += c.person_half_depth_m if label == PERSON else c.fire_half_depth_m
        if distance is None:
            distance = c.default_distance_m
        if clipped_bottom:
            # it runs off the bottom of the view: nearer than where that edge meets the floor
            distance = min(distance, self._bottom_range(rotation, lateral, position, c))
        if cue == "ground" and label != UNKNOWN and 0 < x and x + w < width:
            span = w * distance / self._f  # width at that distance, m
            low, high = c.person_width_range_m if label == PERSON else c.fire_width_range_m
            if not low <= span <= high:
                label = UNKNOWN

        # parallax: the point at that range along the ray, seen from the origin
        dx = float(position[0]) + distance * horizontal[0] - float(origin[0])
        dy = float(position[1]) + distance * horizontal[1] - float(origin[1])
        return Detection(
            label=label, label_index=self._class_index[label],
            azimuth_world=float(wrap_angle(math.atan2(dy, dx))),
            azimuth_camera=math.atan(lateral), distance=math.hypot(dx, dy), distance_cue=cue,
            column=column, bbox=(x, y, w, h), area_px=area,
            has_head=bool(head_area), hue_spread_deg=spread, taper=taper, fill=fill)

    def _bottom_range(self, rotation, lateral, position, c) -> float:
        """Horizontal range from the camera at which the ray through the bottom edge of
        the image, in the region's column, meets the floor, m (∞ when it looks up)."""
        foot = _rotate(rotation, lateral, (self._cy - self.intrinsics.height) / self._f)
        drop = c.floor_height_m - float(position[2])
        if foot[2] >= 0.0 or drop >= 0.0:
            return math.inf
        return drop / foot[2] * math.hypot(foot[0], foot[1])

    # -- association and labels -------------------------------------------------------

    def associate(self, detections: Sequence[Detection], track_azimuths) -> np.ndarray:
        """Give detections to tracks, one to one, by azimuth within the gate.

        Parameters
        ----------
        detections : sequence of Detection
        track_azimuths : array_like
            World azimuth of each audio track, rad, shape ``(n_tracks,)``.

        Returns
        -------
        np.ndarray
            Index into ``detections`` for each track, -1 for none, ``(n_tracks,)``, int64.
            The assignment minimises the sum of ``|wrap(azimuth_detection −
            azimuth_track)|`` over the pairs within ``gate``.
        """
        tracks = _check_azimuths(track_azimuths)
        assignment = np.full(tracks.shape, -1, dtype=np.int64)
        if not len(detections) or not tracks.size:
            return assignment
        # the costs in plain floats (wrap_angle's operations): a few tracks and detections,
        # for which numpy's cost per call would be most of the work
        gate, far = self.config.gate, 1e3 * math.pi
        cost = [[abs(wrap_angle_float(track - d.azimuth_world)) for d in detections]
                for track in tracks.tolist()]
        outside = [[c > gate for c in row] for row in cost]
        if all(out for row in outside for out in row):
            return assignment
        cost = [[far if out else c for c, out in zip(row, outs)]
                for row, outs in zip(cost, outside)]
        if len(cost) == 1 or len(cost[0]) == 1:
            # one track or one detection: the optimum is the cheapest pair (the first)
            flat = [c for row in cost for c in row]
            row, col = divmod(min(range(len(flat)), key=flat.__getitem__), len(cost[0]))
            assignment[row] = col
            return assignment
        rows, cols = linear_sum_assignment(np.array(cost))
        for row, col in zip(rows.tolist(), cols.tolist()):
            if not outside[row][col]:
                assignment[row] = col
        return assignment

    def label(self, rgb: np.ndarray, camera_position, camera_rotation, track_azimuths,
              rng: np.random.Generator, *, origin=None) -> VisualLabelFrame:
        """The visual label of each audio track on one frame, with errors per Eq. (11).

        Parameters
        ----------
        rgb : np.ndarray
            The head camera's image, ``(H, W, 3)``, uint8.
        camera_position, camera_rotation : array_like
            Camera pose, world frame: m, ``(3,)``; ``(3, 3)``.
        track_azimuths : array_like
            World azimuth of each audio track, rad, ``(n_tracks,)``.
        rng : np.random.Generator
            The expert's own error stream (one uniform per track per frame).
        origin : array_like, optional
            The head centre, world frame, m, ``(3,)`` (see :meth:`detect`).

        Returns
        -------
        VisualLabelFrame
            One label per track (index into :attr:`labels`, 0 = ∅): the class of the
            detection given to the track, ∅ for a track with none (out of view, hidden,
            not found), then corrupted with probability ε(v).

        References
        ----------
        Cohen-Lhyver et al. (2015), Eq. (11): p(v = v_j) = 1 − ε_j^(v).
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        detections = self.detect(rgb, camera_position, camera_rotation, origin)
        assignment = self.associate(detections, track_azimuths)
        index = np.array([d.label_index for d in detections] + [0], dtype=np.int64)
        clean = index[assignment]  # -1 picks the trailing ∅
        labels = corrupt(clean, self._error_rate, len(self.labels), rng, self.config.corrupt_empty)
        return VisualLabelFrame(labels=labels, clean_labels=clean, sensed=assignment >= 0,
                                detections=detections, assignment=assignment)


def _check_azimuths(track_azimuths) -> np.ndarray:
    try:
        tracks = np.asarray(track_azimuths, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"track_azimuths must be a 1-D array of radians, got {track_azimuths!r}") from None
    if tracks.ndim != 1 or not all_finite(tracks):
        raise ValueError(f"track_azimuths must be a 1-D array of finite radians, got shape "
                         f"{tracks.shape}")
    return tracks


def _rotate(rotation: list, lateral: float, vertical: float) -> tuple[float, float, float]:
    """World direction of the camera-link ray ``(1, lateral, vertical)``: ``R @ ray``."""
    return tuple(r[0] + r[1] * lateral + r[2] * vertical for r in rotation)


def _boxes(mask: np.ndarray, min_area: int) -> list[tuple[int, int, int, int]]:
    """Bounding boxes ``(x, y, w, h)`` of the outer contours of a binary mask whose box
    holds at least ``min_area`` pixels."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    boxes = [cv2.boundingRect(contour) for contour in contours]
    return [b for b in boxes if b[2] * b[3] >= min_area]


def _merge_boxes(boxes: list, bottom: int, gap_fraction: float) -> list:
    """Union of the boxes that run off the image's bottom edge (row ``bottom``) side by
    side, their columns within ``gap_fraction`` of the taller one's height of each other,
    until no two are; the other boxes unchanged."""
    cut = sorted(b for b in boxes if b[1] + b[3] >= bottom)
    if len(cut) < 2:
        return boxes
    out = [cut[0]]
    for bx, by, bw, bh in cut[1:]:
        ax, ay, aw, ah = out[-1]
        if bx <= ax + aw + gap_fraction * max(ah, bh):
            x0, y0 = min(ax, bx), min(ay, by)
            out[-1] = (x0, y0, max(ax + aw, bx + bw) - x0, max(ay + ah, by + bh) - y0)
        else:
            out.append((bx, by, bw, bh))
    return [b for b in boxes if b[1] + b[3] < bottom] + out


def _head_on(skin: list, x: int, top: int, w: int, gap: int):
    """The skin box sitting on a region whose box starts at column ``x``, row ``top``,
    ``w`` wide: its bottom within ``gap`` rows of ``top``, its centre over the region,
    narrower than it; the largest such, or ``None``."""
    best, best_area = None, 0
    for box in skin:
        bx, by, bw, bh = box
        centre = bx + bw / 2.0
        if abs(by + bh - top) <= gap and x <= centre <= x + w and bw < w and bw * bh > best_area:
            best, best_area = box, bw * bh
    return best


def _part_below(dark: list, x: int, bottom: int, w: int, gap: int):
    """The largest dark box starting within ``gap`` rows of ``bottom`` and overlapping
    columns ``[x, x + w)`` by a third of the narrower of the two, or ``None``."""
    best, best_area = None, 0
    for box in dark:
        bx, by, bw, bh = box
        overlap = min(bx + bw, x + w) - max(bx, x)
        if abs(by - bottom) <= gap and overlap >= min(bw, w) / 3.0 and bw * bh > best_area:
            best, best_area = box, bw * bh
    return best
