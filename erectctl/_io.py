"""Writing files so that a reader never sees a half-written one, or half of a set.

Every file the package writes goes through this module:

* :func:`atomic_write_bytes`, :func:`atomic_write_text`, :func:`save_figure`
  write one file: the content goes to a temporary file in the target's
  directory, is flushed and ``fsync``-ed, and :func:`os.replace` renames it
  over the target, which POSIX makes atomic.  A reader sees the old file or
  the new one, never a truncated one; on any exception (and on
  :class:`KeyboardInterrupt`) the temporary is removed and the old file
  stays as it was.
* :class:`OutputSet` writes a set of files that belong together (a report
  and its figures, an HTML/Markdown pair, the figures of a run): each file
  is staged as a temporary beside its target, and only when every file is
  staged and checked are they renamed into place.  On a failure or
  interrupt before that, all temporaries are removed and the old set is
  untouched.
* :func:`check_output_dir` checks, before any computation, that an output
  directory can be created or written and that none of the target names is
  taken by a directory, so that a run does not compute for minutes and
  then fail to write.
* :class:`FolderLock` makes one process the only writer of a folder while it
  runs (a lock file ``.erectctl-lock`` holding its pid, host, command and
  start time, locked with ``flock``): a second writer is refused with a
  :class:`FolderLockedError` naming the holder; the lock of a process that
  died is taken over (``flock`` locks end with their process).

Old set or new set, never a mix
-------------------------------
A sequence of renames is not atomic as a whole, so :meth:`OutputSet.commit`
makes the window in which the set is mixed harmless instead:

1. every file is staged completely (written, flushed, fsync-ed) and every
   target checked (its directory exists and is writable, the name is not a
   directory) before the first rename: all failures that can be foreseen
   happen while the old set is intact;
2. a *journal* ``.erectctl-commit-<token>.json`` naming each (temporary,
   target) pair is written atomically into the set's root; from then on the
   new set is complete on disk and the commit can always be finished;
3. the renames run with SIGINT and SIGTERM deferred (a Ctrl-C arriving then
   is delivered once the last rename is done), each existing target first
   hard-linked to a backup; if a rename fails anyway (a disk error, a target
   replaced by a directory in the meantime), the renamed files are put back
   from their backups and the old set is restored;
4. the journal and the backups are removed.

A process killed outright (SIGKILL, power loss) inside step 3 leaves the
journal behind; the next :class:`OutputSet` on the same root finishes the
renames it lists (:func:`recover`) before it does anything else, so the
directory ends as the new set.  Temporaries of a process killed while
staging (before step 2) are left as hidden ``.*.erectctl-tmp`` files and
removed by :func:`recover` once their process is gone.  The renames are
ordered as the files were staged; the package stages the index file of a
set (the Markdown or HTML that links the figures) last.

Layer: base (the standard library only).

Examples
--------
>>> import pathlib, tempfile
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> with OutputSet(d) as out:
...     _ = out.write_text("figures/a.txt", "A")
...     _ = out.write_text("index.md", "see figures/a.txt")
>>> sorted(p.name for p in d.rglob("*"))
['a.txt', 'figures', 'index.md']
"""

import contextlib
import datetime
import errno
import json
import math
import os
import pathlib
import secrets
import signal
import socket
import sys
import threading

from .errors import OutputError

__all__ = ["json_safe", "OutputSet", "atomic_write_bytes", "atomic_write_text", "save_figure",
           "check_output_dir", "recover", "remove_stale", "deferred_signals", "TEMP_SUFFIX",
           "JOURNAL_PREFIX", "FolderLock", "FolderLockedError", "LOCK_NAME"]

#: Suffix of every temporary file this module creates.
TEMP_SUFFIX = ".erectctl-tmp"
#: Prefix of the journal of a commit in progress.
JOURNAL_PREFIX = ".erectctl-commit-"
_BACKUP_SUFFIX = ".erectctl-bak"
#: Name of the lock file of :class:`FolderLock`.
LOCK_NAME = ".erectctl-lock"


# ---------------------------------------------------------------------------
# Checks
# ---------------------------------------------------------------------------

def _nearest_existing(path):
    """The path itself if it exists, else its nearest existing ancestor."""
    p = pathlib.Path(os.path.abspath(path))
    while not os.path.lexists(p):
        if p.parent == p:
            break
        p = p.parent
    return p


def _check_dir(directory, what):
    """Raise OutputError unless ``directory`` is a writable directory or can be created."""
    directory = pathlib.Path(directory)
    base = _nearest_existing(directory)
    if not base.is_dir():
        where = "is" if base == pathlib.Path(os.path.abspath(directory)) else f"has {base} which is"
        raise OutputError(f"{what} {directory}: {where} not a directory")
    exists = base == pathlib.Path(os.path.abspath(directory))
    if not os.access(base, os.W_OK | os.X_OK):
        reason = "is not writable" if exists else f"cannot be created ({base} is not writable)"
        raise OutputError(f"{what} {directory}: {reason}")
    failure = _probe_create(base, directory=not exists)
    if failure is not None:
        reason = (f"is not writable ({failure})" if exists
                  else f"cannot be created ({base}: {failure})")
        raise OutputError(f"{what} {directory}: {reason}")


def _probe_create(base, directory):
    """None if an entry (a folder if ``directory``, else a file) can be made in ``base``.

    :func:`os.access` answers from the permission bits, which root passes
    everywhere, also in ``/sys``, ``/proc`` or a read-only mount, where the
    creation fails: the probe makes and at once removes a temporary of this
    module's name, with SIGINT and SIGTERM held back in between
    (:func:`deferred_signals`; a leftover of a killed process is removed by
    :func:`remove_stale`).  Returns the reason (the system's message) otherwise.
    """
    probe = _temp_name(pathlib.Path(base) / "probe")
    with deferred_signals():            # a Ctrl-C between the two calls must not leave it
        try:
            if directory:
                os.mkdir(probe, 0o700)
                os.rmdir(probe)
            else:
                os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
                os.unlink(probe)
        except OSError as exc:
            return exc.strerror or type(exc).__name__
    return None


def check_output_dir(path, names=(), what="output directory"):
    """Check that files ``names`` can be written under directory ``path``, before any work.

    Nothing is left behind: writability is probed by creating and removing
    a temporary (a file in an existing directory, a folder in the nearest
    existing ancestor of a missing one), since the permission bits say
    nothing for root or on a read-only or virtual file system (``/sys``,
    ``/proc``).  The check passes when ``path`` is a writable
    directory, or does not exist and its nearest existing ancestor is a
    writable directory; and when no name of ``names`` (relative paths under
    ``path``, e.g. ``"figures/case1_tracking.png"``) is an existing
    directory, and the directories that would hold them are writable or
    creatable.

    Parameters
    ----------
    path : path-like
        The output directory.
    names : iterable of str or path-like
        File names relative to ``path``.
    what : str
        How the error message names ``path`` (e.g. ``"--out"``).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OutputError
        Naming the path and what is wrong with it.
    """
    path = pathlib.Path(path)
    _check_dir(path, what)
    for name in names:
        target = path / name
        if target.is_dir():
            raise OutputError(f"{what} {path}: {target} is a directory, not a file")
        if target.parent != path:
            _check_dir(target.parent, what)
    return path


# ---------------------------------------------------------------------------
# Signals
# ---------------------------------------------------------------------------

@contextlib.contextmanager
def deferred_signals(signums=(signal.SIGINT, signal.SIGTERM)):
    """Hold SIGINT and SIGTERM back while the block runs, then deliver them.

    Only the main thread can install signal handlers (and only it receives
    :class:`KeyboardInterrupt`); elsewhere the block simply runs.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received = []
    old = {}

    def hold(signum, _frame):
        received.append(signum)

    for signum in signums:
        try:
            old[signum] = signal.signal(signum, hold)
        except (ValueError, OSError):       # pragma: no cover - unusual platforms
            pass
    try:
        yield
    finally:
        for signum, handler in old.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(received):
            _deliver(signum, old.get(signum))


def _deliver(signum, handler):
    """Deliver a held signal to ``handler``: a Python handler is called here (for
    SIGINT's default, :class:`KeyboardInterrupt` is raised at once, not at some later
    check of the interpreter's signal flags), the system's default action is
    re-raised, an ignored signal stays ignored."""
    if callable(handler):
        handler(signum, None)
    elif handler != signal.SIG_IGN:
        signal.raise_signal(signum)


# ---------------------------------------------------------------------------
# Single files
# ---------------------------------------------------------------------------

def _temp_name(target):
    return target.with_name(f".{target.name}.{os.getpid()}-{secrets.token_hex(4)}{TEMP_SUFFIX}")


def _open_temp(target):
    """(path, fd) of a new temporary beside ``target``, mode 0666 minus the umask."""
    for _attempt in range(100):
        tmp = _temp_name(target)
        try:
            return tmp, os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:             # pragma: no cover - 32 random bits
            continue
    raise FileExistsError(errno.EEXIST, "cannot create a temporary file", str(target))


def _fsync_dir(directory):
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:                         # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(fd)
    except OSError:                         # pragma: no cover
        pass
    finally:
        os.close(fd)


def _unlink(path):
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


def _make_dirs(directory):
    """Create ``directory`` and its missing parents; return those created, deepest first."""
    directory = pathlib.Path(directory)
    missing = []
    p = directory
    while not os.path.lexists(p) and p.parent != p:
        missing.append(p)
        p = p.parent
    directory.mkdir(parents=True, exist_ok=True)
    return missing


def _remove_dirs(created):
    """Remove the directories of ``created`` (deepest first) that are still empty."""
    for d in created:
        with contextlib.suppress(OSError):
            os.rmdir(d)


def _stage(target, writer, created=None):
    """Write a temporary for ``target`` with ``writer(file object)``; return its path.

    The temporary is removed again if ``writer`` raises (anything, also
    KeyboardInterrupt).  Missing directories are created; ``created``
    (a list) collects them, so that an abort can remove them again.
    """
    target = pathlib.Path(target)
    if target.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a directory, not a file", str(target))
    new_dirs = _make_dirs(target.parent)
    if created is not None:
        created[:0] = new_dirs
    tmp, fd = _open_temp(target)
    try:
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        _unlink(tmp)
        if created is None:
            _remove_dirs(new_dirs)
        raise
    return tmp


def _bytes_writer(data):
    data = bytes(data)
    return lambda fh: fh.write(data)


def _figure_writer(fig, fmt, kwargs):
    def write(fh):
        fig.savefig(fh, format=fmt, **kwargs)
    return write


def _figure_format(path, kwargs):
    if "format" in kwargs:
        return kwargs.pop("format")
    suffix = pathlib.Path(path).suffix.lstrip(".").lower()
    return suffix or "png"


def _install(tmp, target, created=()):
    try:
        os.replace(tmp, target)
    except BaseException:
        _unlink(tmp)
        _remove_dirs(created)
        raise
    _fsync_dir(pathlib.Path(target).parent)


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` atomically (temporary in the same directory, fsync, rename).

    Missing parent directories are created.  Returns ``path`` as a
    :class:`pathlib.Path`.
    """
    path = pathlib.Path(path)
    _install(_stage(path, _bytes_writer(data)), path)
    return path


def atomic_write_text(path, text, encoding="utf-8"):
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode(encoding))


def save_figure(fig, path, **kwargs):
    """``fig.savefig(path, **kwargs)``, atomically.

    The format comes from ``kwargs["format"]`` or the suffix of ``path``
    (the temporary's own name does not end in it).  Returns ``path``.
    """
    path = pathlib.Path(path)
    fmt = _figure_format(path, kwargs)
    _install(_stage(path, _figure_writer(fig, fmt, kwargs)), path)
    return path


# ---------------------------------------------------------------------------
# Sets of files
# ---------------------------------------------------------------------------

def _pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def remove_stale(directory):
    """Remove the temporaries and backups in ``directory`` (not below) whose process is gone."""
    directory = pathlib.Path(directory)
    if not directory.is_dir():
        return
    for suffix in (TEMP_SUFFIX, _BACKUP_SUFFIX):
        for stale in directory.glob(".*" + suffix):
            parts = stale.name.rsplit(".", 2)
            pid = parts[-2].split("-")[0] if len(parts) == 3 else ""
            if pid.isdigit() and not _pid_alive(int(pid)):
                _unlink(stale)


def recover(root):
    """Finish the commits a killed process left in ``root`` and remove its debris.

    For each journal in ``root``: every temporary it lists that still
    exists is renamed onto its target (the journal is written only after
    the whole new set was staged, so this completes the new set), the
    backups are removed, then the journal.  Then temporaries and backups in
    ``root`` of processes that no longer run are removed
    (:func:`remove_stale`; directories below ``root`` are cleaned when an
    :class:`OutputSet` next writes into them).  Does nothing if ``root``
    does not exist.

    Returns
    -------
    int
        The number of journals rolled forward.
    """
    root = pathlib.Path(root)
    if not root.is_dir():
        return 0
    done = 0
    for journal in sorted(root.glob(JOURNAL_PREFIX + "*.json")):
        pid = journal.name[len(JOURNAL_PREFIX):].split("-")[0]
        if pid.isdigit() and int(pid) != os.getpid() and _pid_alive(int(pid)):
            continue                        # its process is still committing it
        try:
            entries = json.loads(journal.read_text(encoding="utf-8"))["files"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        for entry in entries:
            tmp, target = root / entry["temp"], root / entry["target"]
            with contextlib.suppress(FileNotFoundError):
                os.replace(tmp, target)
            if entry.get("backup"):
                _unlink(root / entry["backup"])
        _unlink(journal)
        done += 1
    remove_stale(root)
    return done


class OutputSet:
    """A set of files under one root directory, replaced all together or not at all.

    Use it as a context manager: files are staged with :meth:`write_bytes`,
    :meth:`write_text` or :meth:`save_figure`, and the set is committed when
    the block ends without an exception; any exception (also
    :class:`KeyboardInterrupt`) inside the block removes the temporaries and
    leaves every old file as it was.  See the module docstring for how the
    commit keeps "old set or new set".

    Parameters
    ----------
    root : path-like
        Directory of the set (created on commit if missing).  Every file of
        the set lies under it.

    Attributes
    ----------
    root : pathlib.Path
    paths : list of pathlib.Path
        The targets, in staging order (after the commit: the files written).
    """

    def __init__(self, root):
        self.root = pathlib.Path(root)
        self.paths = []
        self._temps = []
        self._created = []
        self._open = True
        self._seen = {self.root}
        recover(self.root)

    # -- staging ------------------------------------------------------------
    def _target(self, name):
        if not self._open:
            raise RuntimeError("this OutputSet is already committed or aborted")
        rel = pathlib.Path(name)
        if rel.is_absolute() or ".." in rel.parts:
            raise ValueError(f"{name!r} must be a relative path under {self.root}")
        target = self.root / rel
        if target in self.paths:
            raise ValueError(f"{target} is staged twice")
        return target

    def _add(self, target, writer):
        if target.parent not in self._seen:
            self._seen.add(target.parent)
            remove_stale(target.parent)
        tmp = _stage(target, writer, self._created)
        self._temps.append(tmp)
        self.paths.append(target)
        return target

    def write_bytes(self, name, data):
        """Stage ``data`` as the file ``root/name``; returns the target path."""
        return self._add(self._target(name), _bytes_writer(data))

    def write_text(self, name, text, encoding="utf-8"):
        """Stage ``text`` as the file ``root/name``; returns the target path."""
        return self._add(self._target(name), _bytes_writer(text.encode(encoding)))

    def save_figure(self, name, fig, **kwargs):
        """Stage ``fig.savefig(...)`` as ``root/name`` (format from ``kwargs`` or the suffix)."""
        target = self._target(name)
        fmt = _figure_format(target, kwargs)
        return self._add(target, _figure_writer(fig, fmt, kwargs))

    # -- commit / abort ------------------------------------------------------
    def abort(self):
        """Remove every temporary and the directories staging created; the old files
        stay as they were."""
        for tmp in self._temps:
            _unlink(tmp)
        self._temps = []
        _remove_dirs(sorted(self._created, key=lambda d: len(d.parts), reverse=True))
        self._created = []
        self._open = False

    def _verify(self):
        for tmp, target in zip(self._temps, self.paths):
            if not tmp.is_file():
                raise FileNotFoundError(errno.ENOENT, "staged file vanished", str(tmp))
            if target.is_dir():
                raise IsADirectoryError(errno.EISDIR, "is a directory, not a file",
                                        str(target))
            if not os.access(target.parent, os.W_OK | os.X_OK):
                raise PermissionError(errno.EACCES, "directory is not writable",
                                      str(target.parent))

    def _rel(self, path):
        return pathlib.Path(path).relative_to(self.root).as_posix()

    def commit(self):
        """Rename every staged file onto its target (see the module docstring).

        Returns
        -------
        list of pathlib.Path
            The files written.

        Raises
        ------
        OSError
            If a target cannot be replaced; the old set is then restored
            and the temporaries removed.
        """
        if not self._open:
            raise RuntimeError("this OutputSet is already committed or aborted")
        try:
            self._verify()
        except BaseException:
            self.abort()
            raise
        pairs = list(zip(self._temps, self.paths))
        if len(pairs) == 1:
            tmp, target = pairs[0]
            self._temps = []
            self._open = False
            with deferred_signals():
                _install(tmp, target, self._created)
            return list(self.paths)
        token = f"{os.getpid()}-{secrets.token_hex(4)}"
        backups = [target.with_name(f".{target.name}.{token}{_BACKUP_SUFFIX}")
                   if target.exists() else None for _tmp, target in pairs]
        journal = self.root / f"{JOURNAL_PREFIX}{token}.json"
        entries = [{"temp": self._rel(tmp), "target": self._rel(target),
                    "backup": self._rel(b) if b else None}
                   for (tmp, target), b in zip(pairs, backups)]
        try:
            atomic_write_text(journal, json.dumps({"files": entries}, indent=1))
        except BaseException:
            self.abort()
            raise
        self._open = False
        with deferred_signals():
            done = []
            try:
                for (tmp, target), backup in zip(pairs, backups):
                    existed = backup is not None
                    if existed:
                        try:
                            os.link(target, backup)
                        except OSError:
                            backup = None   # no hard links here: this one cannot be undone
                    done.append((target, backup, existed))
                    os.replace(tmp, target)
            except BaseException:
                self._rollback(done, pairs)
                _unlink(journal)
                _remove_dirs(sorted(self._created, key=lambda d: len(d.parts), reverse=True))
                raise
            for directory in dict.fromkeys(target.parent for _tmp, target in pairs):
                _fsync_dir(directory)
            for backup in backups:
                if backup is not None:
                    _unlink(backup)
            _unlink(journal)
            _fsync_dir(self.root)
        self._temps = []
        return list(self.paths)

    def _rollback(self, done, pairs):
        """Put back the targets renamed so far and remove the temporaries."""
        for target, backup, existed in reversed(done):
            with contextlib.suppress(OSError):
                if backup is not None:
                    os.replace(backup, target)
                    # rename() of two links to one file does nothing: the target
                    # was not replaced yet, and the backup is still there
                    _unlink(backup)
                elif not existed and target.is_file():
                    os.unlink(target)       # the old set had no such file
        for tmp, _target in pairs:
            _unlink(tmp)
        self._temps = []

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.commit()
        else:
            self.abort()
        return False


# ---------------------------------------------------------------------------
# One writer per folder
# ---------------------------------------------------------------------------

class FolderLockedError(OutputError):
    """The folder is being written by another process (named in the message).

    Attributes
    ----------
    holder : dict
        What the lock file says of its holder: ``pid``, ``host``, ``command``,
        ``started`` (any may be missing).
    """

    def __init__(self, message, holder):
        super().__init__(message)
        self.holder = holder


def _describe_holder(holder):
    return (f"pid {holder.get('pid', '?')} on host {holder.get('host', '?')}, started "
            f"{holder.get('started', '?')}, command {holder.get('command', '?')!r}")


def _read_holder(fd):
    try:
        data = os.pread(fd, 65536, 0)
        holder = json.loads(data.decode("utf-8")) if data.strip() else None
    except (OSError, ValueError):
        return None
    return holder if isinstance(holder, dict) else None


class FolderLock:
    """The one writer of a folder: ``with FolderLock(folder): ...``.

    :meth:`acquire` creates ``folder`` (and its missing parents) if needed,
    opens ``folder/.erectctl-lock`` and takes an exclusive, non-blocking
    ``flock`` on it, then writes its holder's pid, host, command and start
    time into it.  The lock ends with the process that holds it (also on
    SIGKILL): a lock file left by a process that died is taken over, and
    ``note`` says whose it was.  :meth:`release` removes the lock file
    and the folders :meth:`acquire` created if they are empty again.  Where
    ``flock`` is not available (or refused, e.g. on some network file
    systems), the lock file's pid is checked instead: a holder on this host
    whose pid no longer runs is stale; a holder on another host is never.

    Parameters
    ----------
    folder : path-like
    command : str, optional
        The holder's command line, for the message of a refused writer
        (default ``sys.argv``).

    Attributes
    ----------
    note : str or None
        After :meth:`acquire`: one line naming a stale holder taken over.
    """

    def __init__(self, folder, command=None):
        self.folder = pathlib.Path(folder)
        self.path = self.folder / LOCK_NAME
        self.command = command if command is not None else " ".join(sys.argv)
        self.note = None
        self._fd = None
        self._created = []

    def _open_locked(self):
        """(fd, True if flock holds it) of the lock file; FolderLockedError if held."""
        try:
            import fcntl
        except ImportError:                 # pragma: no cover - not POSIX
            fcntl = None
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            if fcntl is None:
                return fd, False
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_holder(fd) or {}
                os.close(fd)
                raise FolderLockedError(f"{self.folder} is being written by another process: "
                                        f"{_describe_holder(holder)}", holder) from None
            except OSError:                 # no flock here: the pid decides
                return fd, False
            # its holder may have removed the file between our open and our flock
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                return fd, True
            os.close(fd)

    def acquire(self):
        """Take the lock (see the class docstring); returns self.

        Raises
        ------
        FolderLockedError
            Another live process holds it (the message names its pid, host,
            command and start time).
        OSError
            The folder or the lock file cannot be created.
        """
        if self._fd is not None:
            raise RuntimeError(f"{self.path} is already held by this FolderLock")
        self._created = _make_dirs(self.folder)
        try:
            fd, flocked = self._open_locked()
        except BaseException:
            _remove_dirs(self._created)
            raise
        previous = _read_holder(fd)
        host = socket.gethostname()
        if previous and not flocked and previous.get("pid") != os.getpid():
            pid = previous.get("pid")
            alive = (previous.get("host") != host or not isinstance(pid, int)
                     or _pid_alive(pid))
            if alive:
                os.close(fd)
                _remove_dirs(self._created)
                raise FolderLockedError(f"{self.folder} is being written by another process: "
                                        f"{_describe_holder(previous)}", previous)
        if previous:
            self.note = (f"took over the lock of {self.folder} left by a process that "
                         f"ended without releasing it ({_describe_holder(previous)})")
        me = {"pid": os.getpid(), "host": host, "command": self.command,
              "started": datetime.datetime.now(datetime.UTC)
              .isoformat(timespec="seconds")}
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(me).encode("utf-8"), 0)
            os.fsync(fd)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return self

    def release(self):
        """Remove the lock file and end the lock (nothing happens if it is not held)."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        _unlink(self.path)
        os.close(fd)
        _remove_dirs(self._created)
        self._created = []

    def __enter__(self):
        return self.acquire()

    def __exit__(self, exc_type, exc, tb):
        self.release()
        return False


def json_safe(obj):
    """A JSON-safe copy of ``obj``: non-finite floats become None, numpy scalars Python ones.

    Dicts, lists and tuples are walked (tuples become lists).  Used for every
    ``--json`` output and ``as_dict()`` of the package, where inf or nan stand
    for "no crossover" or "infinite margin" and JSON has no such number.
    """
    import numpy as np
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj
