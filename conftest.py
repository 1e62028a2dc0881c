"""Settings for everything pytest collects: the unit tests and the book's notebooks
(nbmake)."""

import os
import shlex

import pytest

# the notebooks run at the smoke scale in tests
os.environ.setdefault("ERL_LITE_SCALE", "smoke")
os.environ.setdefault("MUJOCO_GL", "egl")  # off-screen rendering of the robots

from erl_lite import scale, widgets  # noqa: E402  (after the environment it reads)

# nbclient, which nbmake runs in this process, would otherwise stall on a widget chapter
# now and then until the cell's timeout (see erl_lite/widgets.py)
widgets.install()


def _given(config, option: str) -> bool:
    """Whether ``option`` was set on the command line, in PYTEST_ADDOPTS or in
    addopts."""
    words = [
        *config.invocation_params.args,
        *shlex.split(os.environ.get("PYTEST_ADDOPTS", "")),
        *config.getini("addopts"),
    ]
    return any(word == option or word.startswith(option + "=") for word in words)


def pytest_configure(config):
    """A hang fails within minutes: each cell gets the timeout of the scale (nbmake's
    default is 300 s whatever the scale), unless --nbmake-timeout says otherwise."""
    if hasattr(config.option, "nbmake_timeout") and not _given(
        config, "--nbmake-timeout"
    ):
        config.option.nbmake_timeout = widgets.cell_timeout()


def pytest_collection_modifyitems(config, items):
    """A whole notebook gets a limit too (pytest-timeout), for a hang outside its
    cells."""
    limit = widgets.NOTEBOOK_TIMEOUT[scale()]
    if limit is None or _given(config, "--timeout"):
        return
    for item in items:
        if (
            getattr(item, "nbmake", False)
            and item.get_closest_marker("timeout") is None
        ):
            item.add_marker(pytest.mark.timeout(limit))
