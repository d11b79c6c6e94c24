"""The results table of a campaign on disk: Parquet chunks, written atomically, and resume.

Layout of a campaign folder ``DIR``::

    DIR/campaign.json        the spec (as_dict), its fingerprint, chunk size, columns
    DIR/chunks/chunk-NNNNN.parquet
                             the rows of one chunk of runs, as they complete
    DIR/results.parquet      every row, sorted by run (sample, scenario, variant,
                             controller, case), written when the campaign completes
    DIR/summary.json, DIR/report.html, DIR/report.md, DIR/figures/

Every file is written under a temporary name in its folder and renamed into
place with :func:`os.replace` (:mod:`erectctl._io`), so a file is either
complete or absent: a campaign killed at any moment leaves whole chunks, and
``--resume`` recomputes exactly the chunks that are missing.  A chunk that
cannot be read back (truncated by a disk fault, written by another spec, rows
missing) is recomputed, and :meth:`CampaignStore.plan` says which and why.

Nothing is removed before what replaces it exists: a rerun of the same spec
overwrites the chunks and the final table one atomic rename at a time, so a
rerun that fails leaves the earlier ``results.parquet``, summary and report
as they were.  A folder holding another spec's campaign (another
:meth:`CampaignSpec.fingerprint` in ``campaign.json``) is neither resumed nor
overwritten unless ``force``.  Each chunk and the final table carry the
fingerprint of their spec in their Parquet metadata, so that the files of
another spec in the folder (after a forced rerun that failed) are never
taken for this one's.

While a campaign writes its folder it holds its :class:`erectctl._io.FolderLock`
(``DIR/.erectctl-lock``): a second writer is refused, naming the first.

Layer: campaign.  Imports nothing of the package but the base layer (errors, _io).
"""

import json
import pathlib
import shutil
from dataclasses import dataclass

from .._io import FolderLock, atomic_write_bytes, atomic_write_text
from ..errors import ParameterError

__all__ = ["CampaignStore", "Plan", "atomic_write", "MANIFEST", "RESULTS", "CHUNK_DIR",
           "FINGERPRINT_KEY"]

MANIFEST = "campaign.json"
RESULTS = "results.parquet"
CHUNK_DIR = "chunks"
#: Key of the spec's fingerprint in the Parquet metadata of chunks and results.
FINGERPRINT_KEY = b"erectctl.fingerprint"
# 2: chunks and results carry their fingerprint; files without it are trusted
# only in a folder whose manifest is of format 1
_FORMAT = 2


def atomic_write(path, data):
    """Write ``data`` (bytes, or str as UTF-8) to ``path`` atomically, through
    :mod:`erectctl._io` (a temporary in the same folder, fsync, :func:`os.replace`)."""
    if isinstance(data, str):
        return atomic_write_text(path, data)
    return atomic_write_bytes(path, data)


def _parquet_bytes(frame, fingerprint=None):
    """The Parquet file of a :class:`pandas.DataFrame` (no index), as bytes."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    table = pa.Table.from_pandas(frame, preserve_index=False)
    if fingerprint is not None:
        meta = dict(table.schema.metadata or {})
        meta[FINGERPRINT_KEY] = fingerprint.encode("ascii")
        table = table.replace_schema_metadata(meta)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def _one_line(exc):
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


@dataclass(frozen=True)
class Plan:
    """What a campaign folder already holds for a spec (:meth:`CampaignStore.plan`).

    Attributes
    ----------
    complete : bool
        ``results.parquet`` of this spec is there (``resume`` has nothing to run).
    done : dict
        {chunk id: its rows (a pandas.DataFrame)} of the chunks read back.
    bad : tuple of (int, str)
        (chunk id, why) of chunk files that cannot be used: recomputed.
    """

    complete: bool
    done: dict
    bad: tuple


class CampaignStore:
    """The folder of one campaign: its manifest, its chunks, its final table.

    Parameters
    ----------
    out : path-like
        The campaign folder (created when needed).
    """

    def __init__(self, out):
        self.out = pathlib.Path(out)
        self.chunk_dir = self.out / CHUNK_DIR
        self._fingerprint = None

    def lock(self, command=None):
        """The :class:`erectctl._io.FolderLock` of the folder (use it as a context manager)."""
        return FolderLock(self.out, command=command)

    # -- manifest ------------------------------------------------------------
    def manifest(self):
        """The manifest dict, or None when the folder holds no campaign."""
        path = self.out / MANIFEST
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ParameterError(f"{path}: not a campaign manifest ({exc})") from None
        if not isinstance(data, dict):
            raise ParameterError(f"{path}: not a campaign manifest (not a JSON object)")
        return data

    def plan(self, spec, columns, chunks, *, resume, force=False):
        """Check the folder against ``spec`` and read what can be kept; writes nothing.

        Parameters
        ----------
        spec : CampaignSpec
        columns : list of str
            The columns of its table.
        chunks : dict
            {chunk id: [(run index, task, values)]} of the campaign.
        resume : bool
            Keep the chunks (and the final table) of this spec already there.
        force : bool
            Accept a folder holding another spec's campaign.

        Returns
        -------
        Plan

        Raises
        ------
        ParameterError
            The folder holds another spec's campaign and not ``force`` (the
            message names both and how to go on).
        """
        fingerprint = spec.fingerprint()
        old = self.manifest()
        other = old is not None and old.get("fingerprint") != fingerprint
        if other and not force:
            what = "--resume" if resume else "this folder"
            raise ParameterError(
                f"{what}: {self.out} holds another campaign ({old.get('name')!r}, fingerprint "
                f"{str(old.get('fingerprint'))[:12]}); this spec's is {fingerprint[:12]}: the "
                f"spec changed since it ran (use another --out, or --force to replace it)")
        if not resume:
            return Plan(False, {}, ())
        # files without a fingerprint: trusted in a folder this spec wrote in format 1
        legacy = not other and old is not None and old.get("format", 1) < 2
        if self._fingerprint_of(self.out / RESULTS) in ((fingerprint,) + ((None,) if legacy
                                                                           else ())):
            return Plan(True, {}, ())
        done, bad = {}, []
        for cid in sorted(self._chunk_ids()):
            if cid not in chunks:
                continue
            frame, why = self._read_chunk(cid, fingerprint, legacy, columns, chunks[cid])
            if frame is None:
                bad.append((cid, why))
            else:
                done[cid] = frame
        return Plan(False, done, tuple(bad))

    def start(self, spec, columns):
        """Write the manifest of ``spec`` (after :meth:`plan`); returns its path."""
        self._fingerprint = spec.fingerprint()
        manifest = {"format": _FORMAT, "name": spec.name, "fingerprint": self._fingerprint,
                    "runs": spec.n_runs, "chunk": spec.chunk, "columns": list(columns),
                    "spec": spec.as_dict()}
        return atomic_write(self.out / MANIFEST, json.dumps(manifest, indent=1, default=repr))

    # -- chunks --------------------------------------------------------------
    def chunk_path(self, chunk_id):
        return self.chunk_dir / f"chunk-{chunk_id:05d}.parquet"

    def _chunk_ids(self):
        if not self.chunk_dir.is_dir():
            return set()
        done = set()
        for path in self.chunk_dir.glob("chunk-*.parquet"):
            try:
                done.add(int(path.stem.split("-", 1)[1]))
            except ValueError:
                continue
        return done

    @staticmethod
    def _fingerprint_of(path):
        """The fingerprint in a Parquet file's metadata; None without one; False when the
        file is missing or unreadable."""
        import pyarrow.parquet as pq
        try:
            meta = pq.read_schema(path).metadata or {}
        except (OSError, ValueError):      # pyarrow's ArrowInvalid is a ValueError
            return False
        value = meta.get(FINGERPRINT_KEY)
        return None if value is None else value.decode("ascii", "replace")

    def _read_chunk(self, cid, fingerprint, legacy, columns, items):
        """(frame, None) of a usable chunk file, else (None, why)."""
        import pandas as pd
        import pyarrow.parquet as pq
        path = self.chunk_path(cid)
        try:
            found = (pq.read_schema(path).metadata or {}).get(FINGERPRINT_KEY)
            frame = pd.read_parquet(path, engine="pyarrow")
        except Exception as exc:        # pyarrow's errors: ArrowInvalid, OSError, ...
            return None, f"unreadable ({_one_line(exc)})"
        if found is None and not legacy:
            return None, "has no fingerprint (written by another campaign)"
        if found is not None and found.decode("ascii", "replace") != fingerprint:
            return None, "belongs to another spec (another fingerprint)"
        if list(frame.columns) != list(columns):
            return None, "has other columns than this spec's table"
        if frame["run"].tolist() != [index for index, _task, _values in items]:
            return None, f"holds other runs than chunk {cid}'s"
        return frame, None

    def write_chunk(self, chunk_id, frame):
        """Write the rows of one chunk (a :class:`pandas.DataFrame`) atomically."""
        return atomic_write(self.chunk_path(chunk_id), _parquet_bytes(frame, self._fingerprint))

    # -- the table -------------------------------------------------------------
    def write_results(self, frame):
        """Write the final table atomically; then the chunks are removed."""
        path = atomic_write(self.out / RESULTS, _parquet_bytes(frame, self._fingerprint))
        if self.chunk_dir.is_dir():
            shutil.rmtree(self.chunk_dir)
        return path

    def read_results(self):
        import pandas as pd
        return pd.read_parquet(self.out / RESULTS, engine="pyarrow")
