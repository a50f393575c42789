"""Regenerates the command sections of docs/commands.md ("## The commands" to the end) from `simcar.cli`'s
parser: each command's description, usage, every flag with its help, and `--help`'s example.
Run: `.venv/bin/python tools/command_reference.py` (tests/test_docs.py checks every flag is listed)."""
import argparse
import re
from pathlib import Path

from simcar.cli import COMMANDS, _build_parser
from simcar.output.atomic import atomic_write_text

DOC = Path(__file__).resolve().parents[1] / "docs" / "commands.md"
HEAD = "## The commands"


def flag_cell(action: argparse.Action) -> str:
    """`--flag METAVAR` as the table shows it (a list-valued flag ends in ' ...')."""
    name = max(action.option_strings, key=len) if len(action.option_strings) < 3 else ", ".join(action.option_strings)
    if action.nargs == 0:
        return f"`{name}`"
    if action.choices is not None and action.metavar is None:
        meta = "{" + ",".join(map(str, action.choices)) + "}"
    else:
        meta = action.metavar or action.dest.upper()
    more = " ..." if action.nargs in ("+", "*") else ""
    return f"`{name} {meta}{more}`" + (" (required)" if action.required else "")


def help_text(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    text = (action.help or "") % {**vars(action), "prog": parser.prog}
    default = action.default
    if default not in (None, False, argparse.SUPPRESS) and "default" not in text and action.nargs != 0:
        text += f" (default {' '.join(map(str, default)) if isinstance(default, (list, tuple)) else default})"
    return " ".join(text.split()).replace("|", "\\|")


def section(name: str, parser: argparse.ArgumentParser) -> str:
    usage = " ".join(parser.format_usage().replace("usage: ", "").split())
    rows = [f"| `{a.metavar or a.dest}` | {help_text(parser, a)} |" for a in parser._actions if not a.option_strings]
    rows += [f"| {flag_cell(a)} | {help_text(parser, a)} |" for a in parser._actions
             if a.option_strings and "--help" not in a.option_strings]
    out = [f"### `simcar {name}`", "", " ".join((parser.description or "").split()), "", "```text", usage, "```", "",
           "| argument | meaning |", "|---|---|", *rows, ""]
    out += ["Example (`--help`'s own):", "", "```sh", COMMANDS[name].example, "```", ""]
    return "\n".join(out)


def main() -> None:
    text = DOC.read_text()
    start = text.index(HEAD)
    intro = re.match(rf"{HEAD}\n\n(.*?)\n\n###", text[start:], re.DOTALL).group(1)
    commands = _build_parser().commands
    body = "\n".join(section(name, sub) for name, sub in commands.items())
    atomic_write_text(DOC, f"{text[:start]}{HEAD}\n\n{intro}\n\n{body}")
    print(f"wrote {DOC} ({len(commands)} commands)")


if __name__ == "__main__":
    main()
