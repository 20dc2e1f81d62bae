"""run_many's scheduling (vcrw_mj.engine.rollout): chunks step while blocks are
consumed (a run with a thread of its own steps its own next chunk; with more runs than
threads, the next run in line steps), with the same samples as runs stepped in turn,
and a run whose consumer is done gets no further chunk."""
import threading
import time

import numpy as np

from reference_solver.geometry import default_start
from reference_solver.params import make_params
from vcrw_mj.engine import model as vm
from vcrw_mj.engine import rollout
from vcrw_mj.engine.contact import DEFAULT
from vcrw_mj.engine.rollout import CHUNK_S, initial_state, run_many

MODEL = "vcrw2"
#: How long the consumer of the overlap test holds each block [s]: far longer than
#: the hand-over between threads, far shorter than the test.
HOLD_S = 0.05


def _runs(n, consumers, t_max, nthread):
    p = make_params(MODEL)
    m = vm.build(MODEL, p, DEFAULT, physics=True)
    s0 = initial_state(MODEL, m, *default_start(MODEL, p))
    run_many(MODEL, [m] * n, [p] * n, [s0.copy() for _ in range(n)], consumers,
             t_max=t_max, contact=DEFAULT, nthread=nthread)


def _keeper(blocks):
    def consume(b):
        blocks.append((np.column_stack([b.t, b.qpos, b.qvel]), b.sensordata))
        return False
    return consume


def _timed_chunks(monkeypatch) -> list:
    """(start, end, thread) of every chunk stepped from now on."""
    chunks, plain = [], rollout.advance

    def timed(*a):
        t0 = time.perf_counter()
        n = plain(*a)
        chunks.append((t0, time.perf_counter(), threading.get_ident()))
        return n
    monkeypatch.setattr(rollout, "advance", timed)
    return chunks


def _holder(held):
    """A consumer that holds each block HOLD_S and notes (start, end) in ``held``."""
    def consume(b):
        t0 = time.perf_counter()
        time.sleep(HOLD_S)
        held.append((t0, time.perf_counter()))
        return False
    return consume


def test_a_run_with_a_thread_steps_its_next_chunk_while_the_last_is_consumed(monkeypatch):
    chunks, held = _timed_chunks(monkeypatch), []
    _runs(1, [_holder(held)], t_max=4 * CHUNK_S, nthread=1)
    assert len(held) == len(chunks) == 4
    assert all(c[2] != threading.get_ident() for c in chunks)     # on the pool's thread
    # chunk k + 1 began after block k was handed over and before its consumer ended
    for (start, _, _), (_, end), (_, stepped, _) in zip(chunks[1:], held, chunks):
        assert stepped <= start < end


def test_with_more_runs_than_threads_the_next_run_steps_while_one_is_consumed(monkeypatch):
    chunks, held = _timed_chunks(monkeypatch), []
    _runs(2, [_holder(held), _holder(held)], t_max=2 * CHUNK_S, nthread=1)
    assert len(held) == len(chunks) == 4
    # every block but the last is consumed while another run's chunk steps
    overlapped = [any(s < t1 and t0 < e for s, e, _ in chunks) for t0, t1 in held]
    assert overlapped == [True, True, True, False]


def test_runs_stepped_ahead_equal_runs_stepped_in_turn():
    ahead, in_turn, pair = [], [], [[], []]
    _runs(1, [_keeper(ahead)], t_max=3.0, nthread=1)                  # a thread per run
    _runs(2, [_keeper(in_turn), _keeper([])], t_max=3.0, nthread=1)   # a queue
    _runs(2, [_keeper(b) for b in pair], t_max=3.0, nthread=2)
    assert len(ahead) == 3
    for blocks in (in_turn, *pair):
        assert len(blocks) == len(ahead)
        for (s, d), (s0, d0) in zip(blocks, ahead):
            np.testing.assert_array_equal(s, s0)
            np.testing.assert_array_equal(d, d0)


def test_a_run_whose_consumer_is_done_gets_no_further_block():
    seen = []

    def consume(b):
        seen.append(float(b.t[-1]))
        return len(seen) == 2

    _runs(1, [consume], t_max=10 * CHUNK_S, nthread=1)
    assert len(seen) == 2 and seen[1] < 2 * CHUNK_S
