"""Input contracts: what a node accepts on each input edge, written once as data.

An :class:`EdgeContract` lists, per field of a topic's message (or a node's parameter),
the accepted range and what happens otherwise. The node checks its inputs with it (the
topic path and the parameter path use the same :class:`Rule`, so both accept the same
values), and docs/faults.md's contract table is generated from the same objects
(``python -m cpg_bringup.contract_table``), so the table cannot drift from the checks.

:class:`Refusals` counts the refused inputs per reason; a node summarizes the counts on
``/diagnostics`` at its diagnostics period (never one message per refusal).

No rclpy here: plain values in, reasons (strings a person can act on) out.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
import math
from typing import Dict, Iterable, Optional, Sequence, Tuple

# Refusals kept for the /diagnostics summary: the counts per reason are exact; the text
# of the last refusal is kept per reason, cut to this length.
DETAIL_CHARS = 200


class Refused(ValueError):
    """An input refused by its contract: `reason` is the counter's key, str() the text."""

    def __init__(self, reason: str, text: str):
        super().__init__(text)
        self.reason = reason


@dataclass(frozen=True)
class Rule:
    """One field of an edge: its accepted range and what happens otherwise.

    ``lo``/``hi``: a closed numeric range (None: no bound on that side); non-finite values
    are outside every range. ``accepted`` and ``otherwise`` are the table's text; ``reason``
    is the refusal counter's key.
    """

    field: str
    accepted: str
    otherwise: str
    reason: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    unit: str = ''
    scale: float = 1.0          # value on this edge = value in `unit` * scale (deg -> rad)
    unit_range: Tuple[float, float] = (-math.inf, math.inf)

    def check(self, value, name: Optional[str] = None) -> Optional[str]:
        """None if `value` is accepted, else the reason (what was wrong, what is accepted)."""
        label = name or self.field
        try:
            v = float(value)
        except (TypeError, ValueError):
            return f'{label} = {value!r}: not a number; accepted {self.accepted}'
        if not math.isfinite(v):
            return f'{label} = {v}: must be finite; accepted {self.accepted}'
        if (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
            return f'{label} = {v:.6g}: out of range; accepted {self.accepted}'
        return None

    def check_all(self, values: Iterable, names: Optional[Sequence[str]] = None
                  ) -> Optional[str]:
        for i, v in enumerate(values):
            reason = self.check(v, f'{self.field}[{names[i] if names else i}]')
            if reason is not None:
                return reason
        return None

    def require(self, value, name: Optional[str] = None) -> None:
        """Raise :class:`Refused` (this rule's reason) unless `value` is accepted."""
        text = self.check(value, name)
        if text is not None:
            raise Refused(self.reason, text)

    def require_all(self, values: Iterable, names: Optional[Sequence[str]] = None) -> None:
        text = self.check_all(values, names)
        if text is not None:
            raise Refused(self.reason, text)

    @property
    def range_in_unit(self) -> Tuple[float, float]:
        """(lo, hi) in `unit`, as a parameter descriptor gives them (deg for angles)."""
        return self.unit_range


def numeric(field: str, lo: float, hi: float, unit: str, otherwise: str, reason: str,
            scale: float = 1.0, what: str = '') -> Rule:
    """A closed numeric range [lo, hi] in `unit` (times `scale` on the edge)."""
    text = f'{_g(lo)} to {_g(hi)}' + (f' {unit}' if unit else '')
    if scale != 1.0:
        text += ' (in rad on the topic)'
    if what:
        text += f'; {what}'
    return Rule(field, text, otherwise, reason, lo * scale, hi * scale, unit, scale,
                (float(lo), float(hi)))


def text_rule(field: str, accepted: str, otherwise: str, reason: str) -> Rule:
    """A rule the node checks itself (names, sizes, time), described for the table."""
    return Rule(field, accepted, otherwise, reason)


def _g(x: float) -> str:
    return f'{x:.6g}'


@dataclass(frozen=True)
class EdgeContract:
    """The contract of one input edge (a topic or a node's parameters)."""

    edge: str                   # e.g. 'cpg_parameters (topic) -> cpg_network'
    msg_type: str
    rules: Tuple[Rule, ...]
    note: str = ''

    def rule(self, field: str) -> Rule:
        for r in self.rules:
            if r.field == field:
                return r
        raise KeyError(field)

    @property
    def reasons(self) -> Tuple[str, ...]:
        out = []
        for r in self.rules:
            if r.reason not in out:
                out.append(r.reason)
        return tuple(out)

    def markdown(self) -> str:
        lines = [f'### {self.edge} ({self.msg_type})', '']
        if self.note:
            lines += [self.note, '']
        lines += ['| field | accepted | otherwise | counted as |', '| --- | --- | --- | --- |']
        for r in self.rules:
            lines.append(f'| `{r.field}` | {r.accepted} | {r.otherwise} | `{r.reason}` |')
        return '\n'.join(lines) + '\n'


def check_size(label: str, n: int, most: int) -> Optional[str]:
    """A size bound, checked before any work is done on the values."""
    if n > most:
        return f'{label} has {n} entries; at most {most} are accepted'
    return None


def check_text(label: str, text: str, most: int) -> Optional[str]:
    if len(text) > most:
        return f'{label} is {len(text)} characters long; at most {most} are accepted'
    return None


@dataclass
class Refusals:
    """Refused inputs counted per reason, for the periodic /diagnostics summary."""

    reasons: Sequence[str] = ()
    counts: Counter = field(default_factory=Counter)
    last: Dict[str, str] = field(default_factory=dict)
    last_reason: str = ''

    def __post_init__(self):
        for r in self.reasons:
            self.counts.setdefault(r, 0)

    def refuse(self, reason: str, detail: str = '') -> None:
        self.counts[reason] += 1
        self.last_reason = reason
        if detail:
            self.last[reason] = detail[:DETAIL_CHARS]

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def summary(self) -> str:
        """'N refused: reason n, ...' (empty when nothing was refused)."""
        if not self.total:
            return ''
        parts = ', '.join(f'{k} {v}' for k, v in self.counts.items() if v)
        last = self.last.get(self.last_reason, self.last_reason)
        return f'{self.total} refused ({parts}); last: {last}'

    def key_values(self, prefix: str = 'refused_') -> list:
        kv = [(f'{prefix}total', str(self.total))]
        kv += [(f'{prefix}{k}', str(v)) for k, v in self.counts.items()]
        return kv
