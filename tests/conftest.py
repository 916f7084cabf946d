import numpy as np
import pytest
import warp as wp

wp.config.log_level = wp.LOG_WARNING  # no kernel-cache chatter (warpbody does the same: warpbody/log.py)


@pytest.fixture
def world():
    import warpbody as wb

    return wb.World(gravity=(0.0, -9.81, 0.0))


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
