"""The one place where numba is configured for the package.

Every equation function of the model and of the control laws is decorated
with :func:`njit`; the python-control blocks call the compiled functions and
the compiled simulator inlines them into one fused right-hand side.  C
callbacks (``numba.cfunc``) are made with :func:`cfunc`.

Compilation is lazy: a function is compiled (or loaded from the on-disk
cache) the first time it is called, never at import, so ``import erectctl``
and ``erectctl --help`` compile nothing.  :func:`njit` therefore refuses
explicit signatures (numba compiles those at decoration time).

Where compiled code is kept
---------------------------
numba's own choice (``cache=True``) is the ``__pycache__`` folder beside the
source when it is writable, else ``~/.cache/numba``, else it raises
``RuntimeError: cannot cache function ...: no locator available``.  It
never *reads* a ``__pycache__`` it cannot write, so a cache prepared at
install time in a read-only installation would be ignored.  This module
attaches its own cache to each function instead (:class:`_LayeredCache`,
built from numba's per-folder ``FunctionCache``: numba's file format, keys
and serialisation, only the folders are chosen here), per source folder
(:func:`cache_dirs`):

1. ``NUMBA_CACHE_DIR`` set (numba's variable) and writable: that folder
   only, read and written, as numba does (the tests use it for isolation);
2. otherwise compiled code is **read** from the ``__pycache__`` beside the
   source whenever its files are readable (a cache prepared at install by
   ``erectctl precompile``, or by the first run of a user who could write
   there), then from the folders below; new compilations are **written** to
   the first writable of: that ``__pycache__``; ``$XDG_CACHE_HOME/erectctl``
   (default ``~/.cache/erectctl``); the private ``$TMPDIR/erectctl-<uid>``
   (default the system temporary folder; created 0700 and used only if it is
   a folder owned by this user and shut to others, since the cache files are
   pickles: :func:`private_temp_dir`); the last two below a folder named by
   the package version and numba's name of the source folder
   (``<folder>_<sha1 of its path>``);
3. nothing writable: the code is compiled in the process only, and one line
   on stderr (starting with :data:`NOTE_PREFIX`) says so, once per process.

Loading writes nothing: a folder is probed (created, a temporary file
written) only when something must be saved, so a run served entirely by a
prepared cache leaves no trace.  A function numba cannot cache at all (one
typed at an interactive prompt or in ``python -c``, whose source is no file)
is compiled without a cache, as are notebook cells and zipped sources where
numba's own locators find no place.

A cache entry is valid for the content of its source file (SHA-256, as
numba >= 0.68 does; older numba used the file's mtime, which a copy or a
``pip install`` does not keep), the function's bytecode, the numba version
and the CPU.  Any failure of the cache machinery (unreadable or corrupt
files, a change of numba's internals) costs a compilation, never an error.

Layer: base (the standard library and numba only).
"""

import functools
import hashlib
import inspect
import os
import stat
import sys
import tempfile
import threading
import weakref
from typing import Any

import numba

from ._compat import check_numba
from ._version import __version__

check_numba()

__all__ = ["njit", "cfunc", "dispatchers", "cfuncs", "cache_dirs", "is_cached", "can_save",
           "private_temp_dir", "NOTE_PREFIX"]

_OPTIONS = {"fastmath": False, "error_model": "numpy"}

#: Start of the one-line note on stderr when compiled code cannot be kept.
NOTE_PREFIX = "erectctl: note:"

#: Every live cached dispatcher made by :func:`njit` (weak: closures come and go).
_DISPATCHERS: weakref.WeakSet[Any] = weakref.WeakSet()
#: Every live cached C callback made by :func:`cfunc`.
_CFUNCS: weakref.WeakSet[Any] = weakref.WeakSet()


# the dispatcher is numba's (an untyped library), the decorator form returns a decorator
def njit(*args: object, **kwargs: object) -> Any:
    """``numba.njit`` with the package's defaults (no fastmath) and its on-disk cache.

    Used bare (``@njit``) or with extra numba options (``@njit(inline="always")``);
    ``cache=False`` leaves the function uncached.  Signatures are refused:
    numba would compile them at import.
    """
    if len(args) == 1 and callable(args[0]) and not kwargs:
        return _jit(args[0], {})
    if args:
        raise TypeError("erectctl._jit.njit takes no signature: functions compile lazily "
                        "on first call (use dispatcher.compile(sig) where a signature "
                        "must be fixed)")
    return functools.partial(_jit, options=kwargs)


def _jit(func, options):
    options = dict(_OPTIONS, **options)
    cache = options.pop("cache", True)
    disp = numba.njit(**options)(func)
    # (no py_func under NUMBA_DISABLE_JIT: numba returns the function itself)
    if cache and hasattr(disp, "py_func") and _attach_cache(disp, disp.py_func):
        _DISPATCHERS.add(disp)
    return disp


def cfunc(sig, cache=True, **options):
    """``numba.cfunc(sig, cache=...)`` with the package's defaults and its on-disk cache.

    Compiles (or loads) when applied, like ``numba.cfunc``; apply it where
    the callback is first needed, not at module level.  ``numba.cfunc(...,
    cache=True)`` itself would use numba's folders (see the module notes).
    """
    def wrap(func):
        from numba.core import sigutils
        from numba.core.ccallback import CFunc
        opts = dict(_OPTIONS, **options)
        local_types = dict(opts.pop("locals", {}))
        res = CFunc(func, sigutils.normalize_signature(sig), locals=local_types, options=opts)
        if cache and _attach_cache(res, func):
            _CFUNCS.add(res)
        res.compile()
        return res
    return wrap


def dispatchers():
    """The live cached dispatchers made by :func:`njit` (a new list, in no order)."""
    return list(_DISPATCHERS)


def cfuncs():
    """The live cached C callbacks made by :func:`cfunc` (a new list, in no order)."""
    return list(_CFUNCS)


# ----------------------------------------------------------------------------
# attaching the cache
# ----------------------------------------------------------------------------
def _attach_cache(obj, py_func):
    """Give ``obj`` (a dispatcher or a CFunc) the package's cache; True if it has one.

    Functions without a regular source file (a notebook cell, a zip), and
    every function when the user named numba locators
    (``NUMBA_CACHE_LOCATOR_CLASSES``), get numba's own caching, and none
    where numba finds no place for it ("no locator available": a prompt,
    ``python -c``).
    """
    try:
        from numba.core import caching
        source = inspect.getfile(py_func)
        if (os.path.isfile(source) and not getattr(numba.config, "CACHE_LOCATOR_CLASSES", "")
                and hasattr(obj, "_cache") and hasattr(caching, "FunctionCache")
                and hasattr(caching, "CompileResultCacheImpl")):
            obj._cache = _LayeredCache(py_func, os.path.dirname(os.path.abspath(source)))
            return True
    except Exception:       # numba internals changed: try numba's own below
        pass
    try:
        from numba.core.caching import FunctionCache
        obj._cache = FunctionCache(py_func)
        return True
    except Exception:       # "no locator available": compiled without a cache
        return False


_NOTE_LOCK = threading.Lock()
_NOTED: list[str] = []


def _note(message):
    """Print ``message`` as one line on stderr, the first time only."""
    with _NOTE_LOCK:
        if _NOTED:
            return
        _NOTED.append(message)
    try:
        print(f"{NOTE_PREFIX} {message}", file=sys.stderr, flush=True)
    except Exception:
        pass


_NOWHERE = ("no writable folder for compiled code (package __pycache__, "
            "$XDG_CACHE_HOME or ~/.cache, $TMPDIR): compiling without a disk cache "
            "(set NUMBA_CACHE_DIR to a writable folder to keep it)")


class _LayeredCache:
    """numba's cache interface over the folders of :func:`cache_dirs`.

    The dispatcher calls ``load_overload(sig, target_context)`` before
    compiling and ``save_overload(sig, compile_result)`` after; both are
    answered by numba's own :class:`numba.core.caching.FunctionCache` (index
    and data files, keys, serialisation), one per folder, made on first use.
    Loading tries the read folders that exist at that moment, in order
    (so that code another process or another function of this one kept
    since is found), and writes nothing; the folder for saving is chosen
    (probed) at the first save of any function of the same source folder.
    """

    _UNSET = object()

    def __init__(self, py_func, source_dir):
        self._py_func = py_func
        self._source_dir = source_dir
        self._layers = {}            # folder -> FunctionCache (None if unusable)
        self._writer = self._UNSET   # FunctionCache new entries go to, or None
        self._enabled = True
        self._lock = threading.RLock()

    def _layer(self, path):
        with self._lock:
            if path not in self._layers:
                try:
                    self._layers[path] = _function_cache_class(path)(self._py_func)
                except Exception as exc:     # numba internals changed
                    _note(f"numba's cache machinery is not usable here "
                          f"({type(exc).__name__}: {' '.join(str(exc).split())}): "
                          f"compiling without a disk cache")
                    self._layers[path] = None
            return self._layers[path]

    def _loaders(self):
        """The caches of the read folders, in order."""
        made = (self._layer(path) for path in _read_dirs(self._source_dir))
        return [layer for layer in made if layer is not None]

    def _get_writer(self):
        with self._lock:
            if self._writer is self._UNSET:
                path = _write_dir(self._source_dir)
                self._writer = None if path is None else self._layer(path)
                if self._writer is None:
                    _note(_NOWHERE)
            return self._writer

    # -- the interface numba's dispatcher and CFunc use --------------------------
    @property
    def cache_path(self):
        """The write folder once chosen, else the first read folder (probes nothing)."""
        writer = self._writer
        if writer is not self._UNSET and writer is not None:
            return writer.cache_path
        readers = self._loaders()
        return readers[0].cache_path if readers else None

    def load_overload(self, sig, target_context):
        if not self._enabled:
            return None
        for layer in self._loaders():
            try:
                data = layer.load_overload(sig, target_context)
            except Exception:            # unreadable, corrupt, incompatible
                data = None
            if data is not None:
                return data
        return None

    def save_overload(self, sig, data):
        if not self._enabled:
            return
        writer = self._get_writer()
        if writer is None:
            return
        try:
            writer.save_overload(sig, data)
        except Exception as exc:         # e.g. disk full, permissions changed
            _note(f"cannot write compiled code to {writer.cache_path} "
                  f"({type(exc).__name__}): compiling without a disk cache")
            with self._lock:
                self._writer = None

    def enable(self):
        self._enabled = True

    def disable(self):
        self._enabled = False

    def flush(self):
        writer = self._get_writer()
        if writer is not None:
            writer.flush()

    # -- queries ---------------------------------------------------------------
    def can_save(self):
        """True when new entries can be kept (chooses the write folder)."""
        return self._get_writer() is not None

    def contains(self, sig, codegen):
        """True when a folder's index lists ``sig`` (numba internals; False on doubt)."""
        for layer in self._loaders():
            try:
                if layer._index_key(sig, codegen) in layer._cache_file._load_index():
                    return True
            except Exception:
                pass
        return False


@functools.lru_cache(maxsize=None)
def _function_cache_class(cache_path):
    """numba's ``FunctionCache`` with its files in ``cache_path``.

    numba picks a folder by trying the locator classes of its ``CacheImpl``;
    this one has a single locator, fixed to ``cache_path``, which probes and
    creates nothing when the cache is made (:func:`_write_dir` probes the
    folder before anything is saved) and stamps the source by its content.
    The file names are numba's (``<module>.<qualname>-<line>.py<XY>.nbi``),
    so a folder numba >= 0.68 filled itself is read as well.
    """
    from numba.core import caching
    base = getattr(caching, "_CacheLocator", object)
    impl = getattr(caching, "CompileResultCacheImpl")

    class Locator(base):
        def __init__(self, py_func, py_file):
            self._py_func = py_func
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno

        def ensure_cache_path(self):        # before each save
            os.makedirs(cache_path, exist_ok=True)

        def get_cache_path(self):
            return cache_path

        def get_source_stamp(self):
            return _source_stamp(self._py_file)

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            return cls(py_func, py_file)

    class Impl(impl):
        _locator_classes = [Locator]

    class Cache(caching.FunctionCache):
        _impl_class = Impl

    return Cache


@functools.lru_cache(maxsize=None)
def _hash_file(path, mtime_ns, size):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).digest()


def _source_stamp(path):
    """SHA-256 of the source file (the stamp numba >= 0.68 writes), memoised per stat."""
    st = os.stat(path)
    return _hash_file(path, st.st_mtime_ns, st.st_size)


# ----------------------------------------------------------------------------
# choosing the folders
# ----------------------------------------------------------------------------
def _subpath(source_dir):
    """numba's name for a source folder inside a cache root: ``<name>_<sha1 of path>``."""
    digest = hashlib.sha1(source_dir.encode()).hexdigest()
    return f"{os.path.basename(source_dir)}_{digest}"


def _writable(path):
    """Create ``path`` if needed and check that a file can be written there."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def _private_root(parent, name, create):
    """``parent/name`` if it is a real folder owned by us and shut to others.

    With ``create``, it is made first (0700) where missing.  The cache files
    are pickles: a folder another user could write to must not be read.
    """
    path = os.path.join(parent, name)
    if create:
        try:
            os.mkdir(path, 0o700)
        except FileExistsError:
            pass
        except OSError:
            return None
    try:
        st = os.lstat(path)
    except OSError:
        return None
    if (not stat.S_ISDIR(st.st_mode) or st.st_uid != os.geteuid()
            or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)):
        return None
    return path


def _temp_parent():
    tmp = os.environ.get("TMPDIR") or tempfile.gettempdir()
    return tmp if os.path.isabs(tmp) else None


def private_temp_dir(*parts, create=True):
    """The private folder ``$TMPDIR/erectctl-<uid>/<parts...>``, or None.

    ``$TMPDIR`` defaults to the system temporary folder.  The root
    ``erectctl-<uid>`` is made 0700 where missing and used only if it is a
    real folder owned by this user that no one else can write; with
    ``create`` the folders below it are made as well (0700).  None when it
    cannot be made or fails these checks.
    """
    parent = _temp_parent()
    if parent is None:
        return None
    root = _private_root(parent, f"erectctl-{os.geteuid()}", create)
    if root is None:
        return None
    path = os.path.join(root, *parts)
    if create:
        try:
            os.makedirs(path, mode=0o700, exist_ok=True)
        except OSError:
            return None
    return path if os.path.isdir(path) else None


def _user_roots(create):
    """Cache roots besides the package folder, in order of preference (lazily).

    ``$XDG_CACHE_HOME/erectctl`` (default ``~/.cache/erectctl``), then the
    private ``erectctl-<uid>`` in ``$TMPDIR`` (:func:`private_temp_dir`),
    made only when reached with ``create``.
    """
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    home = xdg if os.path.isabs(xdg) else os.path.join(os.path.expanduser("~"), ".cache")
    if os.path.isabs(home):
        yield os.path.join(home, "erectctl")
    parent = _temp_parent()
    if parent is not None:
        private = _private_root(parent, f"erectctl-{os.geteuid()}", create)
        if private is not None:
            yield private


def _candidates(source_dir, create=False):
    """Cache folders of the sources in ``source_dir``, in order of preference (lazily).

    ``NUMBA_CACHE_DIR`` (if set), the ``__pycache__`` beside the sources,
    then the roots of :func:`_user_roots`, each below a folder named by the
    package version and numba's name of the source folder.
    """
    source_dir = os.path.abspath(source_dir)
    sub = _subpath(source_dir)
    if numba.config.CACHE_DIR:
        yield os.path.join(numba.config.CACHE_DIR, sub)
    yield os.path.join(source_dir, "__pycache__")
    for root in _user_roots(create):
        yield os.path.join(root, __version__, sub)


_WRITE_DIRS: dict[str, str | None] = {}
_WRITE_LOCK = threading.Lock()


def _write_dir(source_dir):
    """The first writable of :func:`_candidates` (probed, created), or None; once per folder."""
    with _WRITE_LOCK:
        if source_dir not in _WRITE_DIRS:
            _WRITE_DIRS[source_dir] = next(
                (path for path in _candidates(source_dir, create=True) if _writable(path)), None)
        return _WRITE_DIRS[source_dir]


def _read_dirs(source_dir):
    """The folders compiled code is loaded from, in order (nothing is written).

    With ``NUMBA_CACHE_DIR`` set and writable, that folder alone (numba's
    meaning of the variable, relied on to isolate runs); otherwise every
    candidate folder that exists now, the package's ``__pycache__`` first.
    """
    paths = list(_candidates(source_dir))
    if numba.config.CACHE_DIR and _write_dir(source_dir) == paths[0]:
        return (paths[0],)
    return tuple(p for p in paths if os.path.isdir(p))


def cache_dirs(source_dir):
    """``(read_dirs, write_dir)`` for the sources in ``source_dir`` (probes ``write_dir``)."""
    return _read_dirs(os.path.abspath(source_dir)), _write_dir(os.path.abspath(source_dir))


def is_cached(disp, sig):
    """True when the on-disk cache of ``disp`` holds ``sig`` (best effort, False on doubt)."""
    cache = getattr(disp, "_cache", None)
    if not isinstance(cache, _LayeredCache):
        return False
    try:
        return cache.contains(sig, disp.targetctx.codegen())
    except Exception:
        return False


def can_save(disp):
    """True when new compilations of ``disp`` (a dispatcher or CFunc) can be kept on disk."""
    cache = getattr(disp, "_cache", None)
    if isinstance(cache, _LayeredCache):
        return cache.can_save()
    return cache is not None and type(cache).__name__ != "NullCache"
