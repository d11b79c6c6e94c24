"""Faults injected into running campaigns (issue 20, items 1-8): no data lost in any.

Each test does to a campaign what an operator or a machine would: a second writer on the
same folder, a stale lock, a rerun on a scheduler nobody listens on, a truncated chunk, a
full disk (a small tmpfs, where the test may mount one), kill -9 of the client, of a Dask
worker and of the only worker (the nanny restarts it), SIGKILL of the parent of local
workers (orphans), SIGTERM and SIGINT, and each bad spec or argument the issue lists.
After each, the table on disk is either the earlier one, byte for byte, or the table of
an undisturbed run of the same spec (every column but the wall times, exactly).

The campaigns are tiny (PID-CC on case 1 for 2 s of the erection, one run per chunk);
most of the time goes to starting processes.  Waits are hang guards, never timings.
"""

import contextlib
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import pandas as pd
import pytest
from helpers import REPO, repo_env, run_cli

from erectctl._io import LOCK_NAME
from erectctl.campaign import load_spec, run
from erectctl.campaign.store import CHUNK_DIR, MANIFEST, RESULTS

__all__ = []

SLOW = """[campaign]
name = "{name}"
controllers = ["PID-CC"]
cases = [1]
samples = {samples}
seed = {seed}
t_final = 2.0
chunk = 1

[uncertain."load.B"]
distribution = "normal"
sd = 0.1
relative = true
"""
#: 40 runs: long enough (several seconds) to be hit while it runs.
N_SLOW = 40
#: A campaign of 4 runs, for the faults that need no running campaign.
N_SMALL = 4
TIMING = ["wall_s"]
#: Hang guard of every wait [s] (a loaded machine is slow; nothing is timed).
GUARD = 120.0


def _write(folder, name, samples, seed):
    path = folder / f"{name}.toml"
    path.write_text(SLOW.format(name=name, samples=samples, seed=seed), encoding="utf-8")
    return path


# session-scoped (not module): under pytest-xdist this module's tests spread over the
# workers, and a module fixture would be computed again by each run of them in a worker
@pytest.fixture(scope="session")
def specs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("specs")
    return {"slow": _write(folder, "slow", N_SLOW, 5), "small": _write(folder, "small", N_SMALL, 6)}


@pytest.fixture(scope="session")
def reference(specs, tmp_path_factory):
    """The undisturbed tables of both specs (local pool)."""
    root = tmp_path_factory.mktemp("reference")
    return {name: run(path, root / name, workers=2, progress=False, report=False).table
            for name, path in specs.items()}


def _same_table(table, reference):
    pd.testing.assert_frame_equal(table.drop(columns=TIMING), reference.drop(columns=TIMING),
                                  check_exact=True)


def _results(folder):
    return pd.read_parquet(folder / RESULTS)


def _wait_for(predicate, what, timeout=GUARD):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"gave up waiting for {what} after {timeout:g} s")
        time.sleep(0.05)


def _chunks(folder):
    return sorted((folder / CHUNK_DIR).glob("chunk-*.parquet"))


def _start(args, **kwargs):
    """``python -m erectctl args`` from this checkout, stdout and stderr piped."""
    return subprocess.Popen([sys.executable, "-m", "erectctl", *map(str, args)], cwd=REPO,
                            env=repo_env(), stdout=subprocess.PIPE,
                            stderr=kwargs.pop("stderr", subprocess.PIPE), text=True, **kwargs)


def _started(proc, folder):
    """Wait until the campaign of ``proc`` has written its first chunk (it runs)."""
    _wait_for(lambda: _chunks(folder) or proc.poll() is not None, "the first chunk")
    assert proc.poll() is None, f"the campaign ended before the fault: {proc.communicate()}"


def _files(folder):
    """{name: bytes} of the results, summary and report in ``folder``."""
    return {name: (folder / name).read_bytes() for name in (RESULTS, "summary.json",
                                                            "report.html")
            if (folder / name).is_file()}


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _chunks_are_the_reference(folder, reference):
    """Every chunk left in ``folder`` reads back as the rows of an undisturbed run."""
    chunks = _chunks(folder)
    assert chunks and not (folder / RESULTS).exists()
    rows = pd.concat([pd.read_parquet(p) for p in chunks], ignore_index=True)
    expect = reference.set_index("run").loc[rows["run"]].reset_index()
    _same_table(rows, expect)


def _stderr_lines(err):
    return [line for line in err.splitlines() if line.strip()]


# -- 1. one writer per folder ---------------------------------------------------------

@pytest.mark.slow
def test_a_second_writer_is_refused_while_the_first_runs(specs, reference, tmp_path, capsys):
    out = tmp_path / "D"
    first = _start(["campaign", specs["slow"], "--out", out, "--workers", "1",
                    "--no-progress", "--no-report"])
    _started(first, out)
    status, _out, err = run_cli(["campaign", str(specs["small"]), "--out", str(out),
                                 "--workers", "1", "--no-progress"], capsys)
    assert status == 2
    lines = _stderr_lines(err)
    assert len(lines) == 1, err
    assert f"pid {first.pid} on host {socket.gethostname()}" in lines[0]
    assert "erectctl campaign" in lines[0] and "started 20" in lines[0]
    _stdout, first_err = first.communicate(timeout=GUARD)
    assert first.returncode == 0, first_err
    # the folder is the first writer's, whole
    _same_table(_results(out), reference["slow"])
    manifest = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    assert manifest["fingerprint"] == load_spec(specs["slow"]).fingerprint()
    assert not (out / LOCK_NAME).exists()
    # another spec neither overwrites nor resumes it
    before = _files(out)
    for extra in ([], ["--resume"]):
        status, _out, err = run_cli(["campaign", str(specs["small"]), "--out", str(out),
                                     "--workers", "1", "--no-progress", *extra], capsys)
        assert status == 2
        lines = _stderr_lines(err)
        assert len(lines) == 1 and "holds another campaign" in lines[0], err
        assert "--force" in lines[0] and "Traceback" not in err
        assert _files(out) == before


def test_force_replaces_another_spec_and_a_stale_lock_is_taken_over(specs, reference,
                                                                    tmp_path, capsys):
    out = tmp_path / "D"
    run(specs["small"], out, workers=1, progress=False, report=False)
    dead = subprocess.Popen(["true"])
    dead.wait()
    (out / LOCK_NAME).write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname(),
                                             "command": "erectctl campaign x.toml",
                                             "started": "2026-01-01T00:00:00+00:00"}))
    status, _out, err = run_cli(["campaign", str(specs["slow"]), "--out", str(out),
                                 "--workers", "2", "--no-progress", "--no-report", "--force"],
                                capsys)
    assert status == 0, err
    notes = [line for line in _stderr_lines(err) if line.startswith("erectctl: note:")]
    assert len(notes) == 1 and "took over the lock" in notes[0]
    assert f"pid {dead.pid}" in notes[0]
    _same_table(_results(out), reference["slow"])
    assert not (out / LOCK_NAME).exists()


def test_a_folder_lock_is_exclusive_and_ends_with_its_release(tmp_path):
    from erectctl._io import FolderLock, FolderLockedError
    folder = tmp_path / "new" / "D"
    with FolderLock(folder, command="first") as lock:
        assert lock.note is None and (folder / LOCK_NAME).is_file()
        with pytest.raises(FolderLockedError, match=rf"pid {os.getpid()} on host .*"
                                                    r"command 'first'"):
            FolderLock(folder, command="second").acquire()
    # released: the lock file and the folders it made are gone, the next writer is free
    assert not (tmp_path / "new").exists()
    with FolderLock(folder) as lock:
        assert lock.note is None


# -- 3. a truncated chunk is recomputed --------------------------------------------------

def test_a_truncated_chunk_is_recomputed_on_resume(specs, reference, tmp_path, capsys):
    out = tmp_path / "D"
    seen = []

    def stop_after_three(chunk_id, rows):
        seen.append(chunk_id)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run(specs["small"], out, workers=1, progress=False, report=False,
            on_chunk=stop_after_three)
    chunks = _chunks(out)
    assert len(chunks) == 3
    broken = chunks[1]
    data = broken.read_bytes()
    broken.write_bytes(data[:len(data) // 2])          # a disk that lost its tail
    broken_id = int(broken.stem.split("-")[1])
    status, text, err = run_cli(["campaign", str(specs["small"]), "--out", str(out),
                                 "--resume", "--json", "--workers", "1", "--no-progress",
                                 "--no-report"], capsys)
    assert status == 0, err
    notes = _stderr_lines(err)
    assert len(notes) == 1 and f"chunk {broken_id} " in notes[0], err
    assert "unreadable" in notes[0] and "recomputed" in notes[0]
    data = json.loads(text)
    assert [c["chunk"] for c in data["recomputed_chunks"]] == [broken_id]
    assert data["computed"] == N_SMALL - 2                # the two good chunks were kept
    _same_table(_results(out), reference["small"])


# -- a full disk ------------------------------------------------------------------------

@contextlib.contextmanager
def _tmpfs(path, size):
    path.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True, check=False)


def _fill(folder):
    """Fill the file system of ``folder``; returns the filler file."""
    filler = folder / "filler"
    with open(filler, "wb") as fh:
        block = b"\0" * 65536
        with contextlib.suppress(OSError):
            while True:
                fh.write(block)
                fh.flush()
    return filler


def test_a_full_disk_fails_the_rerun_and_keeps_the_earlier_results(specs, reference,
                                                                   tmp_path, capsys):
    with _tmpfs(tmp_path / "disk", "8m") as disk:
        out = disk / "D"
        run(specs["small"], out, workers=1, progress=False, report=False)
        before = _files(out)
        filler = _fill(disk)
        status, _out, err = run_cli(["campaign", str(specs["small"]), "--out", str(out),
                                     "--workers", "1", "--no-progress", "--no-report"], capsys)
        assert status == 1
        lines = _stderr_lines(err)
        assert len(lines) == 1 and "No space left on device" in lines[0], err
        assert _files(out) == before
        assert not [p for p in out.rglob("*") if p.name.endswith(".erectctl-tmp")]
        filler.unlink()
        status, _out, err = run_cli(["campaign", str(specs["small"]), "--out", str(out),
                                     "--resume", "--workers", "1", "--no-progress",
                                     "--no-report"], capsys)
        assert status == 0, err
        _same_table(_results(out), reference["small"])


# -- 5, 6. orphans and signals --------------------------------------------------------------

def _children(pid):
    path = f"/proc/{pid}/task/{pid}/children"
    try:
        with open(path, encoding="ascii") as fh:
            return [int(p) for p in fh.read().split()]
    except OSError:
        pytest.skip(f"{path} cannot be read here")


def _running(pid):
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


@pytest.mark.slow
def test_local_workers_end_with_their_killed_parent(specs, reference, tmp_path):
    out = tmp_path / "D"
    # stdout and stderr into one pipe, as `erectctl campaign ... 2>&1 | cat`
    proc = _start(["campaign", specs["slow"], "--out", out, "--workers", "2", "--no-report"],
                  stderr=subprocess.STDOUT)
    _started(proc, out)
    workers = _children(proc.pid)
    assert len(workers) == 2
    proc.kill()
    proc.communicate(timeout=GUARD)          # returns once no worker holds the pipe
    _wait_for(lambda: not any(_running(w) for w in workers), "the workers to end")
    _chunks_are_the_reference(out, reference["slow"])


@pytest.mark.slow
def test_sigterm_and_sigint_stop_the_campaign_with_one_line(specs, reference, tmp_path):
    # one campaign after the other, each signalled as soon as it is seen running: the
    # 40 runs take about a second once the first chunk is written, so a campaign started
    # beside the other could end while the test waits for the other's first chunk
    runs = {}
    for name, sig in (("term", signal.SIGTERM), ("int", signal.SIGINT)):
        out = tmp_path / name
        proc = _start(["campaign", specs["slow"], "--out", out, "--workers", "2",
                       "--no-progress", "--no-report"])
        runs[name] = (out, proc)
        _started(proc, out)
        proc.send_signal(sig)
    time.sleep(0.2)
    runs["int"][1].send_signal(signal.SIGINT)      # the operator presses Ctrl-C again
    # a second Ctrl-C that comes after the campaign stopped (the command line has put
    # Python's handler back) ends the process by SIGINT: status 130 in a shell too
    for name, status, word in (("term", {143}, "terminated"),
                               ("int", {130, -signal.SIGINT}, "interrupted")):
        out, proc = runs[name]
        _stdout, err = proc.communicate(timeout=GUARD)
        assert proc.returncode in status, err
        lines = _stderr_lines(err)
        assert len(lines) == 1 and lines[0].startswith(f"erectctl: {word}"), err
        assert "--resume" in lines[0]
        assert not (out / LOCK_NAME).exists()
        _chunks_are_the_reference(out, reference["slow"])


# -- 7, 8. limits and arguments checked before any run ----------------------------------------

V = "relative = true"
BAD = [
    ([("t_final = 2.0", "t_final = 1e9")], "campaign.t_final", "outside (0, 600]"),
    ([("t_final = 2.0", "t_final = 2.0\nsample_time = 1e-9")], "campaign.sample_time",
     "outside"),
    ([("t_final = 2.0", "t_final = 2.0\nsample_time = 1000")], "campaign.sample_time",
     "outside"),
    ([("t_final = 2.0", "t_final = 2.0\nsample_time = 1e-3\ndelay = 0.5")], "campaign.delay",
     "outside"),
    ([(V, V + "\n\n[variants.v]\nrtol = -1")], "variants.v.rtol", "outside"),
    ([(V, V + "\n\n[variants.v]\ndt = 100")], "variants.v.dt", "outside"),
    # 1e-5 s over the default horizon of case 1 (its reference + 2 s): > 1e6 samples
    ([("t_final = 2.0\n", ""), (V, V + "\n\n[variants.v]\ndt = 1e-5")], "variants.v.dt",
     "at most 1000000"),
    ([(V, V + "\n\n[variants.v]\nsolver = 'RK45'")], "variants.v.solver",
     "compiled engine"),
    ([('distribution = "normal"\nsd = 0.1', 'distribution = "lognormal"\nsigma = 50')],
     'uncertain."load.B".sigma', "outside (0, 2]"),
    ([("samples = 4", "samples = 1000000000")], "campaign.samples", "outside [1, 100000]"),
]


@pytest.mark.parametrize("changes, key, reason", BAD, ids=[f"{b[1]}:{b[2]}" for b in BAD])
def test_a_bad_spec_exits_2_naming_the_key_before_any_run(specs, tmp_path, capsys, changes,
                                                          key, reason):
    text = specs["small"].read_text(encoding="utf-8")
    for old, new in changes:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "never"
    status, _out, err = run_cli(["campaign", str(path), "--out", str(out), "--no-progress"],
                                capsys)
    assert status == 2
    lines = _stderr_lines(err)
    assert len(lines) == 1 and key in lines[0] and reason in lines[0], err
    assert not out.exists()


def test_too_many_runs_are_refused_before_anything_is_allocated(specs):
    text = specs["small"].read_text(encoding="utf-8")
    text = text.replace("samples = 4", "samples = 100000").replace(
        'controllers = ["PID-CC"]', 'controllers = "all"').replace("cases = [1]",
                                                                    "cases = [1, 2]")
    with pytest.raises(ValueError, match=r"campaign.samples: 100000 samples give 1600000 runs "
                                         r".* at most 1000000 runs"):
        load_spec(text + "\n[variants.a]\n[variants.b]\n")


@pytest.mark.parametrize("address", ["foo", "tcp://", "tcp://host:99999", "tcp://a b:1",
                                     "http//x:1"])
def test_a_bad_scheduler_exits_2_at_once_with_nothing_written(specs, tmp_path, capsys,
                                                              address):
    out = tmp_path / "never"
    status, _out, err = run_cli(["campaign", str(specs["small"]), "--out", str(out),
                                 "--scheduler", address, "--no-progress"], capsys)
    assert status == 2
    lines = _stderr_lines(err)
    assert len(lines) == 1 and "--scheduler" in lines[0] and "tcp://host:port" in lines[0]
    assert not out.exists()


def test_workers_beyond_the_cores_are_capped_with_a_note():
    from erectctl.campaign.executors import make_executor
    cores = len(os.sched_getaffinity(0))
    capped = make_executor(10000)
    assert capped.workers == cores
    assert capped.notes == [f"workers = 10000: capped at the {cores} "
                            f"core{'s' if cores != 1 else ''} this process may use"]
    assert capped.describe().startswith(f"{cores} local worker")
    assert make_executor(1).notes == [] and make_executor(1).describe() == (
        "1 local worker process")


def test_a_fifo_as_params_is_refused_without_blocking(specs, tmp_path, capsys):
    fifo = tmp_path / "plant.toml"
    os.mkfifo(fifo)
    stop = threading.Event()

    def unblock():
        # were the FIFO opened for reading, this writer would end the read (EOF), so
        # that the test fails instead of hanging
        while not stop.wait(0.2):
            with contextlib.suppress(OSError):
                os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
                return

    guard = threading.Thread(target=unblock, daemon=True)
    guard.start()
    path = tmp_path / "fifo.toml"
    path.write_text(specs["small"].read_text(encoding="utf-8").replace(
        "seed = 6", 'seed = 6\nparams = "plant.toml"'), encoding="utf-8")
    try:
        status, _out, err = run_cli(["campaign", str(path), "--out", str(tmp_path / "never"),
                                     "--no-progress"], capsys)
    finally:
        stop.set()
    assert status == 2
    lines = _stderr_lines(err)
    assert len(lines) == 1 and "campaign.params" in lines[0] and "is a FIFO" in lines[0], err
    assert guard.is_alive() or not stop.is_set()
    assert not (tmp_path / "never").exists()


def test_a_spec_with_a_byte_order_mark_is_read(specs, tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + specs["small"].read_bytes())
    assert load_spec(path).fingerprint() == load_spec(specs["small"]).fingerprint()


def test_the_size_limit_of_a_spec_names_a_campaign_spec(specs, tmp_path, capsys):
    path = tmp_path / "huge.toml"
    path.write_text(specs["small"].read_text(encoding="utf-8") + "#" * (1 << 20) + "\n",
                    encoding="utf-8")
    status, _out, err = run_cli(["campaign", str(path), "--out", str(tmp_path / "never"),
                                 "--no-progress"], capsys)
    assert status == 2
    assert "a campaign spec is a short TOML text" in err and "parameter file" not in err


def test_progress_shows_the_failures_of_the_runs_it_counts(specs, tmp_path, capsys):
    """Every run fails its threshold: each frame of the bar that shows k runs done shows
    failures=k (not the count of one chunk earlier)."""
    text = specs["small"].read_text(encoding="utf-8") + "\n[thresholds]\ntracking_Me_deg = 1e-9\n"
    run(text, tmp_path / "D", workers=1, progress=True, report=False)
    err = capsys.readouterr().err
    frames = re.findall(r"(\d+)/4 \[[^\]]*failures=(\d+)", err)
    assert frames, err
    assert all(done == failures for done, failures in frames), frames
    assert frames[-1] == ("4", "4")


# -- 4. Dask (last: its cluster leaves threads, after which local pools spawn) ----------

def _memory_transitions(client):
    """{task key: times it reached memory} of the campaign's tasks, from the scheduler."""
    def count(dask_scheduler):
        out = {}
        for entry in dask_scheduler.transition_log:
            key, finish = str(entry[0]), entry[2]
            if key.startswith("erectctl-campaign-") and finish == "memory":
                out[key] = out.get(key, 0) + 1
        return out
    return client.run_on_scheduler(count)


def _kill_a_worker(client, killed, after=1):
    """on_chunk that kills a worker (SIGKILL) once ``after`` chunks are written;
    ``killed`` collects (pid, the chunk ids written by then)."""
    stored = []

    def on_chunk(chunk_id, rows):
        stored.append(chunk_id)
        if not killed and len(stored) >= after:
            pid = min(client.run(os.getpid).values())
            os.kill(pid, signal.SIGKILL)
            killed.append((pid, list(stored)))
    return on_chunk


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=50) as cl:
        with distributed.Client(cl) as client:
            yield cl, client


@pytest.mark.dask_client
@pytest.mark.slow
def test_dask_survives_the_loss_of_a_worker_without_recomputing_stored_chunks(
        specs, reference, cluster, tmp_path):
    _cl, client = cluster
    killed = []
    res = run(specs["slow"], tmp_path / "D", scheduler=client, progress=False, report=False,
              on_chunk=_kill_a_worker(client, killed, after=5))
    assert killed and res.computed == N_SLOW
    _same_table(res.table, reference["slow"])
    # the chunks written before the loss were computed once: none was run again
    counts = _memory_transitions(client)
    stored = killed[0][1]
    assert len(stored) >= 5
    again = {key: n for key, n in counts.items() if int(key.rsplit("-", 1)[1]) in stored
             and n != 1}
    assert not again, again


@pytest.mark.dask_client
@pytest.mark.slow
def test_dask_survives_the_restart_of_its_only_worker(specs, reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=50) as cl:
        with distributed.Client(cl) as client:
            killed = []
            res = run(specs["small"], tmp_path / "D", scheduler=client, progress=False,
                      report=False, on_chunk=_kill_a_worker(client, killed))
            assert killed
            assert res.executor.endswith("(1 worker)")
    _same_table(res.table, reference["small"])


@pytest.mark.dask_client
@pytest.mark.slow
def test_kill_9_of_the_dask_client_then_resume(specs, reference, cluster, tmp_path):
    cl, client = cluster
    out = tmp_path / "D"
    proc = _start(["campaign", specs["slow"], "--out", out, "--scheduler",
                   cl.scheduler_address, "--no-progress", "--no-report"])
    _started(proc, out)
    proc.kill()
    proc.communicate(timeout=GUARD)
    kept = len(_chunks(out))
    assert kept >= 1 and not (out / RESULTS).exists()
    notes = []
    res = run(specs["slow"], out, scheduler=client, resume=True, progress=False, report=False,
              on_note=notes.append)
    assert any("took over the lock" in n for n in notes), notes
    assert res.computed <= N_SLOW - kept
    _same_table(res.table, reference["slow"])


@pytest.mark.slow
def test_a_scheduler_lost_mid_run_is_one_line_and_the_chunks_stay(specs, reference, tmp_path):
    pytest.importorskip("distributed")
    dask_cli = os.path.join(os.path.dirname(sys.executable), "dask")
    if not os.path.exists(dask_cli):
        pytest.skip("no dask command line next to this Python")
    address = f"tcp://127.0.0.1:{_free_port()}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": repo_env(),
             "cwd": REPO}
    scheduler = subprocess.Popen([dask_cli, "scheduler", "--port", address.rsplit(":", 1)[1],
                                  "--no-dashboard"], **quiet)
    worker = subprocess.Popen([dask_cli, "worker", address, "--nthreads", "1", "--nworkers",
                               "1", "--no-dashboard"], **quiet)
    try:
        out = tmp_path / "D"
        proc = _start(["campaign", specs["slow"], "--out", out, "--scheduler", address,
                       "--no-progress", "--no-report"])
        _started(proc, out)
        scheduler.kill()
        _stdout, err = proc.communicate(timeout=GUARD)
    finally:
        for p in (scheduler, worker):
            p.kill()
            p.wait()
    assert proc.returncode == 1
    lines = _stderr_lines(err)
    assert len(lines) == 1 and "lost the Dask scheduler" in lines[0], err
    assert "Traceback" not in err and "--resume" in lines[0]
    _chunks_are_the_reference(out, reference["slow"])


# -- 2. a failed rerun keeps the earlier results (a Dask client: with the Dask tests) ------

@pytest.mark.dask_client
def test_a_rerun_on_a_dead_scheduler_leaves_the_earlier_results(specs, tmp_path, capsys):
    dask = pytest.importorskip("dask")
    # imported before the config is set: its defaults then outlive the block
    pytest.importorskip("distributed")
    out = tmp_path / "D"
    run(specs["small"], out, workers=1, progress=False)
    before = _files(out)
    assert set(before) == {RESULTS, "summary.json", "report.html"}
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        status, _out, err = run_cli(["campaign", str(specs["small"]), "--out", str(out),
                                     "--scheduler", f"tcp://127.0.0.1:{_free_port()}",
                                     "--no-progress"], capsys)
    assert status == 1
    lines = _stderr_lines(err)
    assert len(lines) == 1 and "cannot reach the Dask scheduler" in lines[0], err
    assert _files(out) == before
    assert not (out / LOCK_NAME).exists()
