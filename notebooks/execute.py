"""Execute the notebooks of this folder and store their outputs in them.

The documentation site shows the notebooks with the outputs stored in the
files (myst-nb, ``nb_execution_mode = "off"`` in docs/conf.py); this is the
command that writes those outputs, run from the repository root after a
notebook or the package changed::

    python notebooks/execute.py                   # every notebook of notebooks/
    python notebooks/execute.py notebooks/plant.ipynb

Each notebook runs top to bottom in a fresh kernel (nbclient, the ``test``
extra) that imports this checkout's erectctl, in a temporary working folder
(what a notebook writes, ``design.toml``, stays out of the repository).
Figures are PNG at :data:`erectctl.figures.NOTEBOOK_DPI` (a matplotlibrc
for the kernel), stored with a palette of 256 colours when that is smaller
and the image is opaque (line plots lose nothing visible; the open-loop
figure of plant.ipynb goes from about 320 to 110 KiB), so the files stay
small.  The SHA-256 of the code cells'
sources is stored in the notebook's metadata (``metadata.erectctl.
sources_sha256``): tests/test_notebooks.py refuses a notebook whose code
changed since its outputs were stored.  A notebook is written only when its
execution succeeded, atomically (a reader, or a Ctrl-C, never leaves a
half-written file); one that fails is left as it was and named, and the
exit status is 1.  Ctrl-C stops after one line; the notebooks written
before it keep their new outputs.
"""

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:              # this checkout's erectctl, installed or not
    sys.path.insert(0, str(ROOT))

__all__ = ["METADATA_KEY", "sources_digest", "execute", "main"]

#: The key of the notebook metadata this command writes.
METADATA_KEY = "erectctl"


def sources_digest(nb):
    """SHA-256 (hex) of the sources of the code cells of ``nb``, in order.

    The outputs belong to exactly these sources; markdown cells and cell
    metadata do not change them.
    """
    sources = [cell.source for cell in nb.cells if cell.cell_type == "code"]
    return hashlib.sha256(json.dumps(sources).encode("utf-8")).hexdigest()


def _kernel_env(folder):
    """Environment of the kernel: this checkout first on the path, the figures'
    resolution from a matplotlibrc in ``folder``."""
    from erectctl.figures import NOTEBOOK_DPI
    rc = Path(folder) / "matplotlibrc"
    rc.write_text(f"figure.dpi: {NOTEBOOK_DPI}\nsavefig.dpi: figure\n", encoding="utf-8")
    return dict(os.environ, MATPLOTLIBRC=str(rc),
                PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _compact_png(data):
    """The base64 PNG ``data`` as a 256-colour palette PNG, if it is opaque and that
    is smaller; else ``data``."""
    import base64
    import io

    from PIL import Image
    raw = base64.b64decode(data)
    with Image.open(io.BytesIO(raw)) as image:
        if image.mode == "RGBA" and image.getextrema()[3][0] < 255:
            return data                        # transparent pixels: kept as drawn
        buf = io.BytesIO()
        image.convert("RGB").quantize(colors=256, dither=Image.Dither.NONE).save(
            buf, format="png", optimize=True)
    small = buf.getvalue()
    return base64.b64encode(small).decode("ascii") + "\n" if len(small) < len(raw) else data


def execute(path, *, timeout=900):
    """Run the notebook ``path`` in a fresh kernel and return it with its outputs and
    :func:`sources_digest` in its metadata; the file is not written.

    Raises nbclient's ``CellExecutionError`` when a cell fails.
    """
    import nbformat
    from nbclient import NotebookClient
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory(prefix="erectctl-notebook-") as folder:
        cwd = Path(folder) / "cwd"
        cwd.mkdir()
        client = NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                record_timing=False,
                                resources={"metadata": {"path": str(cwd)}})
        client.execute(env=_kernel_env(folder))
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            if "image/png" in output.get("data", {}):
                output["data"]["image/png"] = _compact_png(output["data"]["image/png"])
    nb.metadata[METADATA_KEY] = {"sources_sha256": sources_digest(nb)}
    return nb


def _write(path, nb):
    import nbformat
    from erectctl._io import atomic_write_text
    atomic_write_text(path, nbformat.writes(nb) + "\n")


def main(argv=None):
    """Execute the notebooks named (default every one of notebooks/) and store their
    outputs; return the exit status."""
    parser = argparse.ArgumentParser(prog="python notebooks/execute.py",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("notebooks", nargs="*", type=Path,
                        help="notebook files (default: every notebooks/*.ipynb)")
    args = parser.parse_args(argv)
    paths = args.notebooks or sorted(HERE.glob("*.ipynb"))
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        parser.error(f"no such notebook: {', '.join(missing)}")
    failed = []
    try:
        for path in paths:
            start = time.perf_counter()
            print(f"{path.name}: executing", flush=True)
            try:
                nb = execute(path)
            except Exception as exc:           # nbclient's CellExecutionError and kernel deaths
                failed.append(path.name)
                print(f"{path.name}: FAILED, left as it was: {str(exc).strip()[-2000:]}",
                      file=sys.stderr, flush=True)
                continue
            _write(path, nb)
            print(f"{path.name}: outputs stored in {time.perf_counter() - start:.0f} s, "
                  f"{path.stat().st_size / 1024:.0f} KiB", flush=True)
    except KeyboardInterrupt:
        print("interrupted: the notebooks written so far keep their new outputs, "
              "the others are unchanged", file=sys.stderr)
        return 130
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
