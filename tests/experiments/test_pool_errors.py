"""A local pool left by an error (a full disk under the results) stops without a traceback
from Python's executor thread: before, each such exit printed an InvalidStateError
(CANCELLED) traceback on the executor's thread, above the command's one-line error."""

import threading
import time

import pytest

from experiments.pools import LocalProcesses
from experiments.runner import _stop_workers


def _nothing() -> None:
    pass


def _work(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_an_error_while_configurations_are_queued_leaves_no_thread_traceback(monkeypatch):
    seen: list[str] = []
    monkeypatch.setattr(threading, "excepthook", lambda args: seen.append(repr(args.exc_value)))
    for _ in range(3):  # the old code failed every time
        with pytest.raises(OSError):
            with LocalProcesses(2, _nothing, (), _stop_workers) as pool:
                for k in range(20):
                    pool.submit(str(k), _work, 0.05 if k < 2 else 2.0)
                for _key, _value in pool.completed():
                    raise OSError(28, "No space left on device")
    assert seen == []
