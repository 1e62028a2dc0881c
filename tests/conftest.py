import os
import warnings

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
warnings.filterwarnings("ignore", message=".*settotalmass.*")


def pytest_collection_modifyitems(config, items):
    """Learning checks over extra seeds run on demand: ERL_LITE_SLOW=1 or ``-m
    slow``."""
    if os.environ.get("ERL_LITE_SLOW") == "1" or "slow" in (
        config.getoption("-m") or ""
    ):
        return
    skip = pytest.mark.skip(reason="slow learning check: set ERL_LITE_SLOW=1 to run it")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
