"""The ``hazard-search`` console command: one entry point for every script.

``hazard-search SUBCOMMAND [ARGS]`` runs the script's ``main(ARGS)``; every subcommand is still
runnable as ``python -m MODULE`` (the module is listed by ``hazard-search --help``) and has its
own ``--help``.
"""

from __future__ import annotations

import importlib
import sys

#: subcommand -> (module, one-line description)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("baselines.run_gradient_policy",
             "the reference controller on the paper's scenario (fig6.png, run.gif, "
             "summary.json in out/)"),
    "evaluate": ("baselines.evaluate",
                 "evaluate policies on the same seeds (results.csv, results.md, plots in "
                 "out/eval/)"),
    "train-ppo": ("baselines.train_ppo", "train a parameter-shared PPO policy (SB3; out/ppo/)"),
    "imitate": ("baselines.imitate",
                "learn a decentralized policy by imitating the reference: dataset, behaviour "
                "cloning, DAgger (out/learned/)"),
    "finetune-learned": ("baselines.finetune_learned",
                         "PPO fine-tuning of a learned policy from its weights (out/learned_ft/)"),
    "train-rllib": ("baselines.train_rllib",
                    "train multi-agent PPO with Ray RLlib, locally or on a cluster "
                    "(rllib extra; out/rllib/)"),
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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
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
        _run(BENCHES[rest[0]], f"hazard-search bench {rest[0]}", rest[1:])
        return 0
    _run(COMMANDS[cmd][0], f"hazard-search {cmd}", rest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
