"""report.md as one self-contained HTML page (figures inlined as base64 PNG): it needs no server, no
network and no files beside it. Renders only the Markdown the report itself writes: headings,
paragraphs, bullet lists, pipe tables, images, `code` and HTML comments."""
from __future__ import annotations

import base64
import html
import re

STYLE = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;line-height:1.4}"
         "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.2em .5em}"
         "th{background:#eee}img{max-width:100%}figure{margin:1em 0}figcaption{font-size:.9em;color:#444}"
         "code{background:#f4f4f4;padding:0 .2em}")
IMAGE = re.compile(r"!\[(.*)\]\((.*)\)$")


def _inline(text: str) -> str:
    return re.sub(r"`([^`]*)`", r"<code>\1</code>", html.escape(text, quote=False))


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _table(lines: list[str]) -> str:
    head = "".join(f"<th>{_inline(c)}</th>" for c in _cells(lines[0]))
    body = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in _cells(r)) + "</tr>" for r in lines[2:])
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _block(lines: list[str], images: dict[str, bytes]) -> str:
    first = lines[0]
    if first.startswith("<!--"):
        return first
    if first.startswith("#"):
        level = len(first) - len(first.lstrip("#"))
        return f"<h{level}>{_inline(first[level:].strip())}</h{level}>"
    if first.startswith("|"):
        return _table(lines)
    if first.startswith("- "):
        return "<ul>" + "".join(f"<li>{_inline(x[2:])}</li>" for x in lines) + "</ul>"
    m = IMAGE.match(first)
    if m:
        caption, name = m.groups()
        src = f"data:image/png;base64,{base64.b64encode(images[name]).decode()}"
        return (f'<figure><img src="{src}" alt="{html.escape(caption)}">'
                f"<figcaption>{_inline(caption)}</figcaption></figure>")
    return f"<p>{_inline(' '.join(lines))}</p>"


def to_html(markdown: str, images: dict[str, bytes], title: str) -> str:
    """The page: each blank-line-separated block of ``markdown`` rendered, each image inlined."""
    blocks, cur = [], []
    for line in markdown.splitlines() + [""]:
        if line.strip():
            cur.append(line)
        elif cur:
            blocks.append(cur)
            cur = []
    body = "\n".join(_block(b, images) for b in blocks)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{STYLE}</style></head><body>\n{body}\n</body></html>\n")
