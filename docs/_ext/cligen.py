"""Generate the CLI reference from the typer app.

Walks ``typer.main.get_command(designkit.cli.main.app)`` (a click group): every command and
subcommand, in the order ``designkit --help`` lists them, with its help text, its usage line and
every option exactly as ``--help`` prints it (signature with type, help with default and
``[required]``).  A command's JSON keys come from the paragraph of its docstring that starts with
``JSON keys:`` (the convention of ``designkit/cli/``), parsed into a table.
A command that has a ``--json`` option but documents no keys is a build warning (an error under
``-W``), so the reference cannot silently lose them.  ``tests/test_docs_cli.py`` runs the
commands and compares their JSON output with these keys.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["CliCommand", "cli_commands", "json_keys_of", "write_cli_page"]


@dataclass
class CliCommand:
    """One command of the CLI as its ``--help`` shows it."""

    path: str  # "designkit certify observer"
    help: str  # docstring without the JSON keys paragraph
    usage: str
    options: list[tuple[str, str]]  # (signature, help) as --help prints them
    json_keys: list[tuple[str, str]] | None  # (key, note); None when not documented
    has_json: bool = False
    is_group: bool = False
    subcommands: list[str] = field(default_factory=list)


def _split_top(text: str) -> list[str]:
    """Split at commas that are outside parentheses."""
    parts, depth, cur = [], 0, []
    for ch in text:
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    parts.append("".join(cur))
    return [p.strip() for p in parts if p.strip()]


_KEY = re.compile(r"^(?:and\s+)?[`'\"]*([A-Za-z_][A-Za-z0-9_]*)[`'\"]*\s*(.*)$", re.S)


def json_keys_of(help_text: str) -> tuple[str, list[tuple[str, str]] | None]:
    """Split a command's help into its text and its documented top-level JSON keys.

    Parameters
    ----------
    help_text : str
        The command's help (its docstring).

    Returns
    -------
    text : str
        The help without the ``JSON keys:`` paragraph.
    keys : list of (str, str) or None
        ``(key, note)`` pairs in the documented order (the note is the parenthesized comment,
        possibly empty); ``None`` when there is no ``JSON keys:`` paragraph.

    Raises
    ------
    ValueError
        When an item of the paragraph does not start with a key name.
    """
    paragraphs = re.split(r"\n\s*\n", help_text.strip())
    keys = None
    rest = []
    for para in paragraphs:
        flat = " ".join(line.strip() for line in para.splitlines())
        if flat.startswith("JSON keys:"):
            body = flat[len("JSON keys:"):].strip().rstrip(".")
            keys = []
            for item in _split_top(body):
                m = _KEY.match(item)
                if m is None:
                    raise ValueError(f"cannot read a JSON key from {item!r} in {flat!r}")
                note = m.group(2).strip()
                if note.startswith("(") and note.endswith(")"):
                    note = note[1:-1]
                keys.append((m.group(1), note))
        else:
            rest.append(para)
    return "\n\n".join(rest), keys


def cli_commands() -> list[CliCommand]:
    """Every command of ``designkit`` (groups first, then their subcommands), from the typer app.

    Returns
    -------
    list of CliCommand
        In the order ``--help`` lists them.

    """
    import typer.main

    from designkit.cli.main import app

    root = typer.main.get_command(app)
    out: list[CliCommand] = []

    def walk(cmd: Any, path: str, parent: Any) -> None:
        ctx = cmd.make_context(path.split()[-1], [], parent=parent, resilient_parsing=True)
        ctx.info_name = path.split()[-1]
        options = []
        has_json = False
        for p in cmd.get_params(ctx):
            rec = p.get_help_record(ctx)
            if rec is None:
                continue
            options.append((rec[0], rec[1] or ""))
            has_json |= "--json" in getattr(p, "opts", ())
        text, keys = json_keys_of(cmd.help or "")
        pieces = " ".join(cmd.collect_usage_pieces(ctx))
        subs = list(getattr(cmd, "commands", {}) or {})
        out.append(CliCommand(path=path, help=text, usage=f"{path} {pieces}".strip(), options=options,
                              json_keys=keys if has_json else None, has_json=has_json, is_group=bool(subs),
                              subcommands=subs))
        for name in cmd.list_commands(ctx) if subs else []:
            walk(cmd.get_command(ctx, name), f"{path} {name}", ctx)

    walk(root, "designkit", None)
    return out


def _help_rst(s: str) -> str:
    """A command's docstring as rst (the house's docstrings are rst); |x| is an absolute value."""
    parts = re.split(r"(``.+?``|:[\w:.-]+:`[^`]*`|`[^`]*`_{0,2})", s)
    return "".join(p if i % 2 else re.sub(r"(?<!\\)\|", r"\\|", p) for i, p in enumerate(parts))


def _rst_text(s: str) -> str:
    """Help text as rst: literal for the characters that rst would read as markup."""
    s = s.replace("\\", "\\\\")
    s = re.sub(r"(?<![\w`])(\*|`|\|)", r"\\\1", s)
    s = re.sub(r"(\w)_(?=\W|$)", r"\1\\_", s)  # a trailing underscore would be a reference
    return s


def _table(header: tuple[str, str], rows: list[tuple[str, str]], widths: str = "35 65") -> list[str]:
    lines = [".. list-table::", "   :header-rows: 1", f"   :widths: {widths}", "",
             f"   * - {header[0]}", f"     - {header[1]}"]
    for a, b in rows:
        lines += [f"   * - {a}", f"     - {b}" if b else "     -"]
    return lines + [""]


def write_cli_page(path: Path) -> list[str]:
    """Write the CLI reference page to ``path``.

    Parameters
    ----------
    path : pathlib.Path
        The ``.rst`` file to write (rewritten only when its content changes).

    Returns
    -------
    list of str
        Problems to report as build warnings (``-W`` makes them errors): each command that has a
        ``--json`` option but no ``JSON keys:`` paragraph in its docstring.
    """
    cmds = cli_commands()
    problems = [f"CLI reference: `{c.path}` has a --json option but its docstring has no 'JSON keys:' "
                f"paragraph" for c in cmds if c.has_json and c.json_keys is None]
    lines = [".. This page is generated by docs/_ext/cligen.py from the typer app; do not edit.", "",
             ".. _cli-reference:", "", "CLI reference", "=============", "",
             "Generated from the ``designkit`` typer app: every command, every option as ``--help``",
             "prints it, and every top-level key of the ``--json`` output (read from the command's",
             "docstring and checked against the real output by the test suite). Every command takes",
             "``--problem drone`` (the default) or ``--problem FILE.toml`` (:doc:`/own_system`).", "",
             "Exit status: 0 success (or verified), 1 a claim failed or did not verify, 2 bad input",
             "(a one-line error on stderr).", ""]
    for c in cmds:
        title = f"``{c.path}``"
        anchor = "cli-" + c.path.replace(" ", "-")
        lines += [f".. _{anchor}:", "", title, ("-" if c.path.count(" ") <= 1 else "~") * len(title), ""]
        lines += [".. code-block:: text", "", f"   {c.usage}", ""]
        if c.help:
            for para in re.split(r"\n\s*\n", c.help):
                lines += [_help_rst(" ".join(x.strip() for x in para.splitlines())), ""]
        if c.subcommands:
            lines += ["Subcommands: " + ", ".join(f":ref:`{s} <cli-{c.path.replace(' ', '-')}-{s}>`"
                                                  for s in c.subcommands) + ".", ""]
        if c.options:
            lines += _table(("option", "meaning"), [(f"``{sig}``", _rst_text(h)) for sig, h in c.options])
        if c.has_json and c.json_keys is None:
            lines += ["**JSON keys**: not documented yet.", ""]
        if c.json_keys is not None:
            lines += ["**JSON keys** (``--json``):", ""]
            lines += _table(("key", "content"), [(f"``{k}``", _rst_text(n)) for k, n in c.json_keys],
                            widths="30 70")
    text = "\n".join(lines)
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return problems
