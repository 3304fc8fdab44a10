"""The README's promises: its test command is what CI runs, and its main job's CLI exists."""
from __future__ import annotations

import re
from pathlib import Path

from wordrobe_lite import cli

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```bash\n(.+?)\n```", text, flags=re.S)


def test_ci_runs_the_readme_test_command():
    main_job, test_cmd = _readme_commands()[:2]
    assert "pytest" in test_cmd and "--nbmake" in test_cmd
    assert test_cmd.strip() in (ROOT / ".ci" / "run").read_text()


def test_main_job_subcommands_parse():
    main_job = _readme_commands()[0]
    parser = cli.build_parser()
    import shlex

    for part in main_job.split("&&"):
        words = shlex.split(part)
        while words and "=" in words[0]:       # leading VAR=value assignments
            words = words[1:]
        if words and words[0] == "wordrobe":
            parser.parse_args(words[1:])        # exits (fails the test) on an unknown option
