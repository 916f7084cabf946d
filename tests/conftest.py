import numpy as np
import pytest
import warp as wp

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # no kernel-cache chatter (warp >= 1.19)
wp.config.quiet = True  # the same for older warp


@pytest.fixture
def world():
    import warpbody as wb

    return wb.World(gravity=(0.0, -9.81, 0.0))


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
