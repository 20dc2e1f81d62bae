"""A Ctrl-C that lands inside Numba-compiled code reaches Python as a SystemError caused
by the KeyboardInterrupt; the sweep must stop on it, not record it as a failed point."""
import pytest

from reference_solver.errors import interrupted
from reference_solver.params import make_params
from vcrw_mj.studies import sweep


def _raised_from(cause):
    try:
        try:
            raise cause
        except BaseException as c:
            raise SystemError("returned a result with an exception set") from c
    except SystemError as e:
        return e


def test_interrupted_follows_the_cause_chain():
    assert interrupted(KeyboardInterrupt())
    assert interrupted(_raised_from(KeyboardInterrupt()))
    assert not interrupted(_raised_from(ValueError("a real failure")))
    assert not interrupted(RuntimeError("plain"))


def _interrupted_inside_numba(*args):
    raise _raised_from(KeyboardInterrupt())


def _a_real_failure(*args):
    raise _raised_from(ValueError("a real failure"))


def test_a_sweep_task_stops_on_an_interrupt_and_records_a_failure():
    """Ctrl-C: the task raises KeyboardInterrupt (the CLI then says `interrupted`);
    any other error: the points become rows that name it."""
    base = make_params("vcrw1")
    task = sweep.CurveTask("vcrw1", base, "slope", (0.1,), call=_interrupted_inside_numba,
                           fallback=_interrupted_inside_numba)
    with pytest.raises(KeyboardInterrupt):
        sweep.execute(task)
    task = sweep.CurveTask("vcrw1", base, "slope", (0.1,), call=_a_real_failure,
                           fallback=_a_real_failure)
    (row,) = sweep.execute(task)["rows"]
    assert row["status"] == "error" and "SystemError" in row["failure_detail"]
