"""MuJoCo's own warnings: raised as Python warnings, never printed past them."""

import subprocess
import sys
import warnings

import mujoco
import numpy as np
import pytest

import erl_lite as erl


def test_an_unstable_simulation_is_a_python_warning(capfd):
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><freejoint/><geom '
        'size="0.1"/></body></worldbody></mujoco>'
    )
    data = mujoco.MjData(model)
    data.qvel[0] = np.nan
    with pytest.warns(
        erl.MuJoCoWarning, match="MuJoCo: Nan, Inf or huge value in QVEL"
    ):
        mujoco.mj_step(model, data)
    assert capfd.readouterr().err == ""  # not also printed by MuJoCo


def test_gymnasiums_deprecated_model_attribute_is_silent(capfd):
    with warnings.catch_warnings(record=True) as caught:
        # its XML uses settotalmass, deprecated in MuJoCo 4
        env = erl.make_env("HalfCheetah-v5")
        env.close()
    assert not [w for w in caught if issubclass(w.category, erl.MuJoCoWarning)]
    assert "settotalmass" not in capfd.readouterr().err


def test_a_warning_filtered_into_an_error_does_not_abort_the_process():
    # an exception raised inside MuJoCo's C callback would abort the interpreter
    code = (
        "import warnings, mujoco, numpy as np, erl_lite as "
        "erl\nwarnings.filterwarnings('error', category=erl.MuJoCoWarning)\nm = "
        "mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><freejoint/><geom "
        "size=\"0.1\"/></body></worldbody></mujoco>')\nd = mujoco.MjData(m)\nd.qvel[0] "
        "= np.nan\nmujoco.mj_step(m, d)\nprint('still running')\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert "still running" in result.stdout
    assert "MuJoCo: Nan, Inf or huge value in QVEL" in result.stderr
