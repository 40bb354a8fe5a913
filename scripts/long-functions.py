#!/usr/bin/env python3
"""List Rust functions longer than one screen (issue 20: no function over ~60 lines
without a reason written above it).

usage: scripts/long-functions.py [--max N] [--all] [--no-tests] [PATH ...]
       (default PATHs: crates nodes src; default N: 60)

A function's length is from its `fn` line to its closing brace, counted by matching
braces outside comments, strings and char literals. A function whose doc or comment
block just above it contains `long-function:` states why it stays long; it is listed
as "explained" (with --all) and not counted. Exit status: 0 always (a report, not a
gate); the last line says how many are over without a reason.
"""

import argparse
import os
import re
import sys

FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+\"[^\"]*\"\s+)?fn\s+(\w+)")
REASON = "long-function:"


def strip_code(text):
    """The text with comments, strings and char literals blanked (newlines kept), so
    braces can be counted."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        nxt = text[i + 1] if i + 1 < n else ""
        if c == "/" and nxt == "/":
            while i < n and text[i] != "\n":
                i += 1
            continue
        if c == "/" and nxt == "*":
            depth = 1
            i += 2
            while i < n and depth:
                if text.startswith("/*", i):
                    depth += 1
                    i += 2
                elif text.startswith("*/", i):
                    depth -= 1
                    i += 2
                else:
                    out.append("\n" if text[i] == "\n" else " ")
                    i += 1
            continue
        m = re.match(r'(b?r)(#*)"', text[i:]) if c in "rb" and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")) else None
        if m:
            end = '"' + m.group(2)
            j = text.find(end, i + len(m.group(0)))
            j = n if j < 0 else j + len(end)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
            continue
        if c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append(re.sub(r"[^\n]", " ", text[i : j + 1]))
            i = j + 1
            continue
        if c == "'":
            m = re.match(r"'(\\.[^']*|[^\\'])'", text[i:])
            if m:
                out.append(" " * len(m.group(0)))
                i += len(m.group(0))
                continue
        out.append(c)
        i += 1
    return "".join(out)


def functions(path):
    with open(path, encoding="utf-8") as f:
        raw = f.read()
    lines = raw.split("\n")
    code = strip_code(raw).split("\n")
    result = []
    for start, line in enumerate(code):
        m = FN.match(line)
        if not m:
            continue
        depth, opened, end = 0, False, None
        for k in range(start, len(code)):
            for ch in code[k]:
                if ch == "{":
                    depth += 1
                    opened = True
                elif ch == "}":
                    depth -= 1
                elif ch == ";" and not opened and depth == 0:
                    end = -1  # a declaration without a body
                    break
                if opened and depth == 0:
                    end = k
                    break
            if end is not None:
                break
        if end is None or end < 0:
            continue
        above = []
        k = start - 1
        while k >= 0 and re.match(r"^\s*(//|#\[)", lines[k]):
            above.append(lines[k])
            k -= 1
        explained = any(REASON in a for a in above)
        result.append((path, start + 1, m.group(7), end - start + 1, explained))
    return result


def rust_files(roots):
    for root in roots:
        if os.path.isfile(root):
            yield root
            continue
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = [d for d in dirnames if d not in ("target", "vendor", ".git")]
            for name in sorted(filenames):
                if name.endswith(".rs"):
                    yield os.path.join(dirpath, name)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--max", type=int, default=60, help="longest allowed length in lines (60)")
    ap.add_argument("--all", action="store_true", help="also list the explained ones")
    ap.add_argument("--no-tests", action="store_true", help="skip tests/, benches/ and examples/ folders")
    ap.add_argument("paths", nargs="*", default=["crates", "nodes", "src"])
    args = ap.parse_args()
    found = []
    skipped = ("/tests/", "/benches/", "/examples/")
    for path in rust_files(args.paths):
        if args.no_tests and any(d in "/" + path for d in skipped):
            continue
        found += [f for f in functions(path) if f[3] > args.max]
    found.sort(key=lambda f: -f[3])
    unexplained = 0
    for path, line, name, length, explained in found:
        if explained and not args.all:
            continue
        unexplained += not explained
        mark = " (explained)" if explained else ""
        print(f"{length:5d}  {path}:{line}  {name}{mark}")
    print(f"{unexplained} function(s) over {args.max} lines without a reason")
    return 0


if __name__ == "__main__":
    sys.exit(main())
