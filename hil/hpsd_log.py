"""Reading hpsd's log lines (tracing's `key=value` fields) for the checks.

    fields(line)           the numeric fields of one line, as floats
    closing_summary(path)  the fields of hpsd's closing summary (`neutral sent`:
                           the whole run), or None if it has none
"""
import re

_FIELD = re.compile(r"(\w+)=(-?[0-9.]+(?:e-?\d+)?)\b")


def fields(line):
    return {k: float(v) for k, v in _FIELD.findall(line)}


def closing_summary(path):
    lines = [l for l in open(path) if "neutral sent" in l]
    return fields(lines[-1]) if lines else None
