"""The argument parser: the top level, ``--version``, and each subject's commands."""

from __future__ import annotations

import argparse
import textwrap

from . import flight, project, scenarios, studies, tools

DESCRIPTION = """\
The ANCE UAV cruise-autopilot study of AIAA 2016-3538 as FMI 2.0 co-simulation FMUs
(EngineSimple, EngineComplex, Airframe, Autopilot) and a co-simulation master.
Typical use: `cruisefmu run velocity_step` (a scenario shipped with cruisefmu: `cruisefmu
scenarios` lists them; the FMUs are built on first use) or `cruisefmu run
scenarios/velocity_step.toml`; `cruisefmu init DIR` writes a starter project (README.md; the
scenario format is docs/scenarios.md, the Python API docs/api.md)."""


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Shows every option's default (unless its help already does, or it has none)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (
            action.option_strings
            and "default" not in text
            and not any(action.default is v for v in (None, False, True, argparse.SUPPRESS))
        ):
            text += (" " if text else "") + "(default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """A mistake on the command line is one line, as every other error: the command, what
    is wrong and where the help is (exit status 2); the subcommands' parsers are of this class
    too (argparse makes them of their parent's)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Version(argparse.Action):
    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(
            option_strings,
            dest,
            nargs=0,
            default=argparse.SUPPRESS,
            help="print the version (and the git commit in a checkout) and exit",
        )

    def __call__(self, parser, namespace, values, option_string=None):
        from ..provenance import version_text

        print(f"cruisefmu {version_text()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cruisefmu", description=DESCRIPTION, formatter_class=_Formatter)
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    flight.add_commands(sub)
    tools.add_build(sub)
    studies.add_design(sub)
    studies.add_paper(sub)
    scenarios.add_commands(sub)
    studies.add_sweep(sub)
    tools.add_env(sub)
    scenarios.add_inspect(sub)
    project.add_commands(sub)
    summaries = {a.dest: a.help for a in sub._choices_actions}
    for name, p in sub.choices.items():
        p.formatter_class = _Formatter
        if p.description is None:  # --help says what the command does, as the list of commands
            summary = summaries[name]
            assert summary is not None  # every command is added with its help=
            p.description = summary[0].upper() + summary[1:] + "."
        if "\n" not in p.description:
            p.description = textwrap.fill(p.description, 80)
        for action in p._actions:  # argparse writes no help line for an option without help
            if action.help is None and action.option_strings:
                action.help = (
                    "(default: %(default)s)"
                    if not any(action.default is v for v in (None, False, True))
                    else ""
                )
    return parser
