"""The depth camera behind the xtion_depth node: an interface and two backends.

OpenNI2Xtion reads a real Xtion through the `openni` bindings and the OpenNI2
library (Debian's libopenni2, or ASUS's build for the Xtion 2); SimulatedXtion
renders the person at the pose a simulation publishes, with the sensor's
noise and holes.
"""

import math
import threading

import numpy as np

from guide_drivers.xtion.depth_render import Body, CameraModel, render_depth


class DepthDeviceError(RuntimeError):
    """No device, a lost device, or a library that failed; the text says which."""


class DepthDevice:
    def open(self):
        raise NotImplementedError

    def read_mm(self) -> np.ndarray:
        """Return the newest depth frame, uint16 mm, height x width; 0 means no depth."""
        raise NotImplementedError

    def close(self):
        raise NotImplementedError


class SimulatedXtion(DepthDevice):
    def __init__(self, camera: CameraModel = CameraModel(), seed: int | None = None):
        self.camera = camera
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self._pose = None
        self.body = Body()
        self.render_kwargs = {}

    def open(self):
        pass

    def set_person(self, x_m, y_m, theta_rad) -> str:
        """Where the person stands in the robot frame (None: nobody in view).

        Returns '' or why the pose was refused: a non-finite one shows nobody (the
        renderer would draw a NaN body as nothing, warning all the while).
        """
        refusal = ''
        if x_m is not None and not all(math.isfinite(v) for v in (x_m, y_m, theta_rad)):
            refusal = f'refused person pose ({x_m}, {y_m}, {theta_rad}): non-finite; nobody shown'
            x_m = None
        with self._lock:
            self._pose = None if x_m is None else (x_m, y_m, theta_rad)
        return refusal

    def read_mm(self):
        with self._lock:
            pose, kwargs = self._pose, dict(self.render_kwargs)
        if pose is None:
            pose = (-50.0, 0.0, 0.0)  # nobody within range: floor only
        return render_depth(*pose, cam=self.camera, body=self.body, rng=self._rng, **kwargs)

    def close(self):
        pass


class OpenNI2Xtion(DepthDevice):
    """A PrimeSense/ASUS sensor through OpenNI2, 640 x 480 depth in 1 mm units at 30 fps."""

    def __init__(self, library_path: str = '/usr/lib/x86_64-linux-gnu', device_uri: str = '',
                 width_px: int = 640, height_px: int = 480, fps: int = 30):
        self.library_path = library_path
        self.device_uri = device_uri
        self.width_px, self.height_px, self.fps = width_px, height_px, fps
        self._openni2 = None
        self._device = None
        self._stream = None

    def open(self):
        try:
            from openni import _openni2 as c_api
            from openni import openni2
        except ImportError as err:
            raise DepthDeviceError(f'the Xtion backend needs the `openni` Python bindings: '
                                   f'{err}') from err
        try:
            openni2.initialize(self.library_path)
        except Exception as err:
            raise DepthDeviceError(f'OpenNI2 did not load from {self.library_path!r} '
                                   f'(install libopenni2-0 and libopenni2-dev, or point '
                                   f'library_path at ASUS OpenNI2): {err}') from err
        self._openni2 = openni2
        try:
            self._device = (openni2.Device.open_file(self.device_uri.encode())
                            if self.device_uri.endswith('.oni') else
                            openni2.Device(self.device_uri.encode()) if self.device_uri else
                            openni2.Device.open_any())
        except Exception as err:
            raise DepthDeviceError(f'no depth camera found (device_uri {self.device_uri!r}): '
                                   f'{err}') from err
        self._stream = self._device.create_depth_stream()
        self._stream.set_video_mode(c_api.OniVideoMode(
            pixelFormat=c_api.OniPixelFormat.ONI_PIXEL_FORMAT_DEPTH_1_MM,
            resolutionX=self.width_px, resolutionY=self.height_px, fps=self.fps))
        self._stream.start()

    def read_mm(self):
        try:
            frame = self._stream.read_frame()
            data = np.frombuffer(frame.get_buffer_as_uint16(), dtype=np.uint16)
            return data.reshape(self.height_px, self.width_px).copy()
        except Exception as err:
            raise DepthDeviceError(f'lost the depth camera: {err}') from err

    def close(self):
        for closer in (getattr(self._stream, 'stop', None), getattr(self._device, 'close', None),
                       getattr(self._openni2, 'unload', None)):
            if closer is not None:
                try:
                    closer()
                except Exception:
                    pass
        self._stream = self._device = None
