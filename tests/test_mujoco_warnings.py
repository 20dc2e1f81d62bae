"""MuJoCo's warning texts go to the vcrw_mj.mujoco logger, not to stderr or a
MUJOCO_LOG.TXT, while MuJoCo still counts them for the engine's failure checks."""
import logging

import mujoco
import numpy as np

from reference_solver.params import make_params
from vcrw_mj.engine.model import MUJOCO_LOG, build


def test_warning_is_counted_and_logged_not_written(tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    m = build("vcrw2", make_params("vcrw2"))
    d = mujoco.MjData(m)
    d.qvel[:] = np.nan
    with caplog.at_level(logging.INFO, logger=MUJOCO_LOG.name):
        mujoco.mj_step(m, d)
    assert d.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number >= 1
    assert any("MuJoCo:" in r.getMessage() for r in caplog.records)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
