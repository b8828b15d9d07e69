#!/usr/bin/env python3
"""Check every relative link in the repository's Markdown: README.md, docs/*.md, mazes/README.md.

Usage: check_links.py [ROOT]   (default: the folder above this script)

A link `[text](target)` or image `![alt](target)` outside code (fenced blocks and `inline code`)
whose target is not a URL must name a file or folder that exists, relative to the Markdown file;
a `#fragment` (alone, or after a .md target) must be one of that file's headings as GitHub spells
its anchors (lower case, punctuation dropped, spaces as hyphens, `-1`, `-2` for repeats). Prints
one line per broken link (`file:line: target: why`) and exits 1 if there is any.
"""
import os
import re
import sys

ROOT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
ROOT = os.path.normpath(ROOT)

LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^\s*(```|~~~)")


def prose_lines(path):
    """(line number, text) of each line outside fenced code, inline code removed."""
    fenced = False
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            if FENCE.match(line):
                fenced = not fenced
                continue
            if not fenced:
                yield n, re.sub(r"`[^`]*`", "``", line)


def anchors(path, cache={}):
    """GitHub's anchors for the headings of a Markdown file."""
    if path not in cache:
        seen, out = {}, set()
        fenced = False
        with open(path, encoding="utf-8") as f:
            for line in f:
                if FENCE.match(line):
                    fenced = not fenced
                    continue
                m = None if fenced else re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
                if not m:
                    continue
                slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
                k = seen.get(slug, 0)
                seen[slug] = k + 1
                out.add(slug if k == 0 else f"{slug}-{k}")
        cache[path] = out
    return cache[path]


def check(md):
    bad = []
    for n, text in prose_lines(md):
        for m in LINK.finditer(text):
            target = m.group(1)
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto:, ...
                continue
            path, _, frag = target.partition("#")
            dest = os.path.normpath(os.path.join(os.path.dirname(md), path)) if path else md
            rel = os.path.relpath(md, ROOT)
            if not os.path.exists(dest):
                bad.append(f"{rel}:{n}: {target}: no such file")
            elif frag and dest.endswith(".md") and frag not in anchors(dest):
                bad.append(f"{rel}:{n}: {target}: no heading with anchor #{frag}")
    return bad


def main():
    files = [os.path.join(ROOT, "README.md"), os.path.join(ROOT, "mazes", "README.md")]
    docs = os.path.join(ROOT, "docs")
    files += sorted(os.path.join(docs, f) for f in os.listdir(docs) if f.endswith(".md"))
    bad = [b for f in files if os.path.exists(f) for b in check(f)]
    for b in bad:
        print(b)
    if bad:
        sys.exit(1)
    print(f"check_links: every relative link in {len(files)} Markdown files resolves")


main()
