#!/usr/bin/env python3
"""Check the links of README.md, python/README.md and docs/*.md (Python 3 standard library only).

Every Markdown link `[text](target)`, image `![alt](target)`, reference definition
`[label]: target` and HTML `src=` / `href=` attribute is checked:

* a relative target must name a file or folder inside the repository;
* its `#anchor` part must match a heading of the target Markdown file (GitHub slugs:
  lowercase, punctuation other than `-` and `_` dropped, spaces to `-`, unicode letters
  kept, `-1`, `-2`, ... for repeated headings);
* external links (http, https, mailto and any other `scheme:`) are skipped.

Links inside fenced code blocks and inline code spans are ignored, as GitHub does not
render them. Exits 1 and lists the broken links, 0 when all resolve.

Usage: python3 scripts/check_links.py [FILE.md ...]   (default: README.md python/README.md docs/*.md)
"""

import glob
import os
import re
import sys
import unicodedata
from urllib.parse import unquote

ROOT = os.path.realpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
INLINE_CODE = re.compile(r"(`+)(?:.+?)\1")
# [text](target) and ![alt](target); the text may hold one level of brackets (an image).
INLINE_LINK = re.compile(r"!?\[((?:[^\[\]]|\[[^\[\]]*\])*)\]\(\s*(<[^>]*>|[^()\s]*(?:\([^()\s]*\)[^()\s]*)*)(?:\s+(?:\"[^\"]*\"|'[^']*'|\([^)]*\)))?\s*\)")
REF_DEF = re.compile(r"^ {0,3}\[([^\]]+)\]:\s*(<[^>]*>|\S+)")
HTML_ATTR = re.compile(r"""<(?:img|a|source)\b[^>]*?\b(?:src|href)\s*=\s*["']([^"']+)["']""", re.I)
HEADING_ATX = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.*?)[ \t]*#*[ \t]*$")
HEADING_SETEXT = re.compile(r"^ {0,3}(=+|-+)[ \t]*$")
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def strip_code(lines, inline=True):
    """The lines with fenced code blocks blanked and (if `inline`) inline code spans removed."""
    out, fence = [], None
    for line in lines:
        m = FENCE.match(line)
        if fence is None and m:
            fence = m.group(1)[0] * len(m.group(1))
            out.append("")
            continue
        if fence is not None:
            if line.strip().startswith(fence) and set(line.strip()) <= {fence[0]}:
                fence = None
            out.append("")
            continue
        out.append(INLINE_CODE.sub("", line) if inline else line)
    return out


def heading_text(raw):
    """The text GitHub renders for a heading's Markdown source."""
    text = re.sub(r"!?\[((?:[^\[\]]|\[[^\[\]]*\])*)\]\([^)]*\)", r"\1", raw)  # links: their text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML tags
    text = re.sub(r"(`+)(.+?)\1", r"\2", text)  # code spans: their content
    return text


def slug(text):
    """GitHub's anchor for a heading text."""
    out = []
    for ch in text.lower():
        cat = unicodedata.category(ch)
        if ch in "-_" or cat[0] in "LNM" or cat == "Pc":
            out.append(ch)
        elif ch == " ":
            out.append("-")
        # every other character (punctuation, symbols, other spaces) is dropped
    return "".join(out)


_anchors = {}


def anchors(path):
    """The anchors of a Markdown file's headings."""
    if path in _anchors:
        return _anchors[path]
    with open(path, encoding="utf-8") as f:
        lines = strip_code(f.read().split("\n"), inline=False)
    seen, result = {}, set()
    prev = ""
    for line in lines:
        m = HEADING_ATX.match(line)
        text = None
        if m:
            text = m.group(2)
        elif HEADING_SETEXT.match(line) and prev.strip() and not prev.startswith((" " * 4, "\t")):
            text = prev.strip()
        if text is not None:
            base = slug(heading_text(text))
            n = seen.get(base, 0)
            seen[base] = n + 1
            result.add(base if n == 0 else f"{base}-{n}")
        prev = line
    # explicit HTML anchors: <a name="x"> or id="x"
    with open(path, encoding="utf-8") as f:
        for m in re.finditer(r"""<[^>]+\b(?:name|id)\s*=\s*["']([^"']+)["']""", f.read()):
            result.add(m.group(1))
    _anchors[path] = result
    return result


def targets(path):
    """(line number, target) of every link in a Markdown file."""
    with open(path, encoding="utf-8") as f:
        lines = strip_code(f.read().split("\n"))
    for n, line in enumerate(lines, 1):
        for m in INLINE_LINK.finditer(line):
            yield n, m.group(2)
        m = REF_DEF.match(line)
        if m:
            yield n, m.group(2)
        for m in HTML_ATTR.finditer(line):
            yield n, m.group(1)
    # links whose text wraps onto the next line: join each paragraph and look again
    text = "\n".join(lines)
    for m in re.finditer(r"!?\[((?:[^\[\]]|\[[^\[\]]*\])*)\]\(([^()\s]*)\)", text):
        if "\n" in m.group(1):
            yield text.count("\n", 0, m.start()) + 1, m.group(2)


def check(path):
    """The broken links of one file, as messages."""
    broken = []
    rel = os.path.relpath(path, ROOT)
    for n, target in targets(path):
        target = target.strip()
        if target.startswith("<") and target.endswith(">"):
            target = target[1:-1]
        if not target or SCHEME.match(target):
            continue
        file_part, _, anchor = target.partition("#")
        file_part = unquote(file_part)
        if file_part.startswith("/"):
            broken.append(f"{rel}:{n}: {target}: absolute path")
            continue
        dest = os.path.realpath(os.path.join(os.path.dirname(path), file_part)) if file_part else path
        if dest != ROOT and not dest.startswith(ROOT + os.sep):
            broken.append(f"{rel}:{n}: {target}: outside the repository")
            continue
        if not os.path.exists(dest):
            broken.append(f"{rel}:{n}: {target}: no such file")
            continue
        if anchor:
            if os.path.isdir(dest) or not dest.lower().endswith((".md", ".markdown")):
                broken.append(f"{rel}:{n}: {target}: anchor on a file that is not Markdown")
            elif unquote(anchor) not in anchors(dest):
                broken.append(f"{rel}:{n}: {target}: no heading with the anchor #{anchor} in {os.path.relpath(dest, ROOT)}")
    return broken


def main(argv):
    files = argv or [os.path.join(ROOT, "README.md"), os.path.join(ROOT, "python", "README.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))
    broken, count = [], 0
    for path in files:
        path = os.path.realpath(path)
        if not os.path.exists(path):
            broken.append(f"{path}: no such file")
            continue
        count += 1
        broken += check(path)
    if broken:
        print(f"check_links: {len(broken)} broken link(s) in {count} file(s):")
        for b in broken:
            print("  " + b)
        return 1
    print(f"check_links: all links resolve ({count} files)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
