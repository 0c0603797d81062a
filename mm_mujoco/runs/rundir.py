"""Run folders as transactions, and the one atomic file write.

Rules (public; the README states them too):

* **One run per folder at a time.** A run takes an exclusive lock on its output folder ``D``
  (``flock`` on the hidden sibling ``.D.lock``, released by the kernel when the process dies); a
  second run into ``D`` is refused: "D is in use by another run (pid N)".
* **Staged, then published whole.** Every file is written into a private sibling folder
  ``.D.staging-<pid>-<random>``; only when the run has ended with a recorded outcome does the
  staging folder replace ``D`` (an atomic exchange where the file system offers one,
  ``renameat2(RENAME_EXCHANGE)``, else two renames). A folder therefore always holds exactly one
  run: a rerun replaces it whole, and a failed or interrupted rerun leaves it untouched.
* **Refusals.** ``D`` that is an existing file, a non-empty folder that is not a run folder (no
  ``scenario.yaml`` and ``summary.json``; a comparison's: ``scenario.yaml`` and ``fidelity.json``;
  a batch's: ``batch.json``), a folder that is not writable, or a name too long for its hidden
  siblings (at most :func:`max_folder_name` bytes) is refused before anything is written.
* **In place.** A batch folder is resumed, not replaced: its transaction (``in_place=True``) takes
  the same lock and makes the same refusals, then works in ``D`` itself.
* **No partial file under a final name.** :func:`atomic_file` writes to a hidden temporary beside the
  target and renames it into place after an fsync; every exit path (exception, Ctrl-C, SIGTERM turned
  into an exception by the CLI) removes the temporary, and a transaction that does not commit removes
  its staging folder and any parent folders it created. A process killed with SIGKILL leaves its
  staging folder behind; the next run into ``D`` removes it under the lock.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType

from mm_mujoco.errors import RunDirError

RUN_MARKERS = ("scenario.yaml", "summary.json")  # a folder holding both is a run folder
COMPARE_MARKERS = ("scenario.yaml", "fidelity.json")  # ... a comparison folder (mm-mujoco compare)
BATCH_MARKERS = ("batch.json",)  # ... a batch folder (mm-mujoco batch)
STAGING = ".staging-"  # in the name of every staging folder (``.D.staging-<pid>-<random>``)
# what the hidden staging sibling adds to a folder's name: "." + STAGING + pid (<= 7 digits) + "-" + 6
_STAGING_EXTRA = 1 + len(STAGING) + 7 + 1 + 6
_TMP_EXTRA = 1 + len(".tmp-") + 8  # temporary_name: "." + name + ".tmp-" + 8 hex + suffix
_RENAME_EXCHANGE = 2  # linux/fs.h
_AT_FDCWD = -100


# ---------------------------------------------------------------------------------------------
# atomic files
# ---------------------------------------------------------------------------------------------


def temporary_name(path: Path) -> Path:
    """A hidden, unique temporary beside ``path`` that keeps its suffix (writers infer formats);
    the name is shortened where the whole would not fit the file system's name limit."""
    room = _name_max(path.parent) - _TMP_EXTRA - len(os.fsencode(path.suffix))
    return path.with_name(f".{_cut(path.name, room)}.tmp-{uuid.uuid4().hex[:8]}{path.suffix}")


def _name_max(folder: Path) -> int:
    """The longest file name (bytes) the file system of ``folder`` (or its nearest existing
    parent) takes; 255 where it cannot say."""
    existing = next((p for p in (folder, *folder.parents) if p.exists()), folder)
    try:
        return int(os.pathconf(existing, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def _cut(name: str, room: int) -> str:
    """``name`` shortened (whole characters) to at most ``room`` bytes."""
    while len(os.fsencode(name)) > max(room, 0):
        name = name[:-1]
    return name


def max_folder_name(parent: Path) -> int:
    """The longest output folder name (bytes) in ``parent``: its staging sibling must fit too."""
    return _name_max(parent) - _STAGING_EXTRA


@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path`` (after an fsync).

    On any exception (KeyboardInterrupt included) the temporary is removed and ``path`` is left as
    it was: a reader never sees a partial file under the final name.
    """
    path = Path(path)
    tmp = temporary_name(path)
    try:
        yield tmp
        _fsync_path(tmp)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write text (UTF-8) or bytes to ``path`` atomically."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_file(path) as tmp:
        tmp.write_bytes(raw)
    return Path(path)


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a directory be fsynced
        _fsync_path(path)


# ---------------------------------------------------------------------------------------------
# the lock
# ---------------------------------------------------------------------------------------------


def _holder(fd: int) -> str:
    with contextlib.suppress(OSError, ValueError):
        text = os.pread(fd, 32, 0).decode().strip()
        if text:
            return f"pid {int(text)}"
    return "pid unknown"


class _Lock:
    """An exclusive, non-blocking ``flock`` on a lock file that the holder removes on release."""

    def __init__(self, path: Path, what: str | Path, by: str = "run") -> None:
        self.path = path
        self.by = by
        self.fd = self._acquire(what)

    def _acquire(self, what: str | Path) -> int:
        import fcntl

        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fd)
                os.close(fd)
                raise RunDirError(f"{what} is in use by another {self.by} ({holder})") from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
                return fd
            os.close(fd)  # the holder removed the file between our open and flock: take the new one

    def release(self) -> None:
        if self.fd < 0:
            return
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()  # while still held: a waiter re-checks the inode (see _acquire)
        os.close(self.fd)
        self.fd = -1


@contextlib.contextmanager
def exclusive(lock_path: Path, what: str | Path, by: str = "run") -> Iterator[None]:
    """Hold the lock file ``lock_path`` for the block (RunDirError naming the holder if taken);
    the file is removed when the block ends."""
    lock = _Lock(lock_path, what, by)
    try:
        yield
    finally:
        lock.release()


def remove_leftovers(parent: Path, name: str = "*") -> None:
    """Remove what killed runs (SIGKILL) left beside their folders in ``parent``: staging folders,
    folders set aside mid-commit, and lock files no live process holds. ``name``: one folder's."""
    import fcntl

    for path in parent.glob(f".{name}.staging-*"):
        shutil.rmtree(path, ignore_errors=True)
    for path in parent.glob(f".{name}.lock"):
        with contextlib.suppress(OSError):
            fd = os.open(path, os.O_RDWR)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # held by a live run: OSError, kept
                path.unlink()
            finally:
                os.close(fd)


# ---------------------------------------------------------------------------------------------
# the transaction
# ---------------------------------------------------------------------------------------------


def is_run_dir(path: Path, markers: tuple[str, ...] = RUN_MARKERS) -> bool:
    """Whether ``path`` is a folder a run wrote (it holds scenario.yaml and summary.json; a
    comparison: :data:`COMPARE_MARKERS`)."""
    return all((path / name).is_file() for name in markers)


def published_name(folder: Path) -> str:
    """The name ``folder`` is published under: ``D`` for its staging folder ``.D.staging-…``."""
    name = folder.name
    if name.startswith(".") and STAGING in name:
        return name[1 : name.rindex(STAGING)]
    return name


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2); False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


class RunDir:
    """A transaction on the run folder ``final``: lock, stage, then publish whole or not at all.

    Usage::

        with RunDir(out) as run_dir:
            write files under run_dir.stage
            run_dir.commit()        # only once the run has a recorded outcome

    Leaving the block without :meth:`commit` (an exception, an interrupt) discards the staging
    folder and leaves ``final`` as it was. ``update=True`` starts the stage as a hard-linked copy
    of the existing run (for verbs that add files to a finished run); writers must then replace
    files (as :func:`atomic_file` does), never write into one in place. ``markers`` are the files
    that make an existing folder one this transaction may replace (:data:`RUN_MARKERS`, or
    :data:`COMPARE_MARKERS` for a comparison), ``kind`` its name in the refusal.

    ``in_place=True`` (a batch, resumed in its folder): the same lock and refusals, then no
    staging: :attr:`stage` is ``final`` itself (created if absent), and :meth:`commit` only marks
    the work done. ``ignore``: names that do not make a folder non-empty (the command's own lock
    file), ``by`` names the holder in the in-use refusal.

    Raises:
        RunDirError: ``final`` is in use, an existing file, a non-empty non-run folder, not
            writable, or named too long (before anything is written).
    """

    def __init__(
        self,
        final: str | Path,
        *,
        update: bool = False,
        markers: tuple[str, ...] = RUN_MARKERS,
        kind: str = "run folder",
        in_place: bool = False,
        ignore: tuple[str, ...] = (),
        by: str = "run",
    ) -> None:
        self.final = Path(os.path.realpath(final))
        self.shown = Path(final)
        self.update, self.in_place = update, in_place
        self.markers, self.kind, self.ignore, self.by = markers, kind, ignore, by
        self.stage = self.final
        self._lock: _Lock | None = None
        self._created: list[Path] = []
        self.committed = False

    @property
    def _prefix(self) -> str:
        return f".{self.final.name}."

    def __enter__(self) -> RunDir:
        self._check_name()
        self._check_parent()
        self._make_parents()
        try:
            self._lock = _Lock(self.final.parent / f"{self._prefix}lock", self.shown, self.by)
            self._check_target()
            self._recover()
            if self.in_place:
                self._make_final()
                return self
            self.stage = (
                self.final.parent / f".{self.final.name}{STAGING}{os.getpid()}-{uuid.uuid4().hex[:6]}"
            )
            if self.update:
                shutil.copytree(self.final, self.stage, copy_function=os.link)
            else:
                self.stage.mkdir()
        except BaseException:
            self._rollback()
            raise
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._rollback()

    def path(self, name: str) -> Path:
        """Where to write ``name`` of the run (inside the staging folder)."""
        return self.stage / name

    def commit(self) -> Path:
        """Publish the staging folder as ``final`` (replacing the previous run whole)."""
        if self.committed:
            return self.final
        if self.in_place:
            self.committed = True
            return self.final
        if self.final.exists():
            if _exchange(self.stage, self.final):
                old = self.stage
            else:
                old = self.final.parent / f"{self._prefix}old-{uuid.uuid4().hex[:6]}"
                os.rename(self.final, old)
                os.rename(self.stage, self.final)  # a crash between the renames: see _recover
            self.stage = old
        else:
            os.rename(self.stage, self.final)
        self.committed = True
        _fsync_dir(self.final.parent)
        return self.final

    # ---- checks and clean-up --------------------------------------------------------------

    def _check_name(self) -> None:
        size, limit = len(os.fsencode(self.final.name)), max_folder_name(self.final.parent)
        if size > limit:
            raise RunDirError(
                f"{self.shown}: the folder name is {size} bytes long; at most {limit} here (the hidden "
                f"staging folder and lock file named after it, beside it, must fit the name limit too)"
            )

    def _check_parent(self) -> None:
        parent = next((p for p in self.final.parents if p.exists()), None)
        if parent is None or not parent.is_dir():
            raise RunDirError(f"{self.shown}: a parent path is an existing file, not a folder")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise RunDirError(
                f"{self.shown}: {parent} is not writable (the lock file and staging folder "
                "go beside the folder)"
            )

    def _check_target(self) -> None:
        """Under the lock: ``final`` must be absent, empty or a run folder, and writable."""
        final, shown = self.final, self.shown
        if final.exists() and not final.is_dir():
            raise RunDirError(f"{shown}: is an existing file, not a run folder")
        if not final.is_dir():
            if self.update:
                raise RunDirError(f"{shown}: no such {self.kind}")
            return
        if not os.access(final, os.W_OK | os.X_OK):
            raise RunDirError(f"{shown}: the output folder is not writable")
        if any(p.name not in self.ignore for p in final.iterdir()) and not is_run_dir(final, self.markers):
            raise RunDirError(
                f"{shown}: not empty and not a {self.kind} (no {' and '.join(self.markers)}); "
                "choose a new or empty folder"
            )

    def _make_parents(self) -> None:
        missing = [p for p in reversed(self.final.parents) if not p.exists()]
        for folder in missing:
            try:
                folder.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                self._rollback()
                raise RunDirError(f"{self.shown}: cannot create {folder} ({exc.strerror})") from None
            self._created.append(folder)

    def _make_final(self) -> None:
        """In place: ``final`` itself (removed again on rollback while still empty)."""
        try:
            self.final.mkdir()
        except FileExistsError:
            return
        except OSError as exc:
            raise RunDirError(f"{self.shown}: cannot create the folder ({exc.strerror})") from None
        self._created.append(self.final)

    def _recover(self) -> None:
        """Under the lock: restore a run left aside by a crash mid-commit, drop stale stages."""
        parent = self.final.parent
        old = sorted(parent.glob(f"{self._prefix}old-*"))
        if old and not self.final.exists():
            os.rename(old.pop(), self.final)
        for leftover in old:
            shutil.rmtree(leftover, ignore_errors=True)
        remove_leftovers(parent, self.final.name)  # under our lock: any stage of this folder is stale

    def _rollback(self) -> None:
        if self.stage != self.final:
            shutil.rmtree(self.stage, ignore_errors=True)
            self.stage = self.final
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        if not self.committed:
            for folder in reversed(self._created):
                with contextlib.suppress(OSError):
                    folder.rmdir()  # only if still empty
        self._created = []


__all__ = [
    "BATCH_MARKERS",
    "COMPARE_MARKERS",
    "RUN_MARKERS",
    "STAGING",
    "RunDir",
    "atomic_file",
    "exclusive",
    "is_run_dir",
    "max_folder_name",
    "published_name",
    "remove_leftovers",
    "temporary_name",
    "write_atomic",
]
