"""The report's document: HTML and Markdown built side by side, figures copied next to them."""

from __future__ import annotations

import html
import shutil
from pathlib import Path
from typing import Any

STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
         "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;"
         "text-align:right}img{max-width:100%}figure{margin:1em 0}figcaption{color:#555;font-size:90%}"
         "pre{background:#f6f6f6;padding:8px;overflow-x:auto}")


def cell_text(v: Any) -> str:
    """A table cell: floats to 4 significant digits, NaN and None as ``–`` (no value)."""
    if isinstance(v, float):
        return "–" if v != v else f"{v:.4g}"  # NaN: no value (e.g. a gain over a 0 m/s baseline)
    return "–" if v is None else str(v)


class ReportDoc:
    """Builds the HTML and the Markdown versions side by side.

    ``root`` is the run directory (figure names are their paths relative to it), ``out`` the report directory;
    figures and linked files are copied into ``out/figures/`` so that the report is self-contained.
    """

    def __init__(self, root: Path, out: Path) -> None:
        self.root, self.out = root.resolve(), out
        self.html: list[str] = []
        self.md: list[str] = []
        (out / "figures").mkdir(parents=True, exist_ok=True)

    def h(self, level: int, text: str) -> None:
        self.html.append(f"<h{level}>{html.escape(text)}</h{level}>")
        self.md.append(f"{'#' * level} {text}\n")

    def p(self, text: str) -> None:
        self.html.append(f"<p>{html.escape(text)}</p>")
        self.md.append(text + "\n")

    def pre(self, text: str) -> None:
        """Text shown as it is (a Markdown table in the Markdown twin, preformatted in HTML)."""
        self.html.append("<pre>" + html.escape(text) + "</pre>")
        self.md.append(text + "\n")

    def missing(self, what: str, how: str) -> None:
        self.p(f"Not run yet: {what} (`{how}`).")

    def table(self, header: list[str], rows: list[list[Any]]) -> None:
        cells = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(cell_text(c))}</td>" for c in r) + "</tr>" for r in rows)
        self.html.append(f"<table><thead><tr>{cells}</tr></thead><tbody>{body}</tbody></table>")
        self.md.append("| " + " | ".join(header) + " |\n|" + "---|" * len(header) + "\n"
                       + "".join("| " + " | ".join(cell_text(c) for c in r) + " |\n" for r in rows))

    def figure(self, path: Path, caption: str) -> None:
        """The figure at ``path``, copied; nothing when it does not exist."""
        if not path.is_file():
            return
        name = self._name(path)
        shutil.copyfile(path, self.out / "figures" / name)
        self.html.append(f'<figure><img src="figures/{name}" alt="{html.escape(caption)}">'
                         f"<figcaption>{html.escape(caption)}</figcaption></figure>")
        self.md.append(f"![{caption}](figures/{name})\n")

    def _name(self, path: Path) -> str:
        path = path.resolve()
        try:
            return "_".join(path.relative_to(self.root).parts)
        except ValueError:
            return path.name

    def link(self, path: Path, text: str) -> None:
        """A link to a copy of the file at ``path``; nothing when it does not exist."""
        if path.is_file():
            name = self._name(path)
            shutil.copyfile(path, self.out / "figures" / name)
            self.html.append(f'<p><a href="figures/{name}">{html.escape(text)}</a></p>')
            self.md.append(f"[{text}](figures/{name})\n")

    def page(self, title: str) -> str:
        """The whole HTML page."""
        return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
                f"</title><style>{STYLE}</style></head><body>" + "\n".join(self.html) + "</body></html>")

    def markdown(self) -> str:
        return "\n".join(self.md)
