"""The ``hazard-search`` console command: one entry point for every script.

``hazard-search SUBCOMMAND [ARGS]`` runs the script's ``main(ARGS)``; every subcommand is still
runnable as ``python -m MODULE`` (the module is listed by ``hazard-search --help``) and has its
own ``--help``.

A user error (a ``ValueError`` or ``OSError`` such as a bad ``--config`` key, an unknown policy
spec or a missing model directory; an ``ImportError`` of an optional extra) is printed as one
line and a hint, with exit status 2; ``--debug`` anywhere on the command line (or
``HAZARD_SEARCH_DEBUG=1``) shows the traceback instead.  Other exceptions are bugs and keep
their traceback.
"""

from __future__ import annotations

import importlib
import os
import sys

#: subcommand -> (module, one-line description)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("baselines.run_gradient_policy",
             "the reference controller on the paper's scenario (fig6.png, run.gif, "
             "summary.json in out/)"),
    "evaluate": ("baselines.evaluate",
                 "evaluate policies on the same seeds (results.csv, results.md, plots in "
                 "out/eval/)"),
    "leaderboard": ("baselines.leaderboard",
                    "the shipped policies over the scenario suite on public seeds "
                    "(leaderboard.csv, .md, .png in out/leaderboard/)"),
    "train-ppo": ("baselines.train_ppo", "train a parameter-shared PPO policy (SB3; out/ppo/)"),
    "imitate": ("baselines.imitate",
                "learn a decentralized policy by imitating the reference: dataset, behaviour "
                "cloning, DAgger (out/learned/)"),
    "finetune-learned": ("baselines.finetune_learned",
                         "PPO fine-tuning of a learned policy from its weights (out/learned_ft/)"),
    "train-rl": ("baselines.train_rl",
                 "PPO from a learned policy on the batched simulator, annealed cloning anchor "
                 "(out/rl/)"),
    "rl-report": ("baselines.rl_report",
                  "learning-curve figure of a train-rl run with baselines on its validation "
                  "episodes (RUN/learning_curve.png)"),
    "stage-figure": ("baselines.stage_figure",
                     "a metric on the evaluation seeds against each training stage's steps, "
                     "baselines as lines, from evaluate's CSVs (--out PNG)"),
    "paired": ("baselines.paired",
               "paired comparison of two policies on the same seeds from evaluate's CSVs "
               "(markdown table)"),
    "train-rllib": ("baselines.train_rllib",
                    "train multi-agent PPO with Ray RLlib, locally or on a cluster "
                    "(rllib extra; out/rllib/)"),
    "train-benchmarl": ("baselines.train_benchmarl",
                        "MAPPO or IPPO from BenchMARL on a scenario, batched or ParallelEnv "
                        "(.venv-benchmarl; out/benchmarl/)"),
    "compare-approximations": ("baselines.compare_approximations",
                               "Table I and Fig. 5: the MI gradient approximations "
                               "(out/approximations/)"),
    "compare-refinement": ("baselines.compare_refinement",
                           "grid-refinement rules and thresholds (out/refinement/)"),
    "validate-factored": ("baselines.validate_factored",
                          "the factored belief against the exact filter on the same readings "
                          "(out/validate_factored/)"),
    "bench": ("benchmarks", "benchmarks: bench env | filters | information | scale | "
                            "factored_mi | limits | vector (print tables)"),
}

BENCHES = {"env": "benchmarks.bench_env", "filters": "benchmarks.bench_filters",
           "information": "benchmarks.bench_information", "scale": "benchmarks.bench_scale",
           "factored_mi": "benchmarks.bench_factored_mi", "limits": "benchmarks.bench_limits",
           "vector": "benchmarks.bench_vector"}


def usage() -> str:
    width = max(len(c) for c in COMMANDS)
    lines = ["usage: hazard-search SUBCOMMAND [ARGS]   (hazard-search SUBCOMMAND --help)", "",
             "Multi-robot target search with hazards: the env, the reference controller, "
             "learned policies.", "", "subcommands:"]
    for name, (_, doc) in COMMANDS.items():
        lines.append(f"  {name:<{width}}  {doc}")
    lines += ["", "each is also `python -m MODULE`:"]
    lines += [f"  {n:<{width}}  python -m {m}" for n, (m, _) in COMMANDS.items() if n != "bench"]
    lines += [f"  {'bench NAME':<{width}}  python -m benchmarks.bench_NAME (NAME: "
              + ", ".join(BENCHES) + ")"]
    lines += ["", "--debug (anywhere): show the traceback of a user error (bad option, "
              "config key, policy spec, missing file) instead of one line and a hint"]
    return "\n".join(lines)


def _run(module: str, prog: str, argv: list[str]):
    import inspect

    mod = importlib.import_module(module)
    old = sys.argv
    sys.argv = [prog, *argv]  # argparse's prog in usage and --help; scripts that read sys.argv
    try:
        if inspect.signature(mod.main).parameters:
            return mod.main(argv)
        return mod.main()
    finally:
        sys.argv = old


#: The exceptions that are the user's (bad input, a missing file or extra), not bugs.
USER_ERRORS = (ValueError, OSError, ImportError)

#: Optional packages -> the extra that installs them (for the hint of an ImportError).
EXTRAS = {"stable_baselines3": "train", "torch": "train", "tensorboard": "tensorboard",
          "ray": "rllib", "mkdocs": "docs", "benchmarl": "benchmarl"}


def split_debug(argv: list[str]) -> tuple[list[str], bool]:
    """``argv`` without ``--debug``, and whether it was there (or ``HAZARD_SEARCH_DEBUG=1``)."""
    debug = "--debug" in argv or os.environ.get("HAZARD_SEARCH_DEBUG", "") not in ("", "0")
    return [a for a in argv if a != "--debug"], debug


def error_lines(err: BaseException, prog: str) -> tuple[str, str]:
    """The one-line message of a user error and its hint."""
    text = str(err).strip() or type(err).__name__
    first = text.splitlines()[0]
    if isinstance(err, ModuleNotFoundError) and err.name:
        top = err.name.split(".")[0]
        extra = EXTRAS.get(top)
        if extra is not None:
            return (f"{first} (the {extra!r} extra)",
                    f"hint: pip install -e '.[{extra}]' (the Makefile's venv has the train "
                    "and dev extras; RLlib lives in .venv-rllib: make venv-rllib)")
    more = " (more lines with --debug)" if "\n" in text else ""
    kind = "" if type(err) is ValueError else f"{type(err).__name__}: "
    return (f"{kind}{first}{more}",
            f"hint: `{prog} --help` lists the options; add --debug for the traceback")


def guarded(prog: str, fn, argv: list[str], debug: bool):
    """``fn(argv)``; a user error becomes two lines on stderr and exit status 2."""
    try:
        return fn(argv)
    except USER_ERRORS as err:
        if debug:
            raise
        msg, hint = error_lines(err, prog)
        print(f"{prog}: error: {msg}", file=sys.stderr)
        print(hint, file=sys.stderr)
        raise SystemExit(2) from None


def script_main(main_fn, module: str) -> int:
    """The ``if __name__ == "__main__"`` of a script: ``main_fn(sys.argv[1:])`` with user
    errors as one line and a hint (``--debug``: the traceback)."""
    argv, debug = split_debug(sys.argv[1:])
    guarded(f"python -m {module}", main_fn, argv, debug)
    return 0


def demo_main() -> int:
    """The ``hazard-search-demo`` console script."""
    return main(["demo", *sys.argv[1:]])


def main(argv: list[str] | None = None) -> int:
    argv, debug = split_debug(list(sys.argv[1:] if argv is None else argv))
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    if argv[0] in ("-V", "--version"):
        from hazard_search_env import __version__

        print(f"hazard-search {__version__}")
        return 0
    cmd, rest = argv[0], argv[1:]
    if cmd not in COMMANDS:
        print(f"hazard-search: unknown subcommand {cmd!r}\n\n{usage()}", file=sys.stderr)
        return 2
    if cmd == "bench":
        if not rest or rest[0] in ("-h", "--help") or rest[0] not in BENCHES:
            known = ", ".join(BENCHES)
            msg = ("usage: hazard-search bench NAME [ARGS]   (NAME: " + known + "; "
                   "hazard-search bench NAME --help)")
            if rest and rest[0] not in ("-h", "--help"):
                print(f"hazard-search bench: unknown benchmark {rest[0]!r}; known: {known}\n"
                      + msg, file=sys.stderr)
                return 2
            print(msg)
            return 0
        prog = f"hazard-search bench {rest[0]}"
        guarded(prog, lambda a: _run(BENCHES[rest[0]], prog, a), rest[1:], debug)
        return 0
    prog = f"hazard-search {cmd}"
    guarded(prog, lambda a: _run(COMMANDS[cmd][0], prog, a), rest, debug)
    return 0


if __name__ == "__main__":
    sys.exit(main())
