"""When the echo-scaled polish's SLSQP rounds can stop: each round traced to the end, and stopping rules replayed on it.

Usage::

    python benchmarks/study_echo_patience.py [--slots 20] [--seed 1] [--sensing-model paper|radar]
        [--patience 10,20,30,50,80] [--near 1e-4] [--out benchmarks/results/study_echo_patience.md]

fast runs on the echo slots of ``bench_beamforming.py``'s draw (``--slots``, ``--seed``,
``--sensing-model``) with every SLSQP round of the echo-scaled polish
(:func:`aisac_teach.beamforming.echo_polish.echo_polish`) run without patience, to ``max_iter``
iterations or SLSQP's own stop, each iterate traced (``beam_polish(trace=...)``: whether it is a new
best feasible point, its least relative slack, the best objective so far).  Three stopping rules are
then replayed on every traced round, for each patience P:

* *from the start*: stop after P iterates without a new best, counted from the round's start
  (:func:`aisac_teach.beamforming.polish.beam_polish`'s rule);
* *from the first gain*: the same count, begun at the round's first new best;
* *from the first gain, near*: begun there and counting only the iterates within ``--near`` of
  the feasible set (every relative slack >= -near): the rule of ``echo_polish(patience=...)``.

For each: the share of the rounds' iterations left out, how many rounds stop below their own best,
and the largest such shortfall, relative to that best.  The replay is exact for one round; a
shorter round moves the start of the next and the rest of fast, which ``benchmarks/stability.py``
judges.
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path
from unittest import mock

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_beamforming import WORKER, cpu_model, select_slots, write_report  # noqa: E402

import aisac_teach as at  # noqa: E402
from aisac_teach.beamforming import echo_polish as echo_polish_module  # noqa: E402
from aisac_teach.beamforming.polish import beam_polish  # noqa: E402

RULES = ("from the start", "from the first gain", "from the first gain, near")


def stop_at(trace, patience: int, rule: str, near: float = 1e-4) -> int:
    """How many iterates of a traced round (``[(new best?, least slack, best so far), ...]``) run under ``rule``."""
    count, gained = 0, False
    for i, (kept, slack, _) in enumerate(trace, start=1):
        if kept:
            count, gained = 0, True
        elif rule == "from the start" or (gained and (rule == "from the first gain" or slack >= -near)):
            count += 1
        if count >= patience:
            return i
    return len(trace)


def shortfall(trace, start_obj: float, n: int) -> float:
    """The best objective after the whole round less that after its first ``n`` iterates, relative to the former."""
    best_all = trace[-1][2] if trace else start_obj
    best_n = trace[n - 1][2] if n else start_obj
    return (best_all - best_n) / max(abs(best_all), 1.0)


def traced_rounds(slots) -> list[dict]:
    """Every SLSQP round of the echo-scaled polish on the slots, run without patience: ``{"start", "trace"}`` each."""
    ns: dict = {"__name__": "study_worker"}
    exec(WORKER, ns)
    rounds: list[dict] = []

    def round_to_its_end(prob, x, **kwargs):
        kwargs["patience"] = kwargs["max_iter"] + 1  # no patience: the round as it would run to its end
        kwargs.pop("near", None)
        rounds.append({"start": kwargs["state"].objective_nats, "trace": []})
        return beam_polish(prob, x, trace=rounds[-1]["trace"], **kwargs)

    with mock.patch.object(echo_polish_module, "beam_polish", round_to_its_end):
        for s in slots:
            sc, q = ns["make"](s)
            try:
                at.optimize_beamforming(sc, q, 1, "fast", allow_infeasible=True)
            except at.InfeasibleError:
                pass
    return rounds


def replay(rounds, patiences, near: float) -> list[dict]:
    """Per rule and patience: the iterations left out (share), the rounds that stop below their best, the largest shortfall."""
    total = sum(len(r["trace"]) for r in rounds)
    rows = []
    for rule in RULES:
        for p in patiences:
            runs = [stop_at(r["trace"], p, rule, near) for r in rounds]
            losses = [shortfall(r["trace"], r["start"], n) for r, n in zip(rounds, runs)]
            rows.append({"rule": rule, "patience": p, "left_out": 1.0 - sum(runs) / max(total, 1),
                         "rounds_below": sum(v > 0 for v in losses), "worst": max(losses, default=0.0)})
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--slots", type=int, default=20, help="slots of bench_beamforming.py's draw (default 20)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--sensing-model", choices=("paper", "radar"), default="paper")
    ap.add_argument("--patience", default="10,20,30,50,80", help="comma-separated patiences to replay")
    ap.add_argument("--near", type=float, default=1e-4, help="the near rule's distance to the feasible set")
    ap.add_argument("--out", default=None, help="also write the report to this markdown file (and .json)")
    a = ap.parse_args(argv)
    patiences = [int(v) for v in a.patience.split(",")]
    if any(p < 1 for p in patiences) or not a.near > 0:
        ap.error("--patience takes whole numbers >= 1 and --near a number > 0")
    slots = select_slots(a.slots, a.seed, "echo", a.sensing_model)
    rounds = traced_rounds(slots)
    rows = replay(rounds, patiences, a.near)
    iterations = sum(len(r["trace"]) for r in rounds)
    gains = [[i for i, t in enumerate(r["trace"], 1) if t[0]] for r in rounds]
    after_last = sorted(len(r["trace"]) - g[-1] for r, g in zip(rounds, gains) if g)
    cmd = " ".join(["python", "benchmarks/study_echo_patience.py"] + (argv if argv is not None else sys.argv[1:]))
    lines = ["# When the echo-scaled polish's SLSQP rounds can stop", "",
             f"`{cmd}` on {platform.machine()}, {cpu_model()}: {len(slots)} echo slots "
             f"(sensing model {a.sensing_model}), {len(rounds)} SLSQP rounds of the echo-scaled polish, "
             f"{iterations} iterations, run without patience; {len(rounds) - len(after_last)} rounds found no "
             f"new best, the others ran up to {max(after_last, default=0)} iterations after their last one "
             f"(median {after_last[len(after_last) // 2] if after_last else 0}).", "",
             "| rule | patience | iterations left out | rounds stopping below their best | largest shortfall |",
             "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['rule']} | {r['patience']} | {r['left_out']:.0%} | {r['rounds_below']} of {len(rounds)} | "
              f"{r['worst']:.1e} |" for r in rows]
    print("\n".join(lines))
    if a.out:
        # per round its start, length and new bests (the whole traces run to megabytes)
        summary = [{"start": r["start"], "iterations": len(r["trace"]),
                    "new_bests": [(i, t[2]) for i, t in enumerate(r["trace"], 1) if t[0]]} for r in rounds]
        write_report(a.out, lines, {"rounds": summary, "rows": rows, "slots": slots})


if __name__ == "__main__":
    main()
