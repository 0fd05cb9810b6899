#!/usr/bin/env python3
"""Checks every relative link of the documentation: the file or folder exists, and an
#anchor names a heading of the target page (GitHub's rule: lower case, punctuation dropped,
spaces to hyphens).

    python3 docs/data/check_links.py          # README.md, docs/*.md, docs/results/*.md, docs/data/**/*.md

Prints each broken link as FILE: TARGET (why) and exits 1 if there is one. Links in code
(indented blocks, fences, `inline`) are not links. Stdlib only.
"""
import glob, os, re, sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)|<img [^>]*src=\"([^\"]+)\"|<a [^>]*href=\"([^\"]+)\"")


def slugs(path: str) -> set:
    """The anchors of a page's headings (GitHub keeps the text of inline code in them)."""
    seen, out = {}, set()
    fenced = False
    for line in open(path).read().splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        m = None if fenced else re.match(r"#{1,6}\s+(.*)", line)
        if m:
            title = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", m.group(1).replace("`", ""))
            slug = re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def main() -> int:
    pages = [os.path.join(ROOT, "README.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))
    pages += sorted(glob.glob(os.path.join(ROOT, "docs", "results", "*.md")))
    pages += sorted(glob.glob(os.path.join(ROOT, "docs", "data", "**", "*.md"), recursive=True))
    bad = 0
    for page in pages:
        fenced = False
        for line in open(page).read().splitlines():
            if line.lstrip().startswith("```"):
                fenced = not fenced
            if fenced or line.startswith("    "):
                continue
            line = re.sub(r"`[^`]*`", "", line)
            for m in LINK.finditer(line):
                target = next(g for g in m.groups() if g)
                if re.match(r"[a-z]+:", target):
                    continue
                path, _, anchor = target.partition("#")
                full = os.path.normpath(os.path.join(os.path.dirname(page), path)) if path else page
                why = None
                if not os.path.exists(full):
                    why = "no such file"
                elif anchor and full.endswith(".md") and anchor not in slugs(full):
                    why = "no such heading"
                if why:
                    bad += 1
                    print(f"{os.path.relpath(page, ROOT)}: {target} ({why})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
