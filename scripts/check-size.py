#!/usr/bin/env python3
"""Fails on a function over 80 lines or a file over 700 lines in src/ (formatted code; tests
modules count towards their file, not as functions). Prints the offenders, largest first.

    scripts/check-size.py            # the limits
    scripts/check-size.py --report   # every function over 60 lines, and file sizes, no failure
"""
import re
import sys
from pathlib import Path

MAX_FN, MAX_FILE = 80, 700
FN = re.compile(r'^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+"[^"]*"\s+)?fn\s+(\w+)')


def functions(path: Path):
    """(name, first line, length) of every function with a body. The code is rustfmt-formatted,
    so a body ends at the first later line that is the signature's indentation plus `}`
    (counting braces instead would trip over braces in strings, chars and format specs)."""
    lines = path.read_text().splitlines()
    for i, line in enumerate(lines):
        m = FN.match(line)
        if not m or line.lstrip().startswith('//'):
            continue
        indent = line[: len(line) - len(line.lstrip())]
        # The signature may span lines: it ends with `{` (a body), `;` (a declaration) or is a
        # whole one-line function.
        j = i
        while j < len(lines):
            code = lines[j].split('//', 1)[0].rstrip()
            if code.endswith('{') or code.endswith(';') or code.endswith('}'):
                break
            j += 1
        if j >= len(lines) or lines[j].split('//', 1)[0].rstrip().endswith(';'):
            continue
        if lines[j].rstrip().endswith('}') and j == i:
            yield m.group(7), i + 1, 1
            continue
        end = next((k for k in range(j + 1, len(lines)) if lines[k] == indent + '}'), None)
        if end is not None:
            yield m.group(7), i + 1, end - i + 1


def main() -> int:
    report = '--report' in sys.argv
    limit = 60 if report else MAX_FN
    bad = []
    for p in sorted(Path('src').rglob('*.rs')):
        n = len(p.read_text().splitlines())
        if n > MAX_FILE:
            bad.append((n, f'{p}: {n} lines (file limit {MAX_FILE})'))
        for name, line, length in functions(p):
            if length > limit:
                bad.append((length, f'{p}:{line}: fn {name} is {length} lines (limit {MAX_FN})'))
    for _, msg in sorted(bad, reverse=True):
        print(msg)
    if report:
        return 0
    if bad:
        print(f'check-size: {len(bad)} over the limits', file=sys.stderr)
        return 1
    print('check-size: every function <= 80 lines, every file <= 700 lines')
    return 0


if __name__ == '__main__':
    sys.exit(main())
