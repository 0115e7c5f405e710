"""docs/CLI.md, generated from the parser itself, so `--help` and the reference cannot drift.

`python -m rsw_cli.reference [--out docs/CLI.md]` writes it; a test fails when the committed file
differs from what the parser says.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

INTRO = """# rsw command line

Generated from the parser by `python -m rsw_cli.reference` (a test checks it is current): every
command, every option, its meaning and its default, exactly as `scripts/rsw CMD --help` says.

Exit codes, the same for every command (`rsw_cli/errors.py`): 0 done; 1 a run failed or ended
incomplete (its file is finalized and says so); 2 bad input (nothing started, no file written;
the message names the flag or scenario field); 3 the LMIs are infeasible (`design`, `sweep`);
128 + N ended by signal N (130 Ctrl-C, 143 SIGTERM).
"""


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _option(action: argparse.Action) -> tuple[str, str, str]:
    name = action.metavar if isinstance(action.metavar, str) else action.dest.upper()
    if action.option_strings:
        flag = ", ".join(action.option_strings) + ("" if action.nargs == 0 else f" {name}")
    else:
        flag = name
    meaning = (action.help or "").replace("%(default)s", str(action.default)).replace(
        "%(default)g", f"{action.default:g}" if isinstance(action.default, float) else str(action.default))
    if action.choices is not None:
        meaning += f" (one of: {', '.join(map(str, action.choices))})"
    if not action.option_strings or action.nargs == 0 or action.default in (None, argparse.SUPPRESS):
        default = "-"
    else:
        default = f"`{action.default}`"
    if action.required and action.option_strings:
        default = "required"
    return flag, meaning, default


def render(parser: argparse.ArgumentParser) -> str:
    """The whole reference as markdown."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help for c in sub._choices_actions}
    lines = [INTRO, "| command | what it does |", "| --- | --- |"]
    lines += [f"| [`rsw {name}`](#rsw-{name}) | {_cell(helps.get(name) or '')} |" for name in sub.choices]
    for name, p in sub.choices.items():
        lines += ["", f"## rsw {name}", ""]
        if p.description:
            lines += [p.description, ""]
        usage = p.format_usage().strip().removeprefix("usage: ")
        lines += ["```", usage, "```", "", "| option | meaning | default |", "| --- | --- | --- |"]
        for action in p._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            flag, meaning, default = _option(action)
            lines.append(f"| `{_cell(flag)}` | {_cell(meaning)} | {default} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from rsw_cli.cli import parser

    ap = argparse.ArgumentParser(prog="python -m rsw_cli.reference", description=__doc__)
    ap.add_argument("--out", default="docs/CLI.md", help="where to write it (default %(default)s)")
    args = ap.parse_args(argv)
    import os

    os.environ["COLUMNS"] = "100"  # usage lines wrap the same on every terminal
    Path(args.out).write_text(render(parser()))
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
