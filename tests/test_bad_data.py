"""The bad-data checks that cannot import the drivers use the drivers' limits."""

from guide_common import dataset
from guide_drivers import limits
from guide_hppn import live


def test_the_reader_and_hppn_node_refuse_what_the_driver_refuses():
    assert dataset.MAX_WHEEL_RADPS == live.MAX_WHEEL_RADPS == limits.MAX_WHEEL_RADPS
    assert dataset.ReadLimits().max_wheel_radps == limits.MAX_WHEEL_RADPS
