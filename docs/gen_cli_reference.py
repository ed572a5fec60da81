"""The CLI reference page, generated from the code at every ``mkdocs build``.

Each flag is documented once, where it is defined: the trainer's and hint-eval's flags in
their dataclasses' field docstrings (``TrainArgs``, ``SweepArgs``, ``ReportArgs``,
``EvalArgs``, read through the same tyro parser the commands use, so the domains' own flags
are there too), the server's in ``Settings``' field descriptions. Nothing here is committed:
mkdocs-gen-files writes ``reference/cli.md`` into the built site only.

    python docs/gen_cli_reference.py     # prints the page
"""

from __future__ import annotations

import re
import sys
import warnings
from typing import Any

HEADER = """# CLI reference

Generated from the code at every build of this site: each flag's text is its field's
docstring (`rl_trainer.train.TrainArgs`, `rl_trainer.cli.SweepArgs` and `ReportArgs`,
`rl_trainer.evaluation.cli.EvalArgs`) or its description (`hint_server.settings.Settings`).
`rl-trainer train --help`, `hint-eval --help` and `hint-server --help` print the same.
"""


def _markdown(text: str) -> str:
    """One paragraph, with ``<`` and ``>`` escaped outside code spans (a help text's
    ``Bearer <key>`` would otherwise be an HTML tag)."""
    text = " ".join(text.split())
    parts = re.split(r"(`+[^`]*`+)", text)
    for i in range(0, len(parts), 2):  # the even parts are outside code spans
        parts[i] = parts[i].replace("<", "&lt;").replace(">", "&gt;").replace("*", r"\*")
    return "".join(parts)


def _parser(cls: type[Any]) -> Any:
    """The argparse parser tyro builds for ``cls`` (tyro's own copy of argparse's class)."""
    import tyro.extras

    with warnings.catch_warnings():
        # Deprecated in tyro but kept: it is the parser the command itself builds.
        warnings.simplefilter("ignore", DeprecationWarning)
        return tyro.extras.get_parser(cls)


def dataclass_flags(cls: type[Any]) -> list[str]:
    """A bullet per flag (and positional argument) of a tyro command."""
    lines = []
    for action in _parser(cls)._actions:
        if type(action).__name__ == "_HelpAction":
            continue
        if action.option_strings:
            flag = " / ".join(action.option_strings)
            if action.nargs != 0 and action.metavar:
                flag += f" {action.metavar}"
        else:
            flag = str(action.metavar or action.dest).upper()
        lines.append(f"- **`{flag}`**: {_markdown(action.help or '')}")
    return lines


def _value(value: Any) -> str:
    return str(getattr(value, "value", value))


def settings_flags() -> list[str]:
    """A bullet per server setting: its flag, its variable, its default and its text."""
    from pydantic_core import PydanticUndefined

    from hint_server.settings import Settings

    lines = []
    for name, field in Settings.model_fields.items():
        flag = "--" + name.replace("_", "-")
        if field.annotation is bool:
            flag += " / --no-" + name.replace("_", "-")
        entry = f"- **`{flag}`**, `HINT_{name.upper()}`"
        if field.default is not PydanticUndefined:
            entry += f" (default: `{_value(field.default)}`)"
        if field.description:
            entry += f": {_markdown(field.description)}"
        lines.append(entry)
    return lines


def render() -> str:
    from rl_trainer.cli import CompressArgs, ReportArgs, SweepArgs
    from rl_trainer.evaluation.cli import EvalArgs
    from rl_trainer.train import TrainArgs

    sections = [
        ("rl-trainer train", TrainArgs),
        ("rl-trainer sweep", SweepArgs),
        ("rl-trainer report", ReportArgs),
        ("rl-trainer compress", CompressArgs),
        ("hint-eval", EvalArgs),
    ]
    parts = [HEADER]
    for command, cls in sections:
        parts += [f"## `{command}`", "", _markdown(cls.__doc__ or ""), ""]
        parts += [*dataclass_flags(cls), ""]
    parts += [
        "## `hint-server`",
        "",
        "Every setting is a flag and a `HINT_*` variable; flags win over variables, variables "
        "over defaults.",
        "",
        *settings_flags(),
        "",
    ]
    return "\n".join(parts)


if __name__ == "__main__":
    sys.stdout.write(render())
else:  # run by mkdocs-gen-files during a build
    import mkdocs_gen_files

    with mkdocs_gen_files.open("reference/cli.md", "w") as page:
        page.write(render())
