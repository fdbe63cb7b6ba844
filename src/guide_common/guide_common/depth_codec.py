"""16UC1 depth images to and from rosbag2's compressedDepth PNG convention.

compressed_depth_image_transport stores a 12-byte header (int32 format, then
two float32 depth-quantisation parameters, unused for 16UC1) before the PNG
bytes, with the format string "16UC1; compressedDepth png". guide records
depth this way so sessions stay small and `ros2 bag` tools can decode them.
"""

import struct

import cv2
import numpy as np

COMPRESSED_DEPTH_FORMAT = '16UC1; compressedDepth png'
_HEADER = struct.Struct('<iff')
_PNG_FORMAT = 1


class DepthCodecError(ValueError):
    pass


def encode_png(depth_mm: np.ndarray, level: int = 1) -> bytes:
    """CompressedDepth bytes of a uint16 image."""
    if depth_mm.dtype != np.uint16 or depth_mm.ndim != 2:
        raise DepthCodecError(f'expected a 2-D uint16 image, got {depth_mm.dtype} '
                              f'{depth_mm.shape}')
    ok, png = cv2.imencode('.png', depth_mm, [cv2.IMWRITE_PNG_COMPRESSION, level])
    if not ok:
        raise DepthCodecError('PNG encoding failed')
    return _HEADER.pack(_PNG_FORMAT, 0.0, 0.0) + png.tobytes()


def decode_png(data: bytes) -> np.ndarray:
    """uint16 image from compressedDepth bytes."""
    if len(data) < _HEADER.size + 8:
        raise DepthCodecError(f'compressedDepth data too short ({len(data)} bytes)')
    image = cv2.imdecode(np.frombuffer(bytes(data[_HEADER.size:]), np.uint8),
                         cv2.IMREAD_UNCHANGED)
    if image is None or image.dtype != np.uint16:
        raise DepthCodecError('compressedDepth data is not a 16-bit PNG')
    return image
