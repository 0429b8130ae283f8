"""Where log lines go: MAVSDK's own lines and ours, to a log file (``--log FILE``) or stderr (``--verbose``).

MAVSDK's raw lines ("Timeout: retries exceeded", "New system on ...", debug chatter) never reach stderr
unless ``--verbose``: a user sees our one-line errors only. With ``--log FILE`` every MAVSDK line (all
levels) and every line of ours that stderr gets (warnings; INFO too with ``--verbose``) is appended to
FILE with a time stamp.
"""

from __future__ import annotations

import logging
import re
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from mavsdk import logging as mavsdk_logging

from ..errors import ParameterError

_LEVELS = {0: logging.DEBUG, 1: logging.INFO, 2: logging.WARNING, 3: logging.ERROR}
_log = logging.getLogger("mavsdk")
_OURS = logging.getLogger("uavmission")
_TAG = "_uavmission_cli"  # marks the handlers we install, so a second run replaces them


# MAVSDK names every new sender of a UDP link, with its system id: two senders with one system id are two
# vehicles a ground station cannot tell apart (MAVSDK merges them, and both take the mission).
_NEW_SENDER = re.compile(r"New system on: (\S+:\d+) \(system ID: (\d+)\)")
_GONE_SENDER = re.compile(r"Removing inactive remote: (\S+:\d+)")
_senders: dict[int, set[str]] = {}
_senders_lock = threading.Lock()
_routed = False


def _note_sender(message: str) -> None:
    if m := _NEW_SENDER.search(message):
        with _senders_lock:
            _senders.setdefault(int(m.group(2)), set()).add(m.group(1))
    elif m := _GONE_SENDER.search(message):
        with _senders_lock:
            for addrs in _senders.values():
                addrs.discard(m.group(1))


def senders(system_id: int) -> set[str]:
    """The UDP addresses heard sending as ``system_id`` since :func:`forget_senders` (needs the routing)."""
    with _senders_lock:
        return set(_senders.get(system_id, ()))


def forget_senders() -> None:
    with _senders_lock:
        _senders.clear()


def route_mavsdk_logs() -> None:
    """From now on MAVSDK logs through ``logging.getLogger("mavsdk")`` (and names its senders); once."""
    global _routed
    if _routed:
        return

    def handler(level: int, message: str, file: str | None, line: int) -> bool:
        _note_sender(message)
        _log.log(_LEVELS.get(int(level), logging.INFO), "%s", message)
        return True  # suppress MAVSDK's default printing

    mavsdk_logging.log_subscribe(handler)
    _routed = True


def _drop_ours(logger: logging.Logger) -> None:
    for h in list(logger.handlers):
        if getattr(h, _TAG, False):
            logger.removeHandler(h)
            h.close()


def _tagged(h: logging.Handler) -> logging.Handler:
    setattr(h, _TAG, True)
    return h


@contextmanager
def command_logging(*, verbose: bool, log_file: Path | None, fmt: str = "%(name)s: %(message)s") -> Iterator[None]:
    """For the length of a command: our warnings on stderr (INFO with ``verbose``); MAVSDK's lines
    on stderr only with ``verbose``; both in ``log_file`` if given (:class:`ParameterError` if it
    cannot be opened)."""
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format=fmt)
    file_handler: logging.Handler | None = None
    if log_file is not None:
        try:
            file_handler = _tagged(logging.FileHandler(log_file, mode="a", encoding="utf-8"))
        except OSError as exc:
            raise ParameterError("--log", f"cannot write the log file {log_file} ({exc.strerror})") from None
        file_handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s"))
    for logger in (_log, _OURS):
        _drop_ours(logger)
    _log.propagate = False  # never through the root logger's stderr handler
    _log.setLevel(logging.DEBUG if verbose or file_handler else logging.WARNING)
    _log.addHandler(_tagged(logging.NullHandler()))  # not Python's last-resort stderr handler either
    if verbose:
        err = _tagged(logging.StreamHandler(sys.stderr))
        err.setFormatter(logging.Formatter("%(name)s: %(message)s"))
        _log.addHandler(err)
    if file_handler is not None:
        _log.addHandler(file_handler)
        _OURS.addHandler(file_handler)
    route_mavsdk_logs()
    try:
        yield
    finally:
        for logger in (_log, _OURS):
            _drop_ours(logger)
        _log.addHandler(_tagged(logging.NullHandler()))
