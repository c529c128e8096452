"""The gallery: ``examples/*.py`` executed by sphinx-gallery, with the figures they write.

The scripts in ``examples/`` are plain command-line programs (argparse, ``if __name__ ==
"__main__"``) that save their figures to files; they stay that way.  :func:`prepare_sources`
copies them into a build directory next to a generated gallery header (sphinx-gallery wants one
in the source directory), underlining the first line of each docstring as the page's title (the
code is not touched); :data:`QUICK_ARGS` gives each script the command line that the
gallery runs (its quick path where the default run is long; the page shows that command); and
:class:`WrittenFiles` is an image scraper that puts every PNG a script wrote during a code block
into the page, so the gallery shows every example's figures whether or not they were made with
pyplot.  A script that raises fails the build (``abort_on_example_error``).
"""

from __future__ import annotations

import ast
import shutil
from pathlib import Path
from typing import Any

__all__ = ["QUICK_ARGS", "ResetArgv", "WrittenFiles", "prepare_sources", "reset_argv", "written_files"]

# The command line of each example in the gallery.  Measured on 2 loaded cores (load ≈ 6, cold
# process): figure1 19 s, figure2 104 s at the default --t-final 60 (the gallery takes 30, which
# still shows the transient and the sign changes of u), gramian_along_loop 13 s, custom_feedback
# 18 s, alpha_sweep (4 ψ × 2 laws × 200 samples) several minutes → 1 ψ, 40 samples in the gallery.
QUICK_ARGS: dict[str, list[str]] = {
    "figure1.py": [],
    "figure2.py": ["--t-final", "30"],
    "gramian_along_loop.py": [],
    "custom_feedback.py": [],
    "alpha_sweep.py": ["--psis", "1", "--samples", "40"],
    # issue 15: the switched rotor design (both variants, ≈ 0.05 s a trajectory) on 40 draws instead
    # of 1000; the drone and the custom system with a Kalman-like observer on 24 / 16 draws
    "rotor_switched_kalman.py": ["--n", "40"],
    "drone_kalman.py": ["--n", "24", "--t-final", "100"],
    "custom_system_kalman.py": ["--n", "16", "--theta", "0.5"],
}

HEADER = """\
Gallery
=======

The scripts of ``examples/``, executed when this site is built; each page shows the script, what
it printed and the figures it wrote. Run one yourself from the repository root, e.g.
``.venv/bin/python examples/figure2.py``; the command line the gallery used for each is in the
table below (some take a shorter horizon or fewer samples than their defaults, to keep the build
short).
``examples/custom_system.toml``, the non-drone problem file, is explained in :doc:`/own_system`.
"""


def prepare_sources(examples: Path, dest: Path) -> list[str]:
    """Copy the example scripts into ``dest`` with a gallery header.

    Parameters
    ----------
    examples : pathlib.Path
        The repository's ``examples/`` directory.
    dest : pathlib.Path
        The gallery's source directory (a build directory, git-ignored).

    Returns
    -------
    list of str
        The file names of the copied scripts.

    Raises
    ------
    ValueError
        When a script has no entry in :data:`QUICK_ARGS` or an entry names a missing script, so a
        new example cannot be left out of the gallery (or run with its full, slow defaults)
        without a decision.
    """
    scripts = sorted(p.name for p in examples.glob("*.py"))
    missing = [s for s in scripts if s not in QUICK_ARGS]
    stale = [s for s in QUICK_ARGS if s not in scripts]
    if missing or stale:
        raise ValueError(f"docs/_ext/gallerygen.py QUICK_ARGS is out of date: no entry for {missing}, "
                         f"entries for missing scripts {stale}")
    dest.mkdir(parents=True, exist_ok=True)
    rows = "\n".join(f"   * - ``{s}``\n     - ``{' '.join(['python', 'examples/' + s, *QUICK_ARGS[s]])}``"
                     for s in scripts)
    table = ("\n.. list-table::\n   :header-rows: 1\n\n   * - script\n     - command line run here\n"
             + rows + "\n")
    header = HEADER + table
    hfile = dest / "GALLERY_HEADER.rst"
    if not hfile.is_file() or hfile.read_text(encoding="utf-8") != header:
        hfile.write_text(header, encoding="utf-8")
    for old in [*dest.glob("*.png"), *(p for p in dest.glob("*.py") if p.name not in scripts)]:
        old.unlink()  # no figure of an earlier run may be taken for this run's
    for s in scripts:
        text = _with_title((examples / s).read_text(encoding="utf-8"), s)
        dst = dest / s
        if not dst.is_file() or dst.read_text(encoding="utf-8") != text:
            dst.write_text(text, encoding="utf-8")
    return scripts


def _with_title(source: str, name: str) -> str:
    """The script with the first line of its docstring underlined as the page title.

    sphinx-gallery takes a page's title from an rst heading at the top of the docstring; the
    scripts' docstrings start with a one-line summary, which this turns into that heading.  The
    code is not touched.
    """
    head, sep, rest = source.partition("\n")
    if not head.startswith('"""') or head.strip() == '"""':
        raise ValueError(f"examples/{name} must start with a docstring whose first line is its summary")
    title = head[3:].rstrip()
    if title.endswith('"""'):
        raise ValueError(f"examples/{name}: a one-line docstring leaves the gallery page without text")
    return f'"""{title}\n{"=" * len(title)}\n{sep}{rest}'


class ResetArgv:
    """``reset_argv`` for sphinx-gallery: each script's command line from :data:`QUICK_ARGS`.

    It also gives the script its own ``__doc__`` back, as ``python examples/<script>`` would:
    sphinx-gallery runs the code without the docstring (which it renders as text) and sets
    ``__doc__ = ""``, and the scripts build their ``--help`` from their docstring.
    """

    def __call__(self, gallery_conf: dict[str, Any], script_vars: dict[str, Any]) -> list[str]:
        src = Path(script_vars["src_file"])
        doc = ast.get_docstring(ast.parse(src.read_text(encoding="utf-8")), clean=False) or ""
        title, _, rest = doc.partition("\n")
        rest = rest.split("\n", 1)[1] if rest.startswith("=") else rest  # the underline we added
        script_vars["example_globals"]["__doc__"] = f"{title}\n{rest}" if rest else title
        return list(QUICK_ARGS[src.name])

    def __repr__(self) -> str:  # sphinx-gallery hashes the configuration by repr
        return f"ResetArgv({QUICK_ARGS!r})"


class WrittenFiles:
    """Image scraper: the PNG files a code block wrote into the script's directory.

    sphinx-gallery runs each script with its own directory as working directory, so a figure saved
    under a relative name lands there.  :func:`prepare_sources` leaves no PNG in that directory, and
    each call moves the PNGs present (those the block just wrote) to the gallery's image paths and
    returns the rst that shows them.
    """

    def __call__(self, block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any]) -> str:
        from sphinx_gallery.scrapers import figure_rst

        here = Path(block_vars["src_file"]).parent
        written = sorted(here.glob("*.png"), key=lambda p: (p.stat().st_mtime, p.name))
        paths = []
        for png, target in zip(written, block_vars["image_path_iterator"], strict=False):
            shutil.move(str(png), target)
            paths.append(target)
        return figure_rst(paths, gallery_conf["src_dir"])

    def __repr__(self) -> str:  # sphinx-gallery hashes the configuration by repr
        return "WrittenFiles()"


# the instances that conf.py names by string (sphinx-gallery imports them; strings keep the
# configuration picklable)
reset_argv = ResetArgv()
written_files = WrittenFiles()
