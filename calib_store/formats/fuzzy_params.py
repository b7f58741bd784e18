"""The fuzzy system as plain calibration parameters, for formats that only know parameters (DCM, CDFX, CSV).

=========================  ==============================  =========================================
name                       block                           content
=========================  ==============================  =========================================
``FZY_Mass_Sets``          FESTWERTEBLOCK 3 @ n (2-D)      one row ``a b c`` per set, unit of mass
``FZY_Grade_Sets``         FESTWERTEBLOCK 3 @ n            idem for the gradient
``FZY_Offset_Sets``        FESTWERTEBLOCK 3 @ n            idem for the shift-point offset
``FZY_Mass_Universe``      FESTWERTEBLOCK 2                ``lo hi``
``FZY_Grade_Universe``     FESTWERTEBLOCK 2
``FZY_Offset_Universe``    FESTWERTEBLOCK 2
``FZY_Rules``              FESTWERTEBLOCK n_mass @ n_grade  index of the offset set fired by rule [i][j]
``FZY_OutputResolution``   FESTWERT                        output universe step (offset unit)
=========================  ==============================  =========================================

Set and variable names travel in the ``LANGNAME`` of the ``*_Sets`` blocks, in the form
``Fuzzy sets of mass: S M B (rows a b c)``; the rule table's ``LANGNAME`` lists the offset sets it indexes.
A single-row sets table is still written as ``3 @ 1`` (a 2-D block) so that it reads back as a table.
"""

from __future__ import annotations

import re
from typing import Any

from calib_store.model import FuzzySet, FuzzySystem, FuzzyVariable, Parameter

GROUP = "FuzzyOffset"
VARS = (("mass", "Mass"), ("grade", "Grade"), ("offset", "Offset"))
RULES = "FZY_Rules"
RESOLUTION = "FZY_OutputResolution"
RESERVED_NAMES = frozenset(
    [f"FZY_{t}_Sets" for _, t in VARS] + [f"FZY_{t}_Universe" for _, t in VARS] + [RULES, RESOLUTION]
)
_SETS_RE = re.compile(r"^Fuzzy sets of (?P<var>\S+): (?P<sets>[^()]*?) \(")


def fuzzy_to_parameters(fz: FuzzySystem) -> list[Parameter]:
    """The reserved ``FZY_*`` parameters that encode ``fz`` (see module doc)."""
    out: list[Parameter] = []
    for attr, title in VARS:
        var: FuzzyVariable = getattr(fz, attr)
        names = " ".join(s.name for s in var.sets)
        out.append(
            Parameter(
                name=f"FZY_{title}_Sets",
                kind="array",
                group=GROUP,
                unit=var.unit,
                description=f"Fuzzy sets of {var.name}: {names} (rows a b c, triangular)",
                values=[[s.a, s.b, s.c] for s in var.sets],
            )
        )
        out.append(
            Parameter(
                name=f"FZY_{title}_Universe",
                kind="array",
                group=GROUP,
                unit=var.unit,
                description=f"Universe of {var.name} (lo hi)",
                values=[var.universe[0], var.universe[1]],
            )
        )
    index = {s.name: k for k, s in enumerate(fz.offset.sets)}
    out.append(
        Parameter(
            name=RULES,
            kind="array",
            group=GROUP,
            unit="-",
            description="Fuzzy rules: offset set index ("
            + " ".join(f"{k}={s.name}" for k, s in enumerate(fz.offset.sets))
            + "), rows gradient sets, columns mass sets",
            values=[[float(index.get(n, -1)) for n in row] for row in fz.rules],
        )
    )
    out.append(
        Parameter(
            name=RESOLUTION,
            kind="scalar",
            group=GROUP,
            unit=fz.offset.unit,
            description="Fuzzy output universe step",
            values=fz.output_resolution,
        )
    )
    return out


def _num(value: object, where: str) -> float:
    """``value`` as a number, or ``ValueError`` naming ``where`` (a text or a switch is not one)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: expected a number, found {value!r}")
    return float(value)


def _rows(p: Parameter) -> list[list[float]]:
    v = p.values
    if isinstance(v, list) and v and isinstance(v[0], list):
        return [[_num(x, p.name) for x in row] for row in v if isinstance(row, list)]
    if isinstance(v, list) and len(v) % 3 == 0:
        flat = [_num(x, p.name) for x in v]
        return [flat[k : k + 3] for k in range(0, len(flat), 3)]
    raise ValueError(f"{p.name}: expected rows of a b c")


def parameters_to_fuzzy(
    params: dict[str, Parameter], fallback: FuzzySystem | None = None
) -> tuple[FuzzySystem | None, list[str]]:
    """Rebuild the fuzzy system from the reserved parameters.

    Returns
    -------
    fuzzy : FuzzySystem or None
        None when the file has no ``FZY_*`` block at all.
    problems : list of str
        Readable reasons when the blocks are present but incomplete or inconsistent.
    """
    present = [n for n in RESERVED_NAMES if n in params]
    if not present:
        return None, []
    missing = sorted(RESERVED_NAMES - set(present))
    if missing:
        return None, [f"fuzzy system incomplete, missing {', '.join(missing)}"]
    try:
        variables = {}
        for attr, title in VARS:
            sp, up = params[f"FZY_{title}_Sets"], params[f"FZY_{title}_Universe"]
            rows = _rows(sp)
            m = _SETS_RE.match(sp.description or "")
            fb: FuzzyVariable | None = getattr(fallback, attr) if fallback is not None else None
            if m:
                var_name, names = m.group("var"), m.group("sets").split()
            elif fb is not None and len(fb.sets) == len(rows):
                var_name, names = fb.name, [s.name for s in fb.sets]
            else:
                var_name, names = attr, [f"S{k}" for k in range(len(rows))]
            if len(names) != len(rows):
                raise ValueError(f"FZY_{title}_Sets: {len(names)} set names for {len(rows)} rows")
            uv = up.values if isinstance(up.values, list) else [up.values]
            if len(uv) != 2 or isinstance(uv[0], list):
                raise ValueError(f"FZY_{title}_Universe: expected 2 values (lo hi)")
            variables[attr] = FuzzyVariable(
                name=var_name,
                unit=sp.unit,
                universe=(_num(uv[0], f"FZY_{title}_Universe"), _num(uv[1], f"FZY_{title}_Universe")),
                sets=[FuzzySet(name=n, a=r[0], b=r[1], c=r[2]) for n, r in zip(names, rows, strict=True)],
            )
        rp = params[RULES]
        rv = rp.values if isinstance(rp.values, list) else [rp.values]
        # a single gradient set is one flat row
        rule_rows = [row if isinstance(row, list) else [row] for row in rv] if rv and isinstance(rv[0], list) else [rv]
        offset_sets = variables["offset"].sets
        rules = []
        for i, row in enumerate(rule_rows):
            out_row = []
            for j, cell in enumerate(row):
                k = _num(cell, f"FZY_Rules[{i}][{j}]")
                if k != int(k) or not 0 <= int(k) < len(offset_sets):
                    raise ValueError(f"FZY_Rules[{i}][{j}] = {k} is not an offset set index")
                out_row.append(offset_sets[int(k)].name)
            rules.append(out_row)
        res = params[RESOLUTION].values
        if isinstance(res, list):
            raise ValueError("FZY_OutputResolution must be a scalar")
        kwargs: dict[str, Any] = {}  # FuzzySystem keywords (pydantic validates them)
        if fallback is not None:
            kwargs["defuzzify"] = fallback.defuzzify
        return FuzzySystem(
            mass=variables["mass"],
            grade=variables["grade"],
            offset=variables["offset"],
            rules=rules,
            output_resolution=_num(res, "FZY_OutputResolution"),
            **kwargs,
        ), []
    except (ValueError, TypeError, IndexError) as exc:
        return None, [str(exc)]
