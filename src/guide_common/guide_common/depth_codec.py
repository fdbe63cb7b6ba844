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


PNG_LEVEL = 1
"""zlib level of the depth PNGs. Measured on rendered 640 x 480 frames here
(bench/bench_collect.py): level 0 stores 616 KB a frame; level 1 takes ~4.4 ms
for ~114 KB; levels 2-3 shrink it by under 7 % for 1.3-2.5x the time."""
PNG_ENCODE_PARAMS = (cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
                     cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP)
"""How the PNG is compressed (any PNG decoder reads it): the UP row filter
instead of libpng's per-row adaptive choice, which took half the encode time
for no gain on depth, and zlib's run-length strategy (13 % smaller at level 1)."""


def encode_png(depth_mm: np.ndarray, level: int = PNG_LEVEL,
               params: tuple = PNG_ENCODE_PARAMS) -> bytes:
    """CompressedDepth bytes of a uint16 image.

    params: OpenCV's PNG settings besides the level; () is libpng's adaptive row filter
    and zlib's default strategy, what guide used before PNG_ENCODE_PARAMS.
    """
    if depth_mm.dtype != np.uint16 or depth_mm.ndim != 2:
        raise DepthCodecError(f'expected a 2-D uint16 image, got {depth_mm.dtype} '
                              f'{depth_mm.shape}')
    ok, png = cv2.imencode('.png', depth_mm, [cv2.IMWRITE_PNG_COMPRESSION, level, *params])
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
