"""erectctl from a read-only installation, run by a user who can write nothing there.

A copy of the package is prepared with ``erectctl precompile`` by the
current user (root, as after ``pip install``), made read-only
(``chmod -R a-w``) and run as ``nobody`` through ``setpriv``:

* with ``HOME`` unwritable, the README's first command loads every compiled
  function from the prepared ``__pycache__`` folders (numba alone fails with
  "no locator available") and draws its figures without matplotlib's
  warning about ``MPLCONFIGDIR``;
* with a writable ``HOME`` it still loads them from there and writes no
  compiled code (numba alone would recompile into ``~/.cache/numba``);
* ``--help`` and argument errors compile and load nothing (that importing
  any module compiles nothing is checked by ``tests/test_architecture.py``);
* where a function is missing from the prepared cache (a second copy, the
  same minus ``dynamics.cylinder_offset``) and nothing is writable, it is
  compiled in the process with one note line on stderr; with a writable
  ``TMPDIR`` it goes to the private ``erectctl-<uid>`` folder there and the
  next run loads it.

"Compiled" and "loaded" are numba's own counters (``stats.cache_misses`` and
``cache_hits`` of every dispatcher made by :func:`erectctl._jit.njit`),
printed at exit by the wrapper :data:`_RUNNER` around ``python -m
erectctl``; "nothing written" is the absence of numba's cache files in every
folder the user could write.  No timings are asserted.

The prepared copy starts from the compiled code of this checkout where there
is some (the source files are identical, and numba keys its cache by their
content), so ``precompile`` only loads what the suite already compiled and
compiles the rest; the copy missing one function is made from the prepared
one, so nothing is compiled twice.

The runs as ``nobody`` are made once, two at a time, by the fixture ``runs``;
each test reads its own and checks it.

The tests that switch users are skipped where this process is not root, where
``setpriv`` is missing, or where ``nobody`` cannot start this interpreter with
numba.
"""

import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from helpers import REPO

from erectctl import _jit
from erectctl._version import __version__

NOBODY = 65534
#: The README's first command (its figures go to --out).
FIRST_COMMAND = ["simulate", "--case", "1", "--controller", "all"]
SHORT_RUN = ["simulate", "--case", "1", "--controller", "PID-CC", "--t-final", "1", "--json"]
#: The function left out of the second copy's cache (called from Python by every run).
MISSING = "dynamics.cylinder_offset-"
CACHE_SUFFIXES = (".nbi", ".nbc")

#: ``python -m erectctl ARGS`` that prints numba's cache counters at exit.
_RUNNER = """
import atexit, json, runpy, sys

def _stats():
    mod = sys.modules.get("erectctl._jit")
    used = [d for d in mod.dispatchers() if d.signatures] if mod else []
    print("STATS " + json.dumps({
        "compiled": sum(sum(d.stats.cache_misses.values()) for d in used),
        "loaded": sum(sum(d.stats.cache_hits.values()) for d in used)}), file=sys.stderr)

atexit.register(_stats)
sys.argv = ["erectctl"] + sys.argv[1:]
runpy.run_module("erectctl", run_name="__main__", alter_sys=True)
"""


def _env(root, home, tmpdir):
    """A clean environment: no NUMBA_CACHE_DIR, XDG_* or MPLCONFIGDIR; the copy first."""
    return {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LANG": "C.UTF-8",
            "HOME": str(home), "TMPDIR": str(tmpdir), "PYTHONPATH": str(root),
            "MPLBACKEND": "Agg"}


def _run(argv, root, home, tmpdir, cwd, user=None, timeout=900):
    """Run ``erectctl argv``; return (status, stdout, stderr lines without STATS, stats)."""
    prefix = [] if user is None else user
    proc = subprocess.run(prefix + [sys.executable, "-c", _RUNNER] + argv, cwd=cwd,
                          env=_env(root, home, tmpdir), capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)
    lines = proc.stderr.splitlines()
    stats = [json.loads(line[6:]) for line in lines if line.startswith("STATS ")]
    err = [line for line in lines if not line.startswith("STATS ")]
    return proc.returncode, proc.stdout, err, (stats[-1] if stats else None)


def _cache_files(*folders):
    """numba cache files below ``folders``."""
    return sorted(str(p) for f in folders if Path(f).exists() for p in Path(f).rglob("*")
                  if p.name.endswith(CACHE_SUFFIXES))


def _tree(folder):
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


def _chmod_tree(path, writable):
    for dirpath, _dirnames, filenames in os.walk(path):
        for name in [dirpath] + [os.path.join(dirpath, f) for f in filenames]:
            mode = os.lstat(name).st_mode
            os.chmod(name, (mode | 0o200) if writable else (mode & ~0o222))


def _seed(copy):
    """Copy this checkout's compiled code into ``copy`` (same sources, same cache keys)."""
    for folder in (REPO / "erectctl").rglob("__pycache__"):
        target = copy / folder.relative_to(REPO)
        for f in folder.iterdir():
            if f.name.endswith(CACHE_SUFFIXES):
                target.mkdir(parents=True, exist_ok=True)
                shutil.copy2(f, target / f.name)


@pytest.fixture(scope="module")
def nobody():
    """``setpriv`` prefix that runs a command as nobody, or skip."""
    setpriv = shutil.which("setpriv")
    if os.geteuid() != 0 or setpriv is None:
        pytest.skip("needs root and setpriv to run as another user")
    prefix = [setpriv, f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups"]
    probe = subprocess.run(prefix + [sys.executable, "-c", "import numba, numpy, scipy"],
                           cwd="/", capture_output=True, text=True, timeout=120,
                           env={"PATH": os.environ.get("PATH", ""), "HOME": "/"})
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["?"])[-1]
        pytest.skip(f"nobody cannot run {sys.executable} with numba: {last}")
    return prefix


@pytest.fixture(scope="module")
def install(nobody):
    """Two read-only copies (prepared; prepared minus one function) and the user folders."""
    base = Path(tempfile.mkdtemp(prefix="erectctl-ro-"))
    os.chmod(base, 0o755)                # nobody must reach the copies
    paths = {"base": base, "warm": base / "warm", "partial": base / "partial",
             "nohome": base / "nohome",                   # never created: unwritable HOME
             "rotmp": base / "rotmp"}                     # readable, not writable
    try:
        shutil.copytree(REPO / "erectctl", paths["warm"] / "erectctl",
                        ignore=shutil.ignore_patterns("__pycache__", ".ruff_cache"))
        _seed(paths["warm"])
        for name in ("rotmp", "roothome"):
            (base / name).mkdir()
        # prepare the cache as the installing user, then copy it without one function
        status, out, err, stats = _run(["precompile"], paths["warm"], base / "roothome",
                                       base / "rotmp", base)
        assert status == 0, err
        assert stats["compiled"] + stats["loaded"] > 0, stats
        assert _cache_files(paths["warm"] / "erectctl" / "simulation" / "__pycache__")
        shutil.copytree(paths["warm"], paths["partial"])
        removed = [p for p in (paths["partial"] / "erectctl").rglob(MISSING + "*")]
        assert removed, f"no cache file of {MISSING} in the prepared copy"
        for p in removed:
            p.unlink()
        for copy in ("warm", "partial"):
            _chmod_tree(paths[copy], writable=False)
        paths["trees"] = {c: _tree(paths[c]) for c in ("warm", "partial")}
        yield paths
    finally:
        _chmod_tree(base, writable=True)
        shutil.rmtree(base, ignore_errors=True)


def _user_dir(install, name):
    """A fresh folder owned by nobody."""
    path = Path(tempfile.mkdtemp(prefix=name + "-", dir=install["base"]))
    os.chown(path, NOBODY, NOBODY)
    return path


#: ``--help`` of the commands and an argument error, with the exit status each gives.
HELP_RUNS = ((["--help"], 0), (["simulate", "--help"], 0), (["precompile", "--help"], 0),
             (["simulate", "--case", "3"], 2))


#: Runs of the same user at the same time: each is a process of its own and this one
#: only waits for it, so two keep both cores of a 2-core machine busy.
PARALLEL = 2


@pytest.fixture(scope="module")
def runs(install, nobody):
    """The runs as nobody that the tests below read, each once, ``PARALLEL`` at a time.

    They are independent (own folders, read-only copies) except the two runs of
    ``private``, which go one after the other; each value is a list of the
    :func:`_run` results in order, with the folders the test reads after them.
    """
    base, nohome = install["base"], install["nohome"]
    folders = {"first": _user_dir(install, "tmp"), "home": _user_dir(install, "home"),
               "home_tmp": _user_dir(install, "tmp"), "private": _user_dir(install, "tmp")}
    jobs = {   # name: (argv and environment of each run, in order); the longest first
        "first": [(FIRST_COMMAND + ["--out", str(folders["first"] / "figures")],
                   install["warm"], nohome, folders["first"], base)],
        "private": [(SHORT_RUN, install["partial"], nohome, folders["private"], base)] * 2,
        "in_memory": [(SHORT_RUN, install["partial"], nohome, install["rotmp"], base)],
        "home": [(SHORT_RUN, install["warm"], folders["home"], folders["home_tmp"],
                  folders["home"])],
        "help": [(argv, install["partial"], nohome, install["rotmp"], base)
                 for argv, _expected in HELP_RUNS],
    }

    def run_in_order(name):
        return [_run(*args, user=nobody) for args in jobs[name]]

    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        futures = {name: pool.submit(run_in_order, name) for name in jobs}
        done = {name: future.result() for name, future in futures.items()}
    return {"folders": folders, **done}


def _clean(err):
    assert not any("Traceback" in line for line in err), "\n".join(err)
    assert not any("Matplotlib" in line or "MPLCONFIGDIR" in line for line in err), err


def _notes(err):
    return [line for line in err if line.startswith(_jit.NOTE_PREFIX)]


def _unchanged(install):
    assert {c: _tree(install[c]) for c in ("warm", "partial")} == install["trees"]


def test_first_command_from_a_prepared_read_only_install_without_home(install, runs):
    tmp = runs["folders"]["first"]
    figures = tmp / "figures"
    [(status, out, err, stats)] = runs["first"]
    assert status == 0, err
    _clean(err)
    assert _notes(err) == []
    assert "RISE-NN-TAS" in out and "PID-CC" in out
    assert stats["compiled"] == 0 and stats["loaded"] > 0, stats
    assert len(list(figures.glob("case1_*.png"))) == 5
    assert _cache_files(tmp) == []                # nothing compiled, nothing written
    # matplotlib got a private configuration folder instead of a warning
    private = tmp / f"erectctl-{NOBODY}"
    assert (private / "matplotlib").is_dir()
    assert stat.S_IMODE(private.stat().st_mode) == 0o700 and private.stat().st_uid == NOBODY
    assert not (private / __version__).exists()   # no compiled code there
    _unchanged(install)


def test_prepared_read_only_install_is_used_with_a_writable_home(install, runs):
    home, tmp = runs["folders"]["home"], runs["folders"]["home_tmp"]
    [(status, out, err, stats)] = runs["home"]
    assert status == 0, err
    _clean(err)
    assert [r["controller"] for r in json.loads(out)["results"]] == ["PID-CC"]
    assert stats["compiled"] == 0 and stats["loaded"] > 0, stats
    assert _cache_files(home, tmp) == []
    assert not (home / ".cache" / "erectctl").exists()
    _unchanged(install)


def test_help_and_argument_errors_compile_nothing(runs):
    for (argv, expected), (status, out, err, stats) in zip(HELP_RUNS, runs["help"],
                                                           strict=True):
        assert status == expected, (argv, err)
        _clean(err)
        assert _notes(err) == []
        assert stats == {"compiled": 0, "loaded": 0}, (argv, stats)
        if expected == 2:
            assert len(err) == 1 and err[0].startswith("erectctl simulate: error:"), err
        else:
            assert out.startswith("usage: erectctl")


def test_nothing_writable_compiles_in_memory_with_one_note(install, runs):
    [(status, out, err, stats)] = runs["in_memory"]
    assert status == 0, err
    _clean(err)
    notes = _notes(err)
    assert len(notes) == 1 and "without a disk cache" in notes[0], err
    assert [r["controller"] for r in json.loads(out)["results"]] == ["PID-CC"]
    assert stats["compiled"] > 0 and stats["loaded"] > 0, stats
    assert _tree(install["rotmp"]) == []
    _unchanged(install)


def test_missing_code_goes_to_a_private_temporary_folder(install, runs):
    tmp = runs["folders"]["private"]
    for status, _out, err, _stats in runs["private"]:
        assert status == 0, err
        _clean(err)
        assert _notes(err) == []
    first, second = runs["private"][0][3], runs["private"][1][3]
    assert first["compiled"] > 0, first
    assert second["compiled"] == 0 and second["loaded"] > first["loaded"], (first, second)
    private = tmp / f"erectctl-{NOBODY}"
    assert stat.S_IMODE(private.stat().st_mode) == 0o700
    kept = _cache_files(private / __version__)
    assert kept and all(Path(p).name.startswith(MISSING) for p in kept), kept
    _unchanged(install)


# -- a user's controller: the same layering for its generated loop module --------------

def _user_law_runs(install, nobody):
    """Runs as nobody of a user's controller in a read-only folder of its own.

    ``prepared``: the folder's loop prepared by a first run of its owner (who
    could write there), then made read-only, then run without HOME;
    ``private``: the same controller copied to a read-only folder that was
    never prepared, run twice without HOME (the loop goes to the private
    temporary folder).
    """
    out = {}
    for name in ("prepared", "private"):
        folder = _user_dir(install, f"law-{name}")
        shutil.copy(REPO / "examples" / "pi_cross_coupling.py", folder / "pi_cc.py")
        os.chown(folder / "pi_cc.py", NOBODY, NOBODY)
        argv = ["simulate", "--case", "1", "--controller", f"{folder / 'pi_cc.py'}:PI_CC",
                "--t-final", "1", "--json"]
        if name == "prepared":
            prep = _run(argv, install["warm"], _user_dir(install, "home"),
                        _user_dir(install, "tmp"), install["base"], user=nobody)
            assert prep[0] == 0, prep[2]
            assert _cache_files(folder / "__pycache__" / "erectctl_loops"), _tree(folder)
        _chmod_tree(folder, writable=False)
        tree = _tree(folder)
        tmp = _user_dir(install, "tmp")
        runs = [_run(argv, install["warm"], install["nohome"], tmp, install["base"],
                     user=nobody) for _ in range(1 if name == "prepared" else 2)]
        out[name] = {"folder": folder, "tree": tree, "tmp": tmp, "runs": runs}
    return out


def test_user_controller_loop_uses_the_read_only_layering(install, nobody):
    runs = _user_law_runs(install, nobody)
    prepared = runs["prepared"]
    [(status, out, err, stats)] = prepared["runs"]
    assert status == 0, err
    _clean(err)
    assert _notes(err) == []
    assert [r["controller"] for r in json.loads(out)["results"]] == ["PI-CC"]
    assert stats["compiled"] == 0 and stats["loaded"] > 0, stats
    assert _tree(prepared["folder"]) == prepared["tree"]       # read, nothing written
    assert _cache_files(prepared["tmp"]) == []
    private = runs["private"]
    (s1, _o1, e1, first), (s2, _o2, e2, second) = private["runs"]
    assert s1 == 0 and s2 == 0, (e1, e2)
    assert _notes(e1) == [] and _notes(e2) == []
    assert first["compiled"] > 0 and second["compiled"] == 0, (first, second)
    kept = private["tmp"] / f"erectctl-{NOBODY}" / __version__
    assert list(kept.rglob("erectctl_loops/law_*.py")), _tree(private["tmp"])
    assert _tree(private["folder"]) == private["tree"]
    _unchanged(install)


# -- without switching users ------------------------------------------------------------

def test_njit_refuses_signatures():
    with pytest.raises(TypeError, match="no signature"):
        _jit.njit("float64(float64)")


def test_functions_without_a_source_file_compile_uncached():
    namespace = {}
    exec("def twice(x):\n    return 2.0 * x\n", namespace)      # like python -c or a prompt
    disp = _jit.njit(namespace["twice"])
    assert disp(1.5) == 3.0
    assert not _jit.can_save(disp) and disp not in _jit.dispatchers()


_CFUNC_MODULE = '''
from erectctl._jit import cfunc


def _add(a, b):
    return a + b


def make():
    return cfunc("float64(float64, float64)")(_add)
'''


def test_cfunc_is_cached_through_the_package_cache(tmp_path, monkeypatch):
    """numba.cfunc(cache=True) would use numba's folders; _jit.cfunc uses the layered cache."""
    import importlib
    (tmp_path / "cfunc_probe.py").write_text(_CFUNC_MODULE, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("cfunc_probe")
    try:
        first, second = module.make(), module.make()
    finally:
        sys.modules.pop("cfunc_probe", None)
    assert first.ctypes(1.0, 2.0) == 3.0 and second.ctypes(2.0, 2.0) == 4.0
    assert (first.cache_hits, second.cache_hits) == (0, 1)      # compiled, then loaded
    _read, write = _jit.cache_dirs(str(tmp_path))
    assert [Path(p).name.split("-")[0] for p in _cache_files(write)] == ["cfunc_probe._add"] * 2
    assert second in _jit.cfuncs() and _jit.can_save(second)


def test_shared_temporary_folder_is_refused_unless_private(tmp_path, monkeypatch):
    # another user's (or a group/world-writable) erectctl-<uid> in $TMPDIR
    # could hold planted pickles: it is neither read nor written
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    name = f"erectctl-{os.geteuid()}"
    (tmp_path / name).mkdir()
    os.chmod(tmp_path / name, 0o777)
    assert _jit._private_root(str(tmp_path), name, create=True) is None
    assert _jit.private_temp_dir("matplotlib") is None
    os.chmod(tmp_path / name, 0o700)
    assert _jit._private_root(str(tmp_path), name, create=True) == str(tmp_path / name)
    assert _jit.private_temp_dir("matplotlib") == str(tmp_path / name / "matplotlib")
    assert _jit._private_root(str(tmp_path), "absent", create=False) is None
    assert not (tmp_path / "absent").exists()


def test_matplotlib_folder_is_private_only_where_home_is_not_writable(tmp_path, monkeypatch):
    from erectctl.cli import common
    monkeypatch.delitem(sys.modules, "matplotlib")     # as in a fresh command-line process
    monkeypatch.delenv("MPLCONFIGDIR", raising=False)
    monkeypatch.delenv("XDG_CONFIG_HOME", raising=False)
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    assert common.matplotlib_config_dir() is None           # writable HOME: matplotlib's own
    assert "MPLCONFIGDIR" not in os.environ and _tree(tmp_path) == ["home", "tmp"]
    (tmp_path / "file").write_text("", encoding="utf-8")
    monkeypatch.setenv("HOME", str(tmp_path / "file"))     # no folder below it, even for root
    path = common.matplotlib_config_dir()
    assert path == str(tmp_path / "tmp" / f"erectctl-{os.geteuid()}" / "matplotlib")
    assert os.environ["MPLCONFIGDIR"] == path and os.path.isdir(path)


_NUMBA_CACHE = re.compile(r"\b(njit|jit|cfunc)\([^)]*\bcache\s*=\s*True")


def test_compiled_code_is_cached_only_through_the_package_cache():
    """numba.njit(cache=True) and numba.cfunc(cache=True) ignore a read-only installation's
    prepared cache and fail where nothing is writable: the package uses erectctl._jit."""
    offenders = []
    for path in sorted((REPO / "erectctl").rglob("*.py")):
        if path.name == "_jit.py":
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if _NUMBA_CACHE.search(line.split("#")[0]):
                offenders.append(f"{path.relative_to(REPO)}:{number}: {line.strip()}")
    assert offenders == []
