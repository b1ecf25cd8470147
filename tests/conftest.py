import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import uuvlib as uv  # noqa: E402


@pytest.fixture
def corners_current():
    """The 16 corners of +-20 % parameter error with a true current of 0.5 m/s."""
    return uv.VehicleParams(v_c=0.5).corners(0.2)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(autouse=True)
def _close_figures():
    """Widgets and plots open pyplot figures; close them after every test."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
