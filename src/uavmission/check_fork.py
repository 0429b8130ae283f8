"""Work done in a forked child on the other core, its result (or what it raised) pickled back through a pipe.

``uavmission plan`` checks the files it is about to write, and on a large field the check and the writing are
seconds each; on two cores, parts of them that do not need each other run at the same time: the check's area
and half of its tracks (``check.py``), the picture, the GeoJSON and the ``.waypoints`` while the parent writes
the rest and checks it (``export/folder.py``). :class:`Forked` forks once; :meth:`Forked.result` waits for the
child and returns its value, or raises what it raised (as :class:`ChildFailed` with one line when that cannot
be sent). The child leaves by ``os._exit``: it runs none of the parent's exit handlers and prints nothing of
the parent's buffered output; its standard streams are /dev/null. Where there is no ``fork`` (Windows), with
:data:`ENABLED` off, or when the fork fails (no process or descriptor to spare), the work runs in the caller at
:meth:`Forked.result`, so the results are the same either way.

A fork copies only the thread that forks. Another Python thread of this process may hold a lock the child then
needs forever (a module's import lock while it imports, a stream's, one of its own), so with any other Python
thread alive the work runs in the caller too (``plan`` and ``check`` start none; a program that embeds them
may). The child's garbage collector leaves alone what the parent made (``gc.freeze`` across the fork): a
finaliser of the parent's (a MAVSDK plugin's ``__del__`` calls into its C library, whose threads the child
does not have) runs only in the parent.
"""

from __future__ import annotations

import contextlib
import gc
import mmap
import os
import pickle
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Generic, TypeVar

import numpy as np
import numpy.typing as npt

T = TypeVar("T")

ENABLED = hasattr(os, "fork")  # tests turn it off to run the same work in one process


MAX_SHARES = 4096  # indices a pipe's buffer holds (4 bytes each, 64 KiB): more are handed out in this process


def _other_threads() -> bool:
    """Whether a Python thread other than this one is alive (the placeholders Python keeps for threads that C
    code started, ``_DummyThread``, do not count: they outlive their threads)."""
    me = threading.current_thread()
    return any(
        t is not me and t.is_alive() and not isinstance(t, threading._DummyThread) for t in threading.enumerate()
    )


class ChildFailed(Exception):
    """The child failed with something that could not be sent back as itself; ``str()`` says what, on one line."""


def failure_line(exc: BaseException) -> str:
    """What went wrong, on one line: an OSError as ``str(exc)``, anything else with its type."""
    text = str(exc) if isinstance(exc, OSError) else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split()) or type(exc).__name__


class Forked(Generic[T]):
    """``work()`` in a forked child; :meth:`result` (or :meth:`stop`) once."""

    def __init__(self, work: Callable[[], T]) -> None:
        self.work = work
        self.pid: int | None = None
        self._read_fd: int | None = None
        if not ENABLED or _other_threads():
            return
        try:
            read_fd, write_fd = os.pipe()
        except OSError:  # no descriptor to spare: the work runs here, at result()
            return
        for stream in (sys.stdout, sys.stderr):  # what is buffered here is printed by the parent only
            with contextlib.suppress(Exception):
                stream.flush()
        thaw = gc.get_freeze_count() == 0  # else someone froze objects on purpose: leave them so
        gc.freeze()  # the child collects only its own garbage
        try:
            pid = os.fork()
        except OSError:  # no process to spare (EAGAIN, ENOMEM): here, at result()
            if thaw:
                gc.unfreeze()
            os.close(read_fd)
            os.close(write_fd)
            return
        if pid == 0:  # pragma: no cover - the child (coverage does not follow it)
            os.close(read_fd)
            _child(work, write_fd)
        if thaw:
            gc.unfreeze()
        os.close(write_fd)
        self.pid, self._read_fd = pid, read_fd

    def result(self) -> T:
        """The child's value (or ``work()`` here, without fork); what it raised is raised here."""
        if self.pid is None:
            return self.work()
        data, ok = self._collect()
        try:
            kind, value = pickle.loads(data)
        except Exception:  # a child that died, or sent what does not load: say how it ended
            raise ChildFailed(ok or "the child process sent back nothing it could read") from None
        if kind == "ok":
            return value  # type: ignore[no-any-return]
        if kind == "raised":
            raise value
        raise ChildFailed(str(value))

    def stop(self) -> None:
        """End the child (killed, then waited for: it does nothing more); a no-op once it has been waited for."""
        if self.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            self._collect()

    def _collect(self) -> tuple[bytes, str]:
        """Everything the child sent, and '' if it exited 0 (else how it ended)."""
        assert self.pid is not None and self._read_fd is not None
        chunks = []
        try:
            while chunk := os.read(self._read_fd, 1 << 20):
                chunks.append(chunk)
        finally:
            os.close(self._read_fd)
        _, status = os.waitpid(self.pid, 0)
        self.pid = self._read_fd = None
        code = os.waitstatus_to_exitcode(status)
        return b"".join(chunks), "" if code == 0 else f"the child process ended with exit code {code}"


def _child(work: Callable[[], object], write_fd: int) -> None:  # pragma: no cover - runs in the child
    code = 0
    try:
        _detach_stdio()
        try:
            message = pickle.dumps(("ok", work()), protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException as exc:  # every failure goes back to the parent
            code = 1
            message = _raised(exc)
        with os.fdopen(write_fd, "wb") as out:
            out.write(message)
    except BaseException:  # the parent sees the exit code
        code = code or 1
    finally:
        os._exit(code)


def _detach_stdio() -> None:
    """Point the child's standard streams at /dev/null: it reports through its pipe only, and a child that
    outlives its parent (killed by a test's watchdog, say) holds no terminal or log pipe open, which a CI
    runner would wait on to close."""
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(null, fd)
    if null > 2:
        os.close(null)


def _raised(exc: BaseException) -> bytes:
    """``exc`` pickled, if it comes back as itself; else its line."""
    try:
        data = pickle.dumps(("raised", exc), protocol=pickle.HIGHEST_PROTOCOL)
        pickle.loads(data)
        return data
    except Exception:  # an exception that does not pickle: its line
        return pickle.dumps(("line", failure_line(exc)))


def shared_floats(count: int) -> npt.NDArray[np.float64]:
    """``count`` float64 (uninitialised) in anonymous memory shared with the children forked after this: what
    one writes there, the other sees (no copy through the pipe)."""
    buf = mmap.mmap(-1, max(8 * count, 8))  # MAP_SHARED | MAP_ANONYMOUS
    out: npt.NDArray[np.float64] = np.frombuffer(buf, dtype=np.float64, count=count)
    return out


class Shares:
    """The indices ``items`` handed out one at a time, in that order, to whichever process asks first, this one
    or a child forked after it: a pipe holding them, 4 bytes each, read 4 at a time (a pipe is read under its
    lock, so two readers never split one, and all were written before either reads). Without fork (or with
    more than :data:`MAX_SHARES`), a list."""

    def __init__(self, items: Sequence[int]) -> None:
        self._left = list(items)
        self._fd: int | None = None
        if ENABLED and 0 < len(self._left) <= MAX_SHARES:
            try:
                read_fd, write_fd = os.pipe()
            except OSError:  # no descriptor to spare: the list (then only this process takes, even after a fork)
                return
            try:
                os.write(write_fd, b"".join(i.to_bytes(4, "little") for i in self._left))
            finally:
                os.close(write_fd)
            self._fd = read_fd

    def take(self) -> int | None:
        """The next index, or None when every one has been taken."""
        if self._fd is None:
            return self._left.pop(0) if self._left else None
        data = os.read(self._fd, 4)
        return int.from_bytes(data, "little") if len(data) == 4 else None

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
