"""check_fork.Forked: when it forks, and what the child leaves alone."""

from __future__ import annotations

import asyncio
import gc
import os
import signal
import socket
import threading
import time
import warnings
import weakref
from pathlib import Path
from typing import Any

import pytest
from mavsdk import ComponentType, Configuration
from mavsdk.asyncio import Mavsdk

from uavmission import check_fork


class _Noted:
    """A reference cycle whose finaliser writes the pid of the process that runs it."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.me = self

    def __del__(self) -> None:
        with open(self.path, "a") as f:
            f.write(f"{os.getpid()}\n")


def test_the_child_runs_no_finaliser_of_the_parents_garbage(tmp_path: Path) -> None:
    """Garbage the parent made before the fork (a MAVSDK plugin's finaliser calls into a C library whose
    threads the child lacks) is collected in the parent only, even when the child collects."""
    note = tmp_path / "finalised.txt"
    gc.disable()  # keep the cycle uncollected until the fork
    try:
        _Noted(note)
        child = check_fork.Forked(lambda: (gc.collect(), os.getpid())[1])
        child_pid = child.result()
    finally:
        gc.enable()
    gc.collect()
    pids = note.read_text().split() if note.exists() else []
    assert child_pid != os.getpid(), "the work ran here: the test needs a fork"
    assert str(child_pid) not in pids
    assert pids == [str(os.getpid())]
    assert gc.get_freeze_count() == 0, "the parent's objects stay collectable"


def test_with_another_python_thread_alive_the_work_runs_here() -> None:
    """A thread that may hold a lock the child would need (an import, a stream) keeps the work in this process,
    with the same result."""
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        child = check_fork.Forked(os.getpid)
        assert child.pid is None
        assert child.result() == os.getpid()
    finally:
        stop.set()
        other.join()
    assert check_fork.Forked(os.getpid).result() != os.getpid()


def _exited_within(pid: int, wait_s: float) -> bool:
    end = time.monotonic() + wait_s
    while time.monotonic() < end:
        if os.waitpid(pid, os.WNOHANG)[0]:
            return True
        time.sleep(0.05)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    return False


def _collect_as_plan_does() -> int:
    """A collection with the warnings of a program, not of this suite (where MAVSDK's ResourceWarning is an
    error raised before its destroy)."""
    warnings.simplefilter("ignore", ResourceWarning)
    return gc.collect()


def test_a_mavsdk_instance_left_to_the_collector_does_not_hang_the_child() -> None:
    """A MAVSDK instance nobody destroyed, in a reference cycle when ``plan`` forks (a test or a program that
    flew before), is destroyed by the collector; in the child, whose copy of MAVSDK has none of its threads,
    that destroy never returns, and the parent would wait for the child forever (a CI run hung so)."""

    class Holder:
        me: Any = None
        mavsdk: Any = None

    async def leave_one() -> weakref.ref[Any]:
        h = Holder()
        h.me, h.mavsdk = h, Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # a free port
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        await h.mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        return weakref.ref(h.mavsdk)

    gc.disable()  # keep the cycle for the fork
    try:
        left = asyncio.run(leave_one())
        child = check_fork.Forked(_collect_as_plan_does)
        assert child.pid is not None, "the work ran here: the test needs a fork"
        finished = _exited_within(child.pid, 20.0)
        child.pid = None  # waited for above
    finally:
        mavsdk = left()
        if mavsdk is not None:  # destroyed here, where its threads are
            mavsdk.destroy()
        del mavsdk
        gc.enable()
    assert finished, "the child hung destroying the parent's MAVSDK instance"


def test_the_child_writes_nothing_to_the_parents_streams(capfd: pytest.CaptureFixture[str]) -> None:
    """The child reports through its pipe only: what it writes to fd 1 and 2 goes nowhere (a child left
    running would otherwise hold the terminal or a CI runner's log pipe open)."""
    child = check_fork.Forked(lambda: (os.write(1, b"out from the child\n"), os.write(2, b"err from the child\n")))
    assert child.pid is not None, "the work ran here: the test needs a fork"
    assert child.result() == (19, 19)
    out, err = capfd.readouterr()
    assert "from the child" not in out + err
