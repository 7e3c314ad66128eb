"""Rendering a report: the software versions, and Markdown to one self-contained HTML page."""

from __future__ import annotations

import base64
import html
import importlib.metadata
import platform
import re
import subprocess
from pathlib import Path

from .._version import __version__
from ..errors import UserError

__all__ = ["render_html", "versions"]


def versions() -> dict[str, str]:
    """flexantenna's version, Python's and its dependencies', and the git commit if any."""
    out = {"flexantenna": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "control", "matplotlib", "pyarrow", "dask", "distributed"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover
            out[pkg] = "not installed"
    try:
        here = Path(__file__).resolve().parent
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        if commit.returncode == 0:
            out["git_commit"] = commit.stdout.strip() + (
                " (modified)" if dirty.stdout.strip() else ""
            )
    except (OSError, subprocess.SubprocessError):  # pragma: no cover - no git
        pass
    return out


_HTML = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem;
       line-height: 1.45; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5rem 0 1rem; font-size: 0.85rem; }}
th, td {{ border: 1px solid #ccc; padding: 0.2rem 0.45rem; text-align: right; }}
th {{ background: #f2f2f2; }}
img {{ max-width: 100%; border: 1px solid #eee; }}
pre {{ background: #f7f7f7; padding: 0.6rem; overflow-x: auto; font-size: 0.8rem; }}
code {{ background: #f4f4f4; padding: 0 0.2rem; }}
</style></head><body>
{body}
</body></html>
"""


def render_html(markdown_text: str, base_dir: Path) -> str:
    """The report as one self-contained HTML page (figures embedded).

    Parameters
    ----------
    markdown_text : str
        The report.
    base_dir : Path
        What the figures' paths are relative to.
    """
    try:
        import markdown
    except ImportError as exc:
        raise UserError("the HTML report needs Python-Markdown: pip install markdown") from exc

    body = markdown.markdown(markdown_text, extensions=["tables", "fenced_code"])

    def embed(m: re.Match[str]) -> str:
        path = base_dir / html.unescape(m.group(1))
        if not path.is_file():
            return m.group(0)
        data = base64.b64encode(path.read_bytes()).decode()
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="([^"]+\.png)"', embed, body)
    title = "flexantenna reproduction report"
    return _HTML.format(title=title, body=body)
