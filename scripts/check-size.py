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


def strip(line: str) -> str:
    """The line without string/char literals and // comments (enough to count braces)."""
    line = re.sub(r'"(\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(\\.|[^'\\])'", "''", line)
    return line.split('//', 1)[0]


def functions(path: Path):
    lines = path.read_text().splitlines()
    i = 0
    while i < len(lines):
        m = FN.match(lines[i])
        if not m or lines[i].lstrip().startswith('//'):
            i += 1
            continue
        # Find the body's opening brace (the signature may span lines; `;` ends a declaration).
        j, depth, opened = i, 0, False
        while j < len(lines):
            code = strip(lines[j])
            if not opened and ';' in code and '{' not in code:
                break
            for c in code:
                if c == '{':
                    depth += 1
                    opened = True
                elif c == '}':
                    depth -= 1
            if opened and depth <= 0:
                break
            j += 1
        if opened:
            yield m.group(7), i + 1, j - i + 1
        i += 1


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
