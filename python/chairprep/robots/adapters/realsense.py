"""A RealSense wrist camera (:class:`~chairprep.robots.interfaces.WristCamera`) and an AprilTag
tracker (:class:`~chairprep.robots.interfaces.ObjectTracker`) on its colour images.

:class:`RealSenseCamera` streams depth (z16) and colour (rgb8) from an Intel RealSense (a D435 on
the Panda's hand in the paper) with ``pyrealsense2``, aligns the depth to the colour camera and
returns :class:`~chairprep.perception.camera.DepthFrame` s with the colour camera's intrinsics.
Its pose is the arm's: ``T_world_camera = arm_pose_fn() @ T_flange_camera``, where
``T_flange_camera`` is the hand-eye calibration from the frame ``arm_pose_fn`` reports (the
flange for :meth:`FrankyArm.flange_pose <chairprep.robots.adapters.franka_real.FrankyArm.flange_pose>`)
to the colour camera's optical frame (OpenCV: x right, y down, z forward). Calibrate it (for
example with OpenCV's ``calibrateHandEye`` on views of a tag board); a CAD value is off by
millimetres and degrees, which the reconstruction's fusion of several views does not forgive.
The colour stream's lens distortion is ignored (a D435's colour camera reports none).

:class:`AprilTagTracker` detects tag36h11 tags in each frame's colour image with
``pupil-apriltags`` and reports their world poses.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from ...errors import InputError, RobotError
from ...perception.camera import CameraIntrinsics, DepthFrame, _frame_list, _rigid
from ...perception.tags import TagDetection
from . import _require

__all__ = ["RealSenseCamera", "AprilTagTracker"]

_RS_HINT = "Install it with pip install pyrealsense2 (or pip install 'chairprep[realsense]')."
_TAG_HINT = "Install it with pip install pupil-apriltags (or pip install 'chairprep[realsense]')."

# AprilTag's tag frame has z into the tag; chairprep's tag frame has z out of it (the outward
# normal, see chairprep.perception.tags), x unchanged: a half turn about x.
_APRILTAG_TO_TAG = np.diag([1.0, -1.0, -1.0, 1.0])


class RealSenseCamera:
    """An Intel RealSense RGB-D camera on the arm's hand.

    Parameters
    ----------
    arm_pose_fn : callable () -> (4, 4)
        The arm's current pose of the frame the camera is mounted on, world frame (for example
        ``arm.flange_pose``); called at each capture, with the arm standing still.
    T_flange_camera : (4, 4) array_like
        The colour camera's optical frame in that frame (hand-eye calibration).
    serial : str, optional
        The camera's serial number; the first camera found by default.
    width, height, fps : int
        Stream settings of both streams (default 640 x 480 at 30 Hz).
    timeout : float
        Seconds to wait for a frame (default 5).
    warmup_frames : int
        Frames dropped after the stream starts, while auto-exposure settles (default 30).

    Raises
    ------
    RobotError
        pyrealsense2 is not installed, or no camera (or not that one) can be started.
    """

    def __init__(self, arm_pose_fn: Callable[[], Any], T_flange_camera: Any, *, serial: str | None = None,
                 width: int = 640, height: int = 480, fps: int = 30, timeout: float = 5.0, warmup_frames: int = 30):
        if not callable(arm_pose_fn):
            raise InputError("arm_pose_fn must be a callable returning the (4, 4) pose of the camera's mount")
        self.arm_pose_fn = arm_pose_fn
        self.T_flange_camera = _rigid(T_flange_camera, "T_flange_camera")
        if serial is not None and not isinstance(serial, str):
            raise InputError(f"serial must be a string, got {serial!r}")
        for name, value in (("width", width), ("height", height), ("fps", fps)):
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value <= 0:
                raise InputError(f"{name} must be a positive integer, got {value!r}")
        if isinstance(timeout, bool) or not isinstance(timeout, numbers.Real) or not timeout > 0:
            raise InputError(f"timeout must be a positive number of seconds, got {timeout!r}")
        if isinstance(warmup_frames, bool) or not isinstance(warmup_frames, numbers.Integral) or warmup_frames < 0:
            raise InputError(f"warmup_frames must be a non-negative integer, got {warmup_frames!r}")
        self.serial = serial
        self._timeout_ms = int(math.ceil(float(timeout) * 1000))
        rs = _require("pyrealsense2", "RealSenseCamera", _RS_HINT)
        self._rs = rs
        self._errors = tuple(e for e in (getattr(rs, "error", None),) if isinstance(e, type)) + (RuntimeError,)
        try:
            self._pipeline = rs.pipeline()
            config = rs.config()
            if serial is not None:
                config.enable_device(serial)
            config.enable_stream(rs.stream.depth, int(width), int(height), rs.format.z16, int(fps))
            config.enable_stream(rs.stream.color, int(width), int(height), rs.format.rgb8, int(fps))
            profile = self._pipeline.start(config)
            self.depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
            intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
            self._align = rs.align(rs.stream.color)
            for _ in range(int(warmup_frames)):
                self._pipeline.wait_for_frames(self._timeout_ms)
        except self._errors as exc:
            raise RobotError(f"cannot start the RealSense camera{'' if serial is None else ' ' + serial}: "
                             f"{exc}") from exc
        self.intrinsics = CameraIntrinsics(width=int(intr.width), height=int(intr.height), fx=float(intr.fx),
                                           fy=float(intr.fy), cx=float(intr.ppx), cy=float(intr.ppy))

    def __repr__(self) -> str:
        return f"RealSenseCamera(serial={self.serial!r}, {self.intrinsics.width}x{self.intrinsics.height})"

    def __enter__(self) -> RealSenseCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the stream."""
        pipeline, self._pipeline = getattr(self, "_pipeline", None), None
        if pipeline is not None:
            try:
                pipeline.stop()
            except self._errors:
                pass

    def capture(self) -> DepthFrame:
        """One depth frame aligned to the colour image, with that image, from where the camera
        is now.

        Raises
        ------
        RobotError
            The camera is closed or delivered no frame in time.
        InputError
            ``arm_pose_fn`` did not return a rigid (4, 4) pose.
        """
        if self._pipeline is None:
            raise RobotError("the RealSense camera is closed")
        try:
            frames = self._align.process(self._pipeline.wait_for_frames(self._timeout_ms))
            depth_frame, color_frame = frames.get_depth_frame(), frames.get_color_frame()
            missing = not depth_frame or not color_frame
            if not missing:
                raw = np.asanyarray(depth_frame.get_data())
                rgb = np.array(np.asanyarray(color_frame.get_data()), dtype=np.uint8)
        except self._errors as exc:
            raise RobotError(f"the RealSense camera delivered no frame: {exc}") from exc
        if missing:
            raise RobotError("the RealSense camera delivered no depth or no colour image")
        depth = raw.astype(np.float32) * np.float32(self.depth_scale)
        T_world_flange = _rigid(self.arm_pose_fn(), "arm_pose_fn()")
        return DepthFrame(depth=depth, intrinsics=self.intrinsics, T_world_camera=T_world_flange @ self.T_flange_camera,
                          rgb=rgb)


def _gray(rgb: np.ndarray) -> np.ndarray:
    """uint8 luma (ITU-R BT.601) of an (h, w, 3) uint8 RGB image, C-contiguous."""
    y = rgb[..., 0] * 0.299 + rgb[..., 1] * 0.587 + rgb[..., 2] * 0.114
    return np.ascontiguousarray(np.clip(np.rint(y), 0, 255).astype(np.uint8))


class AprilTagTracker:
    """Detects the AprilTags on the object's handles in RGB-D frames' colour images.

    Parameters
    ----------
    tag_size : float
        Edge length of the tags' black square, metres (AprilTag's ``tag_size``).
    family : str
        Tag family (default ``"tag36h11"``).
    tag_ids : iterable of int, optional
        Report only these ids (the handles' tags); all by default.
    max_hamming : int
        Largest number of corrected bits a detection may have (default 0: fewer false positives).
    min_decision_margin : float
        Smallest decoding margin a detection may have (default 0).
    quad_decimate : float
        Detector downsampling (default 1.0: full resolution, the most accurate poses).
    nthreads : int
        Detector threads (default 1).

    Raises
    ------
    RobotError
        pupil-apriltags is not installed.

    Notes
    -----
    The reported tag frame is chairprep's (:mod:`chairprep.perception.tags`): origin at the tag's
    centre, z its outward normal (towards a camera that sees it), x the printed tag's x (right
    when the tag is read upright), y up the printed tag. Mount each tag on its handle so that
    this frame is the handle's tag frame.
    """

    def __init__(self, tag_size: float, *, family: str = "tag36h11", tag_ids: Iterable[int] | None = None,
                 max_hamming: int = 0, min_decision_margin: float = 0.0, quad_decimate: float = 1.0,
                 nthreads: int = 1):
        if isinstance(tag_size, bool) or not isinstance(tag_size, numbers.Real) or not 0 < float(tag_size) < 1:
            raise InputError(f"tag_size must be the tags' edge length in metres, in (0, 1), got {tag_size!r}")
        if not isinstance(family, str) or not family:
            raise InputError(f"family must be an AprilTag family name such as 'tag36h11', got {family!r}")
        if isinstance(max_hamming, bool) or not isinstance(max_hamming, numbers.Integral) or not 0 <= max_hamming <= 2:
            raise InputError(f"max_hamming must be 0, 1 or 2, got {max_hamming!r}")
        self.tag_size = float(tag_size)
        self.family = family
        self.tag_ids = None if tag_ids is None else frozenset(int(i) for i in tag_ids)
        self.max_hamming = int(max_hamming)
        self.min_decision_margin = float(min_decision_margin)
        apriltags = _require("pupil_apriltags", "AprilTagTracker", _TAG_HINT)
        try:
            self._detector = apriltags.Detector(families=family, nthreads=int(nthreads),
                                                quad_decimate=float(quad_decimate))
        except Exception as exc:  # a bad family or a broken native library
            raise RobotError(f"cannot create the AprilTag detector for {family!r}: {exc}") from exc

    def __repr__(self) -> str:
        return f"AprilTagTracker(tag_size={self.tag_size:g}, family={self.family!r})"

    def detect(self, frames: Sequence[DepthFrame]) -> tuple[TagDetection, ...]:
        """Every tag seen in ``frames`` (each frame's ``rgb``), world frame, sorted by frame index
        then tag id (``frame_index`` indexes ``frames``).

        Raises
        ------
        InputError
            ``frames`` is not a list of DepthFrame, or a frame has no colour image.
        """
        frames = _frame_list(frames)
        detections = []
        for i, frame in enumerate(frames):
            if frame.rgb is None:
                raise InputError(f"frames[{i}] has no colour image (rgb): the AprilTag tracker needs one")
            K = frame.intrinsics
            found = self._detector.detect(_gray(frame.rgb), estimate_tag_pose=True,
                                          camera_params=(K.fx, K.fy, K.cx, K.cy), tag_size=self.tag_size)
            for det in found:
                tag_id = int(det.tag_id)
                if self.tag_ids is not None and tag_id not in self.tag_ids:
                    continue
                if int(det.hamming) > self.max_hamming or float(det.decision_margin) < self.min_decision_margin:
                    continue
                if det.pose_R is None or det.pose_t is None:
                    continue
                T_camera_apriltag = np.eye(4)
                T_camera_apriltag[:3, :3] = np.asarray(det.pose_R, dtype=np.float64)
                T_camera_apriltag[:3, 3] = np.asarray(det.pose_t, dtype=np.float64).reshape(3)
                if not np.all(np.isfinite(T_camera_apriltag)):
                    continue
                T = np.asarray(frame.T_world_camera) @ T_camera_apriltag @ _APRILTAG_TO_TAG
                detections.append(TagDetection(tag_id=tag_id, T_world_tag=T, frame_index=i))
        detections.sort(key=lambda d: (d.frame_index, d.tag_id))
        return tuple(detections)
