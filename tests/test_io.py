"""Tests of erectctl._io: atomic single files, all-or-nothing sets, output checks."""

import json
import re
import os
import pathlib
import shutil
import signal
import threading
import subprocess
import sys
import tempfile
import textwrap

import pytest

from erectctl import _io
from erectctl.errors import OutputError
from helpers import repo_env


def _debris(root):
    """Temporaries, backups and journals left anywhere under ``root``."""
    return sorted(p.name for p in root.rglob("*")
                  if p.name.endswith((_io.TEMP_SUFFIX, ".erectctl-bak"))
                  or p.name.startswith(_io.JOURNAL_PREFIX))


def _contents(root):
    """The visible files under ``root`` (temporaries are hidden dot files)."""
    return {p.relative_to(root).as_posix(): p.read_text() for p in sorted(root.rglob("*"))
            if p.is_file() and not p.name.startswith(".")}


class Boom(Exception):
    pass


# -- single files ------------------------------------------------------------------

def test_atomic_write_replaces_and_keeps_mode(tmp_path):
    path = tmp_path / "sub" / "a.txt"
    _io.atomic_write_text(path, "one")
    assert path.read_text() == "one"
    mode = path.stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask
    _io.atomic_write_bytes(path, b"two")
    assert path.read_bytes() == b"two"
    assert _debris(tmp_path) == []


def test_a_failing_writer_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "fig.png"
    path.write_bytes(b"old")

    class Fig:
        def savefig(self, fh, format, **kw):
            fh.write(b"partial")
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _io.save_figure(Fig(), path)
    assert path.read_bytes() == b"old"
    assert _debris(tmp_path) == []


def test_save_figure_takes_the_format_from_the_suffix(tmp_path):
    seen = {}

    class Fig:
        def savefig(self, fh, format, dpi):
            seen.update(format=format, dpi=dpi)
            fh.write(b"x")

    _io.save_figure(Fig(), tmp_path / "a.SVG", dpi=50)
    assert seen == {"format": "svg", "dpi": 50}


def test_a_directory_in_the_way_is_refused_before_writing(tmp_path):
    (tmp_path / "x.md").mkdir()
    with pytest.raises(IsADirectoryError):
        _io.atomic_write_text(tmp_path / "x.md", "text")
    assert _debris(tmp_path) == []


# -- sets ------------------------------------------------------------------------

def _old_set(root):
    for name in ("figures/a.png", "figures/b.png", "figures/c.png", "index.md"):
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text("old " + name)
    return _contents(root)


def test_a_set_is_committed_as_a_whole(tmp_path):
    old = _old_set(tmp_path)
    with _io.OutputSet(tmp_path) as out:
        for name in old:
            out.write_text(name, "new " + name)
        assert _contents(tmp_path) == old            # nothing visible before the commit
    assert _contents(tmp_path) == {k: "new " + k for k in old}
    assert out.paths == [tmp_path / k for k in old]
    assert _debris(tmp_path) == []


@pytest.mark.parametrize("exc", [Boom, KeyboardInterrupt])
def test_an_interrupt_while_staging_leaves_the_old_set(tmp_path, exc):
    old = _old_set(tmp_path)
    with pytest.raises(exc):
        with _io.OutputSet(tmp_path) as out:
            out.write_text("figures/a.png", "new")
            out.write_text("figures/b.png", "new")
            raise exc
    assert _contents(tmp_path) == old
    assert _debris(tmp_path) == []


def test_an_aborted_set_removes_the_directories_it_created(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with _io.OutputSet(tmp_path / "new" / "report") as out:
            out.write_text("figures/a.png", "new")
            out.write_text("other/b.png", "new")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "keep").mkdir()
    with pytest.raises(Boom):
        with _io.OutputSet(tmp_path / "keep") as out:
            out.write_text("sub/a.png", "new")
            raise Boom
    assert [p.name for p in tmp_path.rglob("*")] == ["keep"]


def test_a_target_that_became_a_directory_fails_before_any_rename(tmp_path):
    old = _old_set(tmp_path)
    out = _io.OutputSet(tmp_path)
    out.write_text("figures/a.png", "new")
    out.write_text("new.md", "new")
    (tmp_path / "new.md").mkdir()                  # appears between staging and commit
    with pytest.raises(IsADirectoryError):
        out.commit()
    (tmp_path / "new.md").rmdir()
    assert _contents(tmp_path) == old
    assert _debris(tmp_path) == []


def _ours(root, dst):
    """True for a rename of this test's output set by the main thread.  ``os.replace``
    is patched process-wide: a background thread left by an earlier test (Dask's
    offload thread, a numba cache write) must neither count nor be interrupted."""
    return (threading.current_thread() is threading.main_thread()
            and os.path.abspath(dst).startswith(os.path.abspath(root)))


def test_a_failing_rename_rolls_back_to_the_old_set(tmp_path, monkeypatch):
    old = _old_set(tmp_path)
    real = os.replace
    calls = []

    def flaky(src, dst):
        if not _ours(tmp_path, dst):
            return real(src, dst)
        calls.append(dst)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(src, dst)

    out = _io.OutputSet(tmp_path)
    for name in old:
        out.write_text(name, "new " + name)
    out.write_text("figures/extra.png", "new")      # a file the old set did not have
    monkeypatch.setattr(_io.os, "replace", flaky)
    with pytest.raises(OSError, match="No space"):
        out.commit()
    monkeypatch.setattr(_io.os, "replace", real)
    assert _contents(tmp_path) == old
    assert _debris(tmp_path) == []


@pytest.fixture
def default_sigint():
    """SIGINT at Python's default (KeyboardInterrupt) for the test, whatever an earlier
    test or library left installed; the handler found is restored afterwards."""
    found = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield found
    signal.signal(signal.SIGINT, found)


def test_a_ctrl_c_during_the_renames_is_delivered_after_them(tmp_path, monkeypatch,
                                                              default_sigint):
    old = _old_set(tmp_path)
    real = os.replace
    count = [0]

    def interrupted(src, dst):
        if not _ours(tmp_path, dst):
            return real(src, dst)
        count[0] += 1
        if count[0] == 2:
            signal.raise_signal(signal.SIGINT)      # Ctrl-C in the middle of the renames
        return real(src, dst)

    out = _io.OutputSet(tmp_path)
    for name in old:
        out.write_text(name, "new " + name)
    monkeypatch.setattr(_io.os, "replace", interrupted)
    try:
        out.commit()
    except KeyboardInterrupt:
        pass
    else:
        pytest.fail(f"no KeyboardInterrupt: {count[0]} renames of the set seen; SIGINT "
                    f"handler found before the test: {default_sigint!r}")
    assert _contents(tmp_path) == {k: "new " + k for k in old}
    assert _debris(tmp_path) == []


_KILLED_COMMIT = """
import os, sys
from erectctl import _io
out = _io.OutputSet(sys.argv[1])
for name in ("figures/a.png", "figures/b.png", "figures/c.png", "index.md"):
    out.write_text(name, "new " + name)
real = os.replace
count = [0]
def dying(src, dst):
    count[0] += 1
    if count[0] == 3:                 # the journal and one file are in place
        os._exit(9)
    return real(src, dst)
_io.os.replace = dying
out.commit()
"""


def test_a_commit_killed_halfway_is_finished_by_the_next_writer(tmp_path):
    old = _old_set(tmp_path)
    proc = subprocess.run([sys.executable, "-c", _KILLED_COMMIT, str(tmp_path)],
                          env=repo_env(), timeout=120)
    assert proc.returncode == 9
    mixed = _contents(tmp_path)
    assert mixed != old and set(mixed.values()) != {"new " + k for k in old}
    assert [n for n in _debris(tmp_path) if n.startswith(_io.JOURNAL_PREFIX)]
    assert _io.recover(tmp_path) == 1
    assert _contents(tmp_path) == {k: "new " + k for k in old}
    assert _debris(tmp_path) == []


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    dead = int(proc.stdout)
    stale = tmp_path / f".a.png.{dead}-0123abcd{_io.TEMP_SUFFIX}"
    live = tmp_path / f".b.png.{os.getpid()}-0123abcd{_io.TEMP_SUFFIX}"
    stale.write_text("x")
    live.write_text("x")
    with _io.OutputSet(tmp_path) as out:
        out.write_text("c.txt", "c")
    assert not stale.exists() and live.exists()


def test_a_journal_of_a_running_process_is_left_alone(tmp_path):
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        journal = tmp_path / f"{_io.JOURNAL_PREFIX}{other.pid}-00000000.json"
        journal.write_text(json.dumps({"files": []}))
        assert _io.recover(tmp_path) == 0
        assert journal.exists()
    finally:
        other.kill()
        other.wait()
    assert _io.recover(tmp_path) == 1


def test_names_must_stay_under_the_root(tmp_path):
    out = _io.OutputSet(tmp_path)
    for bad in ("../x", "/etc/x"):
        with pytest.raises(ValueError):
            out.write_text(bad, "x")
    out.write_text("a", "x")
    with pytest.raises(ValueError, match="twice"):
        out.write_text("a", "y")
    out.abort()
    with pytest.raises(RuntimeError):
        out.commit()


# -- checks ----------------------------------------------------------------------

def test_check_output_dir_accepts_new_and_writable_directories(tmp_path):
    assert _io.check_output_dir(tmp_path) == tmp_path
    _io.check_output_dir(tmp_path / "new" / "deeper", ["figures/a.png"])
    assert not (tmp_path / "new").exists()          # nothing is created


def test_check_output_dir_refuses_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        _io.check_output_dir(tmp_path / "f", what="--out")
    with pytest.raises(OutputError, match="not a directory"):
        _io.check_output_dir(tmp_path / "f" / "sub")


def test_check_output_dir_refuses_a_target_that_is_a_directory(tmp_path):
    (tmp_path / "figures" / "case1_inputs.png").mkdir(parents=True)
    with pytest.raises(OutputError, match="case1_inputs.png is a directory"):
        _io.check_output_dir(tmp_path, ["figures/case1_tracking.png",
                                        "figures/case1_inputs.png"])


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_check_output_dir_refuses_a_read_only_directory(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="not writable"):
            _io.check_output_dir(ro)
        with pytest.raises(OutputError, match="cannot be created"):
            _io.check_output_dir(ro / "sub")
    finally:
        ro.chmod(0o755)


_AS_NOBODY = textwrap.dedent("""
    import os, sys
    from erectctl import _io
    from erectctl.errors import OutputError
    # after the imports: this interpreter's own files may lie where nobody may read
    os.setgid(65534); os.setuid(65534)
    for path in sys.argv[1:]:
        try:
            _io.check_output_dir(path)
            print("ok")
        except OutputError as exc:
            print("refused", exc)
""")


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to switch to an unprivileged user")
def test_check_output_dir_refuses_a_read_only_directory_as_another_user():
    # pytest's tmp_path lies in a folder only root may enter
    tmp_path = pathlib.Path(tempfile.mkdtemp(prefix="erectctl-io-"))
    tmp_path.chmod(0o755)
    try:
        _check_as_nobody(tmp_path)
    finally:
        shutil.rmtree(tmp_path)


def _check_as_nobody(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o755)
    open_dir = tmp_path / "open"
    open_dir.mkdir()
    open_dir.chmod(0o777)
    proc = subprocess.run([sys.executable, "-c", _AS_NOBODY, str(ro), str(ro / "sub"),
                           str(open_dir)], env=repo_env(), capture_output=True, text=True,
                          timeout=120)
    lines = proc.stdout.splitlines()
    assert proc.returncode == 0, proc.stderr
    assert lines[0].startswith("refused") and "not writable" in lines[0]
    assert lines[1].startswith("refused") and "cannot be created" in lines[1]
    assert lines[2] == "ok"


# -- the rule: every file the package writes goes through erectctl._io ---------------------

_WRITES = re.compile(r"""(\bopen\([^)]*["'][wax]b?\+?["']"""      # open(path, "w") & co.
                     r"""|(?<!output)(?<!out)\.write_(text|bytes)\("""    # Path.write_*
                     r"""|\.savefig\((?!buf\b|fh\b)"""                   # savefig(path)
                     r"""|\bshutil\.(copy|move)|\.to_(csv|parquet|json)\()""")


def test_every_file_the_package_writes_goes_through_io():
    from helpers import REPO
    offenders = []
    for path in sorted((REPO / "erectctl").rglob("*.py")):
        if path.name == "_io.py":
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if _WRITES.search(line.split("#")[0]):
                offenders.append(f"{path.relative_to(REPO)}:{number}: {line.strip()}")
    assert offenders == []
