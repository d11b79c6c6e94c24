"""Gain files: every gain of the paper's controllers in one validated TOML file.

A :class:`GainSet` holds the gains of the model-based controllers
(:class:`~erectctl.controllers.gains.Gains`, TOML table ``[rise]``), of PID-CC
(:class:`~erectctl.controllers.gains.PIDGains`, ``[pid]``) and of the
adaptive allocation
(:class:`~erectctl.controllers.adaptive_allocation.AllocationAdaptation`,
``[allocation]``).  Missing tables and fields take their defaults; unknown
ones, wrong types and values outside a field's range are refused with a
:class:`~erectctl.errors.ParameterError` that names the field.
``erectctl gains --write FILE`` writes the template (every field with its
unit and meaning), and ``--gains FILE`` gives it to the commands.

:func:`coerce_gains` is the one place that turns what a user passes as
``gains=`` (a GainSet, the right dataclass, or a dict of fields) into the
dataclass a controller needs, and refuses the wrong kind.

Layer: controllers.

Examples
--------
>>> from erectctl.controllers.gainfile import GainSet
>>> g = GainSet.from_toml("[rise]\\nk1 = 12.0\\n")
>>> g.rise.k1, g.pid.kP
(12.0, 40.0)
"""

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

from .._io import atomic_write_text
from ..errors import ParameterError
from ..model.parameters import parse_toml, read_text_file
from .adaptive_allocation import AllocationAdaptation
from .gains import CONTROLLER_NAMES, Gains, PIDGains

__all__ = ["GainSet", "coerce_gains", "GAIN_TABLES"]

#: TOML table -> (GainSet field, dataclass, what it is for).
GAIN_TABLES = {
    "rise": ("rise", Gains, "RISE-NN-TAS, RISE-TAS and RFC-TAS (Eqs. 21-49)"),
    "pid": ("pid", PIDGains, "PID-CC"),
    "allocation": ("allocation", AllocationAdaptation,
                   "the adaptive allocation of RISE-NN-TAS and RISE-TAS"),
}


def _build(cls, table, where):
    """An instance of the dataclass ``cls`` from the TOML table ``table``."""
    if not isinstance(table, dict):
        raise ParameterError(f"{where} must be a table of gains, got "
                             f"{type(table).__name__}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ParameterError(f"unknown gain(s) {', '.join(f'{where}.{k}' for k in unknown)}; "
                             f"known: {', '.join(known)}")
    values = {}
    for name, value in table.items():
        default = known[name].default
        if dataclasses.is_dataclass(default) and isinstance(value, dict):
            value = _build(type(default), value, f"{where}.{name}")
        values[name] = value
    try:
        return cls(**values)
    except ParameterError:
        raise                                     # it names the field already
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{where}: {exc}") from None


def _toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, int):
        return repr(value)
    return repr(float(value))


def _table_lines(name, obj, doc):
    lines = [f"[{name}]" + (f"  # {doc}" if doc else "")]
    nested = []
    for f in fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            nested.append((f"{name}.{f.name}", value, f.metadata.get("doc", "")))
            continue
        meta = f.metadata
        note = f"[{meta['unit']}] {meta['doc']}" if "unit" in meta else meta.get("doc", "")
        if "unit" not in meta and "choices" in meta:
            note = f"[{' | '.join(meta['choices'])}] {meta.get('doc', '')}"
        if value is None:
            # TOML has no null: a field left at None (derived) is written as a comment
            lines.append(f"# {f.name} = (derived)" + (f"  # {note}" if note else ""))
            continue
        lines.append(f"{f.name} = {_toml_value(value)}" + (f"  # {note}" if note else ""))
    lines.append("")
    for sub, value, sub_doc in nested:
        lines += _table_lines(sub, value, sub_doc)
    return lines


@dataclass(frozen=True)
class GainSet:
    """The gains of every paper controller (and the adaptive allocation).

    Parameters
    ----------
    rise : Gains
        RISE-NN-TAS, RISE-TAS and RFC-TAS.
    pid : PIDGains
        PID-CC.
    allocation : AllocationAdaptation
        The adaptive allocation (used with ``allocation="adaptive"``).
    """

    rise: Gains = field(default_factory=Gains)
    pid: PIDGains = field(default_factory=PIDGains)
    allocation: AllocationAdaptation = field(default_factory=AllocationAdaptation)

    def __post_init__(self):
        for table, (name, cls, _doc) in GAIN_TABLES.items():
            value = getattr(self, name)
            if isinstance(value, dict):
                value = _build(cls, value, table)
                object.__setattr__(self, name, value)
            if not isinstance(value, cls):
                raise ParameterError(f"GainSet.{name} must be an erectctl.{cls.__name__}, got "
                                     f"{type(value).__name__}")

    def for_controller(self, kind: str) -> Gains | PIDGains:
        """The gains of the paper's controller ``kind`` (:class:`Gains` or :class:`PIDGains`)."""
        if kind not in CONTROLLER_NAMES:
            raise ParameterError(f"unknown controller {kind!r}; choose one of "
                                 f"{', '.join(CONTROLLER_NAMES)}")
        return self.pid if kind == "PID-CC" else self.rise

    @classmethod
    def from_dict(cls, data: Mapping[str, object], source: str = "gain file") -> "GainSet":
        """A GainSet from ``{table: {field: value}}``; missing tables take their defaults."""
        if not isinstance(data, dict):
            raise ParameterError(f"{source}: gains must be a table, got {type(data).__name__}")
        unknown = sorted(set(data) - set(GAIN_TABLES))
        if unknown:
            raise ParameterError(f"{source}: unknown table(s) {', '.join(unknown)}; known: "
                                 f"{', '.join(GAIN_TABLES)}")
        built = {}
        for table, value in data.items():
            name, klass, _doc = GAIN_TABLES[table]
            try:
                built[name] = _build(klass, value, table)
            except ParameterError as exc:
                raise ParameterError(f"{source}: {exc}") from None
        return cls(**built)

    @classmethod
    def from_toml(cls, path_or_text: str | os.PathLike[str]) -> "GainSet":
        """Read a gain file (a path), or TOML text containing a table header or ``=``.

        Raises
        ------
        ParameterError
            Unreadable, non-UTF-8, oversized or malformed files, unknown tables
            or fields, wrong types, values outside their ranges.
        """
        text = str(path_or_text)
        if isinstance(path_or_text, str) and ("=" in text or "[" in text or "\n" in text):
            return cls.from_dict(parse_toml(text, "gain text"), "gain text")
        data = parse_toml(read_text_file(path_or_text, "gain file"), str(path_or_text))
        return cls.from_dict(data, str(path_or_text))

    def to_dict(self) -> dict[str, dict[str, object]]:
        """``{table: {field: value}}`` (nested dataclasses as tables), the inverse of
        :meth:`from_dict` for the tables a gain file can hold."""
        return {table: dataclasses.asdict(getattr(self, name))
                for table, (name, _cls, _doc) in GAIN_TABLES.items()}

    def to_toml(self, path: str | os.PathLike[str] | None = None) -> str:
        """The gains as TOML (every field with its unit and meaning); written to ``path``
        (atomically) if given.  ``GainSet.from_toml(g.to_toml()) == g``."""
        lines = ["# erectctl gain file: the gains of the paper's controllers.",
                 "# Missing tables and fields take their defaults (the paper's gains).", ""]
        for table, (name, _cls, doc) in GAIN_TABLES.items():
            lines += _table_lines(table, getattr(self, name), doc)
        text = "\n".join(lines)
        if path is not None:
            atomic_write_text(path, text)
        return text


def coerce_gains(kind: str, gains: object) -> Gains | PIDGains:
    """The gains dataclass the paper's controller ``kind`` needs, from what a user gave.

    Parameters
    ----------
    kind : str
        One of the paper's controllers.
    gains : None, GainSet, Gains, PIDGains or dict
        None: the defaults; a :class:`GainSet`: its table for ``kind``; a
        dict: the fields of the dataclass ``kind`` needs.

    Raises
    ------
    ParameterError
        For gains of the wrong kind (e.g. :class:`Gains` for PID-CC), unknown
        fields of a dict, or anything else.
    """
    need = PIDGains if kind == "PID-CC" else Gains
    if gains is None:
        return need()
    if isinstance(gains, GainSet):
        return gains.for_controller(kind)
    if isinstance(gains, dict):
        return _build(need, gains, "pid" if need is PIDGains else "gains")
    if isinstance(gains, need):
        return gains
    other = "Gains" if need is PIDGains else "PIDGains"
    if isinstance(gains, (Gains, PIDGains)):
        raise ParameterError(f"{kind} needs erectctl.{need.__name__}, got erectctl.{other} "
                             f"(a GainSet holds both)")
    raise ParameterError(f"gains of {kind} must be an erectctl.{need.__name__}, an "
                         f"erectctl.GainSet or a dict of fields, got {type(gains).__name__}")
