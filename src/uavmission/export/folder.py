"""Writing a mission folder safely: ownership check, staging, atomic moves.

* **Ownership.** A folder may be written when everything in it is ours: the
  fixed names (``plan.json``, ``routes.geojson``, ``preview.png``), drone
  files (``drone-NN.plan`` / ``drone-NN.waypoints``), any file a previous
  ``plan.json`` there lists, sub-folders of ours (one per planner after
  ``-a all``), a ``tracks/`` folder holding only flown tracks (``sim`` and
  ``sitl/fly.py``: ``drone-NN.csv`` / ``.geojson``, ``near_misses.csv``)
  and the run's own input field file. Anything else stops the
  write with :class:`~uavmission.errors.OutputError` unless ``force``;
  with ``force`` it is left alone, never deleted.
* **Staging.** Every file of the run is first written into a temporary
  sibling directory of the output folder (same file system). If anything
  fails there, the staging directory is removed and the output folder has
  not been touched.
* **Two processes.** A forked child (``check_fork.py``) writes a share of
  the files ``verify`` reads (``plan.json``, the ``.plan`` files: each to
  the first process free), then the :class:`Deferred` ones (the picture,
  the GeoJSON, the ``.waypoints``) while the parent runs ``verify``; the
  commit waits for it, and its failure is the run's (one line, nothing
  moved in). Without fork, all of it in the parent, in that order.
* **Commit.** Files are then moved in with :func:`os.replace` (atomic, one
  file at a time), ``plan.json`` last, so a ``plan.json`` always describes
  a complete set; a new sub-folder is moved in whole. Our files from the
  previous run that this run did not write (e.g. ``drone-08.*`` when
  there are fewer drones now, or the planner sub-folders of an earlier
  ``-a all``, or the ``tracks/`` and ``campaign.json`` of a flight of the
  previous plan) are removed afterwards.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable, Mapping
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from pathlib import Path

from .. import check_fork
from ..check_fork import Forked, Shares, failure_line
from ..errors import OutputError
from ..manifest import MANIFEST

FIXED_NAMES = (MANIFEST, "routes.geojson", "preview.png")
DRONE_FILE = re.compile(r"drone-\d{2,}(-s\d+)?\.(plan|waypoints)")
STAGE_PREFIX = ".uavmission-stage-"
DEFERRED_NICE = 10  # the child writing the Deferred files yields to the check (and its own child) on a busy core
TRACKS = "tracks"  # flown tracks of `sim` and sitl/fly.py: stale once the folder is re-planned
TRACK_FILE = re.compile(r"(drone-\d{2,}(-s\d+)?\.(csv|geojson)|near_misses\.csv)")
# `uavmission fly`'s record of the plan's campaign (dispatch.campaign_state), and its temporary file while written
FLOWN_NAMES = ("campaign.json", ".campaign.json.tmp")


@dataclass(frozen=True)
class Deferred:
    """A file that ``verify`` does not read, written by ``write(path)`` in a forked child meanwhile (see above)."""

    write: Callable[[Path], None]


def text_file(make: Callable[[], str]) -> Callable[[Path], None]:
    """A function that writes the text ``make()`` returns as a str content is written (UTF-8, \\n)."""

    def write(path: Path) -> None:
        with open(path, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(make())

    return write


Content = str | bytes | Callable[[Path], None] | Deferred  # text, bytes, a function that writes the file
Job = tuple[Path, Callable[[Path], None]]  # a file and the function that writes it
Tree = Mapping[str, "Content | Tree"]  # relative name -> content, or a sub-folder


def _listed_in_manifest(folder: Path) -> set[str]:
    """File names a previous plan.json in ``folder`` says we wrote (bad or foreign JSON: none)."""
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return set()
    names: set[str] = set()
    if not isinstance(doc, dict) or doc.get("tool") != "uavmission":
        return names
    for d in doc.get("drones", []):
        files = d.get("files", {}) if isinstance(d, dict) else {}
        for v in files.values() if isinstance(files, dict) else ():
            if isinstance(v, str) and v == Path(v).name:
                names.add(v)
    return names


def is_ours(path: Path, *, listed: AbstractSet[str] = frozenset()) -> bool:
    """A file or folder we wrote: one of our names, or a folder with a uavmission plan.json and only our files."""
    name = path.name
    if path.is_symlink():
        return False
    if path.is_dir():
        if name.startswith(STAGE_PREFIX):
            return True
        if name == TRACKS:
            return _is_tracks(path)
        inner = _listed_in_manifest(path)
        if not inner and not _is_manifest(path / MANIFEST):
            return False
        return all(
            (child.is_file() or child.name == TRACKS) and is_ours(child, listed=inner) for child in path.iterdir()
        )
    return name in FIXED_NAMES or name in FLOWN_NAMES or bool(DRONE_FILE.fullmatch(name)) or name in listed


def _is_tracks(path: Path) -> bool:
    """A ``tracks/`` folder with nothing but the tracks `sim` or sitl/fly.py write."""
    return all(
        child.is_file() and not child.is_symlink() and TRACK_FILE.fullmatch(child.name) for child in path.iterdir()
    )


def _is_manifest(path: Path) -> bool:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(doc, dict) and doc.get("tool") == "uavmission"


def foreign_entries(folder: Path, *, keep: Iterable[Path] = ()) -> list[Path]:
    """Entries of ``folder`` we did not write (``keep``: e.g. the input field file, also fine)."""
    if not folder.is_dir():
        return []
    kept = {p.resolve() for p in keep}
    listed = _listed_in_manifest(folder)
    return sorted(
        p for p in folder.iterdir() if p.resolve() not in kept and not is_ours(p, listed=listed) and not _empty_dir(p)
    )


def _empty_dir(path: Path) -> bool:
    return path.is_dir() and not path.is_symlink() and not any(path.iterdir())


def check_writable(folder: Path, *, keep: Iterable[Path] = (), force: bool = False) -> None:
    """Refuse a folder that is a file, or that holds files we did not write (unless ``force``)."""
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: exists and is not a folder; choose another --out")
    foreign = foreign_entries(folder, keep=keep)
    if foreign and not force:
        shown = ", ".join(p.name for p in foreign[:3]) + (" ..." if len(foreign) > 3 else "")
        raise OutputError(
            f"{folder}: holds {len(foreign)} file(s) uavmission did not write ({shown}); "
            "choose another --out, or pass --force to write next to them"
        )


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _jobs(root: Path, tree: Tree, mode_dir: int, checked: list[Job], deferred: list[Job]) -> None:
    """The sub-folders of ``tree``, made; each file as a job: a :class:`Deferred` one into ``deferred``, the others
    (what ``verify`` reads) into ``checked``."""
    for name, content in tree.items():
        path = root / name
        if isinstance(content, Mapping):
            path.mkdir(mode=mode_dir)
            os.chmod(path, mode_dir)
            _jobs(path, content, mode_dir, checked, deferred)
        elif isinstance(content, Deferred):
            deferred.append((path, content.write))
        else:
            checked.append((path, _writer(content)))


def _writer(content: str | bytes | Callable[[Path], None]) -> Callable[[Path], None]:
    if isinstance(content, str):
        return text_file(lambda: content)
    if isinstance(content, bytes):

        def write(path: Path) -> None:
            path.write_bytes(content)

        return write
    return content


def _run(jobs: list[Job]) -> None:
    for path, write in jobs:
        write(path)


def _take(jobs: list[Job], shares: Shares) -> None:
    """The jobs no process has taken yet, one at a time."""
    while (k := shares.take()) is not None:
        path, write = jobs[k]
        write(path)


class _Helper:
    """The forked child of :func:`write_tree`: it writes a share of the ``checked`` files (each to the first
    process free, as this one does: :meth:`checked_files`), says so through a pipe, then writes the ``deferred``
    ones while this process runs ``verify`` (:meth:`join` waits for it). Its failure is one OutputError line."""

    def __init__(self, folder: Path, checked: list[Job], deferred: list[Job]) -> None:
        self.folder, self.checked = folder, checked
        self.shares = Shares(range(len(checked)))
        ready_fd, said_fd = os.pipe()

        def work() -> None:
            os.close(ready_fd)
            _take(checked, self.shares)
            os.write(said_fd, b"1")  # the checked files of this process are written
            os.close(said_fd)
            with contextlib.suppress(OSError):  # the check the parent runs now waits for no one: let it go first
                os.nice(DEFERRED_NICE)
            _run(deferred)

        try:
            self.child: Forked[None] = Forked(work)
        finally:
            os.close(said_fd)
        self._ready_fd: int | None = ready_fd
        self.forked = self.child.pid is not None  # else no process to spare: the caller writes it all itself
        if not self.forked:
            self.stop()

    def checked_files(self) -> None:
        """This process's share of the checked files; returns once the child has written its share too."""
        _take(self.checked, self.shares)
        assert self._ready_fd is not None
        said = os.read(self._ready_fd, 1)
        os.close(self._ready_fd)
        self._ready_fd = None
        if said != b"1":  # the child ended before its share was written: how
            self.join()
            raise self._error("the process writing them ended early")

    def join(self) -> None:
        try:
            self.child.result()
        except Exception as exc:  # whatever stopped it, as one line
            raise self._error(failure_line(exc)) from exc

    def stop(self) -> None:
        """After a failure here: the child ended and waited for (so it writes nothing more); else a no-op."""
        self.child.stop()
        if self._ready_fd is not None:
            os.close(self._ready_fd)
            self._ready_fd = None
        self.shares.close()

    def _error(self, line: str) -> OutputError:
        return OutputError(f"{self.folder}: writing the mission files failed ({line}); nothing was changed")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


def _commit(stage: Path, folder: Path, tree: Tree, *, keep: set[Path]) -> list[Path]:
    """Move the staged ``tree`` into ``folder``; remove our stale entries. Returns the files moved in."""
    if not folder.exists():
        folder.mkdir(parents=True)
    written: list[Path] = []
    names = sorted(tree, key=lambda n: (n == MANIFEST, n))  # plan.json last
    for name in names:
        src, dst = stage / name, folder / name
        sub = tree[name]
        if isinstance(sub, Mapping):
            if dst.exists() and dst.is_dir():
                written += _commit(src, dst, sub, keep=keep)
                continue
            if dst.exists():
                _remove(dst)
            os.replace(src, dst)
            written += [p for p in sorted(dst.rglob("*")) if p.is_file()]
        else:
            if dst.is_dir() and not dst.is_symlink():
                shutil.rmtree(dst)
            os.replace(src, dst)
            written.append(dst)
    listed: set[str] | None = None  # what the new plan.json lists: read only for a file none of our names match
    for entry in folder.iterdir():
        if entry.name in tree or entry.resolve() in keep:
            continue
        ours = is_ours(entry)
        if not ours and not entry.is_symlink() and not entry.is_dir():  # a name only a plan.json can make ours
            listed = _listed_in_manifest(folder) if listed is None else listed
            ours = is_ours(entry, listed=listed)
        if ours:
            _remove(entry)
    return written


def write_tree(
    folder: Path,
    tree: Tree,
    *,
    keep: Iterable[Path] = (),
    force: bool = False,
    verify: Callable[[Path], None] | None = None,
) -> list[Path]:
    """Write ``tree`` into ``folder`` as described in the module docstring; returns the files written.

    ``verify(stage)`` runs on the staged files before they are moved in, while the :class:`Deferred` ones are
    still being written; whatever it raises leaves the output folder untouched.
    """
    folder = Path(folder)
    kept = {p.resolve() for p in keep}
    for name, sub in tree.items():  # sub-folders first: their message names the foreign file itself
        if isinstance(sub, Mapping):
            check_writable(folder / name, force=force)
    check_writable(folder, keep=kept, force=force)
    parent = folder.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX + folder.name + "-", dir=parent))
    except OSError as exc:
        raise OutputError(f"{folder}: cannot create the output folder ({exc.strerror})") from None
    mode_dir = 0o777 & ~_umask()
    helper: _Helper | None = None
    try:
        checked: list[Job] = []
        deferred: list[Job] = []
        try:
            os.chmod(stage, mode_dir)
            _jobs(stage, tree, mode_dir, checked, deferred)
            checked.sort(key=lambda job: job[0].name != MANIFEST)  # the longest first (it is not last to start)
            helper = _Helper(folder, checked, deferred) if deferred and check_fork.ENABLED else None
            if helper is not None and helper.forked:
                helper.checked_files()
            else:
                helper = None  # without fork: all of it here, the Deferred files after verify
                _run(checked)
        except OSError as exc:
            raise OutputError(f"{folder}: writing the mission files failed ({exc}); nothing was changed") from exc
        if verify is not None:
            verify(stage)
        if helper is not None:
            helper.join()  # the Deferred files are in
        else:
            try:
                _run(deferred)
            except Exception as exc:  # as the child's failure would be: one line
                line = failure_line(exc)
                raise OutputError(f"{folder}: writing the mission files failed ({line}); nothing was changed") from exc
        try:
            return _commit(stage, folder, tree, keep=kept)
        except OSError as exc:
            raise OutputError(f"{folder}: moving the new mission files in failed ({exc})") from exc
    finally:
        if helper is not None:
            helper.stop()
        shutil.rmtree(stage, ignore_errors=True)
