"""The command line, the only layer that parses arguments: flags -> typed settings -> libraries.

``launch.py`` calls :func:`main`. The default command is a mission (cli.mission); the others
are ``agent``, ``broker``, ``compare``, ``reproduce``, ``schema``, ``study``, ``view`` and
``warm``, one module each. Nothing below this layer imports it.
"""

from __future__ import annotations

import importlib
import os
import sys

# Subcommand -> (module with main(argv) -> int, one-line help). Imported when chosen, so a
# mission does not pay for the others' imports.
COMMANDS: dict[str, tuple[str, str]] = {
    "broker": ("cli.broker", "run the world broker for agents that connect to it"),
    "agent": ("cli.agent", "run robot agents that join a broker"),
    "schema": ("cli.schema", "print the JSON Schema of the broker/agent wire messages"),
    "compare": ("cli.compare", "run one scenario under several settings on the same seeds: paired differences"),
    "reproduce": ("cli.reproduce", "run the paper's experiment sets, figures and REPRODUCTION.md"),
    "study": ("cli.study", "run the network study (loss, latency, memory, radio, real network) and STUDY.md"),
    "view": ("cli.view", "serve a web page showing a running mission live"),
    "evaluate": ("cli.evaluate", "compare learned policies with the strategies on held-out trials (docs/rl.md)"),
    "train": ("cli.train", "learn a shared policy for the robots on the ideal engine (docs/rl.md)"),
    "warm": ("cli.warm", "compile every engine's code once (the first run after an install would)"),
}


# Commands that stop within a second of Ctrl-C or SIGTERM at any moment (cli.stopping).
STOPPED_AT_ONCE = ("agent", "view")


def main(argv: list[str] | None = None) -> int:
    """Dispatch to a subcommand or run a mission; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] in COMMANDS:
            module, _ = COMMANDS[argv[0]]
            if argv[0] in STOPPED_AT_ONCE:
                from cli.stopping import stopper

                stopper(f"launch.py {argv[0]}")
            return importlib.import_module(module).main(argv[1:])
        from cli.mission import run_mission

        return run_mission(argv)
    except BrokenPipeError:  # `launch.py ... | head`: the reader left; not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
