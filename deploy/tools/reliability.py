"""``swarmfw reliability``: the fault runs of docs/RELIABILITY.md, run and written by one command.

It runs a fixed list of fault schedules (:data:`RUNS`) on one scenario (pattern c, 9 robots, 8000 steps, seed 5 by
default), each through the :class:`deploy.testing.Swarm` API over Zenoh lockstep, or in process with ``--transport
inproc``. Each run is checked against what it must show (:class:`Check`): no robot depleted, the pattern formed or
healed by a step, restarted robots Joined again within a number of steps. Over Zenoh each single-kill schedule is also
run in process, and the two trajectory hashes must be equal. A fuzz section feeds the decoders ``--fuzz`` inputs
(:mod:`deploy.tools.fuzz`). A real-time section runs :data:`REALTIME_RUNS` over Zenoh in real time (pattern c, 9
robots, ``--realtime-steps``, seed 17): pauses past the Zenoh lease must resume as scheduled, and no robot whose process
lives may be lost; ``--realtime-only`` runs just these and replaces that section of the report. The figures and
verdicts go into a markdown report (``--out``, default docs/RELIABILITY.md), and every summary into a JSON file beside
it. A chaos batch (:mod:`deploy.tools.chaos`: ``--chaos`` random schedules on each ``--chaos-scenario``, in process on
every core, resumed from ``--work``) adds its count of violations, its worst run and the schedules chaos found that the
firmware now survives (:data:`CHAOS_FOUND`); ``--chaos-only`` runs just the batch and replaces that section. The
command prints one line per run as it goes, and exits 1 if any check failed.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from base.errors import SwarmfwError
from deploy.experiment.summary import RunSummary, zenoh_world
from deploy.testing import Swarm
from deploy.tools import chaos
from deploy.tools.fuzz import FuzzReport, fuzz

Summary = RunSummary


@dataclass(frozen=True)
class Check:
    """One must-hold of a run: a name and a test of its summary (and metrics series)."""

    name: str
    holds: Callable[[Summary, Swarm], bool]


def _depleted_none(summary: Summary, _: Swarm) -> bool:
    return summary["depleted"] == 0


def _formed(summary: Summary, _: Swarm) -> bool:
    return summary["formed_step"] is not None


def _healed_by(step: int) -> Check:
    return Check(f"healed by step {step}", lambda s, _: s["healed_step"] is not None and s["healed_step"] <= step)


def _joined_share(from_step: int, share: float) -> Check:
    return Check(
        f"live robots Joined >= {share:.0%} from step {from_step}",
        lambda _, swarm: swarm.joined_share(from_step) >= share,
    )


def _rejoined_within(robots: tuple[int, ...], since: int, within: int) -> Check:
    def holds(summary: Summary, _: Swarm) -> bool:
        rejoined = summary["faults"]["robots"]["rejoined"]
        return all(any(since <= k <= since + within for k in rejoined.get(str(r), [])) for r in robots)

    return Check(f"robot(s) {'+'.join(map(str, robots))} Joined again within {within} steps", holds)


def _formed_again_within(since: int, within: int) -> Check:
    def holds(_: Summary, swarm: Swarm) -> bool:
        formed = swarm.formed_again(since)
        return formed is not None and formed <= since + within

    return Check(f"formed again within {within} steps of the heal", holds)


def _none_lost(summary: Summary, _: Swarm) -> bool:
    return zenoh_world(summary)["agents_lost"] == 0


def _resumed_at(robot: int, step: int) -> Check:
    return Check(
        f"robot {robot} resumed at {step}",
        lambda s, _: step in s["faults"]["robots"]["resumed"].get(str(robot), []),
    )


@dataclass(frozen=True)
class Run:
    faults: str
    meaning: str
    checks: tuple[Check, ...]


@dataclass(frozen=True)
class _Done:
    """A run that ran: its summary, its checks' verdicts and the swarm (for its trace)."""

    run: Run
    summary: Summary
    verdicts: list[tuple[str, bool]]
    swarm: Swarm


RUNS: tuple[Run, ...] = (
    Run("", "no fault: the reference", (Check("0 depleted", _depleted_none), Check("forms", _formed))),
    Run(
        "loss=0.2",
        "every frame lost with probability 0.2, independently",
        (Check("forms", _formed), Check("0 depleted", _depleted_none)),
    ),
    Run(
        "burst=0.2:10",
        "20 % of frames lost in bursts of 10 frames on average (Gilbert-Elliott, per link)",
        (Check("0 depleted", _depleted_none),),
    ),
    Run(
        "kill=3@2500",
        "robot 3's process killed at step 2500 (it holds label 4 then), never restarted; the hole ends at label 8, "
        "out of earshot of label 9's holder, which hears of it by a relayed vacancy notice (agent/healing.py)",
        (Check("0 depleted", _depleted_none), _healed_by(3500), _joined_share(4000, 0.6)),
    ),
    Run(
        "kill=4@2500",
        "robot 4's process killed at step 2500 and never restarted: its body stays as an obstacle",
        (Check("0 depleted", _depleted_none), _healed_by(3500), _joined_share(4000, 0.6)),
    ),
    Run(
        "kill=4@2500,kill=6@2500,restart=4@3000,restart=6@3000",
        "two robots killed, restarted 500 steps later",
        (Check("0 depleted", _depleted_none), _rejoined_within((4, 6), 3000, 500)),
    ),
    Run(
        "pause=5@2000-2300",
        "robot 5's firmware frozen (SIGSTOP) for 300 steps, its motors stopped",
        (Check("0 depleted", _depleted_none), _rejoined_within((5,), 2300, 500)),
    ),
    Run(
        "dead=4@2500",
        "robot 4's battery emptied at step 2500 (it is going up to label 1, the charger, then)",
        (Check("0 depleted", _depleted_none), _healed_by(3500)),
    ),
    Run(
        "dead=7@2500",
        "robot 7's battery emptied at step 2500 (it holds label 8 then)",
        (Check("0 depleted", _depleted_none), _healed_by(3500)),
    ),
    Run(
        "partition=2000-2600:1+2+3+4",
        "robots 1-4 hear nobody else (and nobody hears them) for 600 steps",
        (Check("0 depleted", _depleted_none), _formed_again_within(2600, 1000)),
    ),
)


REALTIME_SEED = 17
REALTIME_STEPS = 900
REALTIME_RUNS: tuple[Run, ...] = (
    Run(
        "kill=3@300,restart=3@500,pause=5@400-600,loss=0.1@200-700",
        "issue 21's schedule: robot 3 killed and restarted, robot 5 frozen for 200 steps (20 s, past the 10 s Zenoh "
        "lease), 10 % frame loss meanwhile",
        (
            Check("0 depleted", _depleted_none),
            Check("0 lost", _none_lost),
            _resumed_at(5, 600),
            _rejoined_within((3,), 500, 300),
            _rejoined_within((5,), 600, 300),
        ),
    ),
    Run(
        "pause=5@300-450",
        "robot 5 frozen for 150 steps (15 s, past the lease): silent, not gone",
        (Check("0 depleted", _depleted_none), Check("0 lost", _none_lost), _resumed_at(5, 450)),
    ),
)
"""The real-time runs (the last step any of them acts at is 700)."""
REALTIME_HEADING = "## Real time: a robot is lost only when its process is"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="swarmfw reliability", description=__doc__.splitlines()[0])
    parser.add_argument("--transport", choices=("zenoh", "inproc"), default="zenoh")
    parser.add_argument("--pattern", default="c")
    parser.add_argument("--steps", type=int, default=8000)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("docs/RELIABILITY.md"))
    parser.add_argument("--work", type=Path, default=Path("out/reliability"), help="where the runs' outputs go")
    parser.add_argument("--only", metavar="N", type=int, action="append", help="run only the N-th run (1-based)")
    parser.add_argument(
        "--fuzz", metavar="N", type=int, default=1_000_000, help="inputs for the decoders' fuzz section (0: none)"
    )
    parser.add_argument(
        "--realtime-steps", metavar="N", type=int, default=REALTIME_STEPS, help="steps of each real-time run (0: none)"
    )
    parser.add_argument(
        "--realtime-only", action="store_true", help="run only the real-time runs and replace their section in --out"
    )
    parser.add_argument(
        "--chaos", metavar="N", type=int, default=100, help="random fault schedules on c9 in process (0: none)"
    )
    parser.add_argument("--chaos-seed", type=int, default=1, help="the chaos batch's seed (default 1)")
    parser.add_argument(
        "--chaos-scenario",
        metavar="NAME",
        action="append",
        help="the chaos batch's scenarios (name or file; again for more; default: c9)",
    )
    parser.add_argument(
        "--chaos-only", action="store_true", help="run only the chaos batch and replace its section in --out"
    )
    return parser


def _run_realtime(args: argparse.Namespace) -> list[_Done]:
    """The real-time runs, one line printed per run."""
    rows = []
    for index, run in enumerate(REALTIME_RUNS, 1):
        started = time.monotonic()
        swarm = Swarm(
            args.pattern,
            out_dir=args.work / f"realtime{index}",
            transport="zenoh",
            clock="realtime",
            robots=9,
            steps=args.realtime_steps,
            seed=REALTIME_SEED,
            faults=[run.faults],
        )
        summary = swarm.finish()
        verdicts = [(check.name, check.holds(summary, swarm)) for check in run.checks]
        rows.append(_Done(run, summary, verdicts, swarm))
        marks = ", ".join(f"{name}: {'met' if ok else 'NOT met'}" for name, ok in verdicts)
        print(f"realtime {run.faults}: {marks} ({time.monotonic() - started:.0f} s)", flush=True)
    return rows


def _realtime_section(rows: list[_Done], args: argparse.Namespace) -> str:
    if not rows:
        return ""
    lines = [
        REALTIME_HEADING,
        "",
        f"Pattern {args.pattern}, 9 robots, {args.realtime_steps} steps, seed {REALTIME_SEED}, one process per robot "
        "over Zenoh in real time (10 steps a second). A robot whose liveliness goes away (a process frozen past the "
        "10 s Zenoh lease) is *silent*: its motors stop, its body stays and its battery drains; it is *lost* only "
        "once the launcher has seen its process exit. Regenerate with:",
        "",
        "```sh",
        f".venv/bin/swarmfw reliability --realtime-only --realtime-steps {args.realtime_steps}",
        "```",
        "",
        "| faults | what it means | depleted | lost | silent (robot@step) | heard again | resumed | rejoined "
        "| checks |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        world = zenoh_world(row.summary)
        robots = world["faults"]["robots"]
        checks = "; ".join(f"{name}: {'met' if ok else '**not met**'}" for name, ok in row.verdicts)
        lines.append(
            f"| `{row.run.faults}` | {row.run.meaning} | {world['depleted']} | {world['agents_lost']} "
            f"| {_pairs(world['agents_silent_steps'])} | {_pairs(world['agents_heard_steps'])} "
            f"| {_by_robot(robots['resumed'])} | {_by_robot(robots['rejoined'])} | {checks} |"
        )
    lines.append("")
    return "\n".join(lines)


def _pairs(pairs: list[list[int]]) -> str:
    return ", ".join(f"R{robot}@{step}" for robot, step in pairs) or "none"


def _by_robot(steps: dict[str, list[int]]) -> str:
    return ", ".join(f"R{robot}@{'/'.join(map(str, at))}" for robot, at in steps.items()) or "none"


def _replace_section(text: str, section: str, heading: str = REALTIME_HEADING) -> str:
    """``text`` with its section under ``heading`` (the real-time one by default) replaced by ``section`` (added
    before the fuzz section if it has none)."""
    start = text.find(heading)
    if start < 0:
        start = end = text.find("\n## Hostile input") + 1 if "\n## Hostile input" in text else len(text)
    else:
        following = text.find("\n## ", start + 1)
        end = len(text) if following < 0 else following + 1
    return text[:start] + section.rstrip("\n") + "\n\n" + text[end:]


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.steps < 3000:
        raise SwarmfwError(f"--steps {args.steps}: the schedules act up to step 3000; give at least 3000 steps")
    if args.realtime_steps != 0 and args.realtime_steps < 700:
        raise SwarmfwError(f"--realtime-steps {args.realtime_steps}: the real-time schedules act up to step 700")
    if args.realtime_only:
        if args.realtime_steps == 0:
            raise SwarmfwError("--realtime-only with --realtime-steps 0: nothing to run")
        realtime = _run_realtime(args)
        old = args.out.read_text(encoding="utf-8") if args.out.exists() else ""
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(_replace_section(old, _realtime_section(realtime, args)), encoding="utf-8")
        print(f"  {args.out}")
        return 0 if all(ok for row in realtime for _, ok in row.verdicts) else 1
    if args.chaos_only:
        if args.chaos <= 0:
            raise SwarmfwError(f"--chaos-only with --chaos {args.chaos}: nothing to run")
        only_args, only_results = _run_chaos(args)
        old = args.out.read_text(encoding="utf-8") if args.out.exists() else ""
        args.out.parent.mkdir(parents=True, exist_ok=True)
        section = _chaos_section(only_args, only_results)
        args.out.write_text(_replace_section(old, section, CHAOS_HEADING), encoding="utf-8")
        print(f"  {args.out}")
        return 0 if not any(r["broken"] for r in only_results) else 1
    rows: list[_Done] = []
    chosen = [(i, run) for i, run in enumerate(RUNS, 1) if not args.only or i in args.only]
    for index, run in chosen:
        started = time.monotonic()
        faults = [run.faults] if run.faults else []
        work = args.work / f"run{index}"
        swarm = Swarm(
            args.pattern, out_dir=work, transport=args.transport, steps=args.steps, seed=args.seed, faults=faults
        )
        summary = swarm.finish()
        verdicts = [(check.name, check.holds(summary, swarm)) for check in run.checks]
        if args.transport == "zenoh" and run.faults.startswith("kill=") and "," not in run.faults:
            twin = Swarm(args.pattern, out_dir=work / "inproc", steps=args.steps, seed=args.seed, faults=faults)
            same = twin.finish()["trajectory_sha256"] == summary["trajectory_sha256"]
            verdicts.append(("same trajectory in process", same))
        rows.append(_Done(run, summary, verdicts, swarm))
        marks = ", ".join(f"{name}: {'met' if ok else 'NOT met'}" for name, ok in verdicts)
        print(f"{run.faults or 'none'}: {marks} ({time.monotonic() - started:.0f} s)", flush=True)
    realtime = _run_realtime(args) if args.realtime_steps else []
    fuzz_report = None
    if args.fuzz > 0:
        fuzz_report = fuzz(seed=1, inputs=args.fuzz)
        print(f"fuzz: {fuzz_report.inputs:,} inputs, {fuzz_report.crashes} crashes ({fuzz_report.seconds:.0f} s)")
    chaos_args = chaos_results = None
    if args.chaos > 0:
        chaos_args, chaos_results = _run_chaos(args)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    sections = [_report(rows, args), _realtime_section(realtime, args), _chaos_section(chaos_args, chaos_results)]
    sections += [_fuzz_section(fuzz_report), ROGUE_SECTION]
    args.out.write_text("\n".join(section for section in sections if section), encoding="utf-8")
    args.out.with_suffix(".json").write_text(
        json.dumps(
            [{"faults": r.run.faults, "clock": r.summary["clock"], "summary": r.summary} for r in rows + realtime],
            indent=1,
            sort_keys=True,
        )
        + "\n",
        encoding="utf-8",
    )
    print(f"  {args.out}")
    crashed = fuzz_report is not None and fuzz_report.crashes > 0
    chaos_broken = chaos_results is not None and any(r["broken"] for r in chaos_results)
    ok_runs = all(ok for row in rows + realtime for _, ok in row.verdicts)
    return 0 if ok_runs and not crashed and not chaos_broken else 1


CHAOS_FOUND: tuple[tuple[str, str, str, str], ...] = (
    (
        "swarmfw run --scenario c9 --steps 8000 --seed 8210 --faults partition=2921-3039:0+9",
        "5 depleted: the station, cut off with robot 9, confirmed it label 1 while robot 4 went up to label 1 "
        "outside; after the heal the two stood either side of the charger, neither arriving nor yielding",
        "two robots that claim one label, in any state, leave it to one: in place before on its way, then the "
        "one with less energy (at every label since seed 38002 below), else the lower id; a robot going up "
        "never yields to its partner's stale beacon (agent/healing.py)",
        "tests/agent/test_claims.py, tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario c9 --steps 8000 --seed 71542 --faults kill=8@3862,restart=8@4171,"
        "pause=7@4335-4435,pause=5@3166-3615,corrupt=0.1@1643-2152,delay=2:2@4306-4663",
        "1 depleted: robots paused in place (5 at label 2, 7 on the charger) came back to find a robot on its way "
        "to their label; neither gave way (at label 1 from step 4444 to 5504, three robots in turn)",
        "the same: the robot in place keeps its label",
        "tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario c9 --steps 8000 --seed 79091 --faults dead=8@3379,dead=1@4101,"
        "pause=4@2170-2732,delay=4:2@2268-2689,corrupt=0.05@4018-4738",
        "min SoC 0.13: robot 4, paused on the charger, came back beside robots on their way to label 1 (5, "
        "then 3); label 1 claimed twice for 470 steps",
        "the same",
        "tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario c9 --steps 8000 --seed 79091 --faults dead=8@3379,dead=1@4101,"
        "pause=4@2170-2732,delay=4:2@2268-2689,corrupt=0.05@4018-4738",
        "with the claims fixed, min SoC 0.13 again: robot 5, Joining label 6, stood 12 cm short of its spot for "
        "1300 steps, jostled against robot 2 (Joined at label 8 but beside label 6, unguided); each push of a cm "
        "or two reset its blocked timer, and label 4's holder could not recharge while its successor was Joining",
        "only a push of pushed_away_cm (10 cm) beyond the closest yet is a new attempt (agent/healing.py)",
        "tests/agent/test_jostled_arrival.py, tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario d9 --steps 8000 --seed 30724 --faults restart=7@2805,delay=2:2@3958-4861,"
        "dup=0.05@3508-3844,corrupt=0.07@1886-2870,partition=1815-2217:2+4",
        "5 depleted: robot 5, going up to label 1, stood 11 cm from the pad for 2900 steps, pushed back by robot 4, "
        "Joined at label 2 but left beside the pad after the partition and guided by nobody (only a Joined label "
        "1 guides it); d9 seed 61495 (1 depleted) the same with a robot Joined at label 2 on the pad itself",
        "a robot blocked near label 1 takes it too (it guides the robots in its way to their places) and keeps "
        "closing in on the charger (agent/healing.py, agent/entry.py)",
        "tests/agent/test_healing.py, tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario c9 --steps 8000 --seed 38002 --faults partition=4399-4951:5+7+8+9,"
        "pause=9@3479-3641,dup=0.24@2610-3229,delay=3:2@2833-3774",
        "min SoC 0.22 (chaos, 1 of the first 159 schedules of seed 1): partitioned with robots 5, 7, 8, 9, robot 8 "
        "on the charger approved robot 9's exchange though it could not hear the station, the only guide to label "
        "1; robot 9 went Free, and after the heal, back at label 2, it yielded label 2 to a stronger robot by id",
        "label 1's holder approves an exchange only while it hears the station (agent/decide.py); of two robots "
        "that claim one label, the one with less energy keeps it at every label, not only at label 1 "
        "(agent/healing.py)",
        "tests/agent/test_decide.py, tests/agent/test_claims.py, tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario c9 --steps 8000 --seed 91155 --faults delay=2:3@2309-3060,kill=8@4966",
        "healed 1722 steps after the kill (5 more such of 500 schedules, 1583-2344): the hole ended at label 8, "
        "out of earshot of label 9's holder, which went Free on the vacancy notice and took label 9 back every "
        "refused_label_wait (100 ticks), before its orbit brought it within earshot of label 8's predecessor",
        "a leaf gone Free for a noticed vacancy leaves its label alone for noticed_leave_wait (600 ticks; "
        "agent/entry.py)",
        "tests/agent/test_noticed_vacancy.py, tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario c9 --steps 2400 --seed 41246 --faults kill=1@503,loss=0.19@318-900",
        "healed never (chaos --steps 2400 --window 300-900, faults during formation; 2 of 10): robot 1 died on the "
        "charger, robot 9 healed up from label 8 to label 6, and nobody else had heard label 8 held, so nobody "
        "noticed it empty; labels 1-7 and 9 held to the end",
        "a robot that leaves its label by a healing move counts it as heard held (by itself) at that tick, so as "
        "the new label's holder it notices the hole it left (agent/entry.py); the prefix held 828 steps after",
        "tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario c9 --steps 8000 --seed 99416 --faults delay=2@2781-3138,"
        "partition=1932-2348:0+1+2+6,pause=9@3445-3522,burst=0.11:15@2904-3657",
        "min SoC 0.10 (chaos, 1 of 500 schedules of seed 1): label 1's holder paused while robot 8, the weakest, went "
        "up from label 4 to label 2; it lost its guidance, applied again for label 2 (its partner had gone back "
        "there), was refused and went Free; healing closed label 4 behind it and it found a label only at a leaf, "
        "400 cm from the charger",
        "a robot that loses its way going up keeps the label it came from aside while it applies again, and takes "
        "it back when refused or unanswered (agent/entry.py): min SoC 0.27 (other moves of the schedule remain)",
        "tests/agent/test_entry.py",
    ),
    (
        "swarmfw run --scenario c9 --steps 2400 --seed 41246 --faults kill=1@551,loss=0.19@468-900",
        "healed: never (chaos over Zenoh in real time, 1 of 10 schedules of seed 1, and in process alike): robot 1 "
        "died at label 2 while the pattern formed; healing filled label 2, but label 8 had never been held (label 9 "
        "was taken first), and only a label once heard held was noticed, so labels 1-7 and 9 stayed held, never 8",
        "a successor label never held counts as held from when its predecessor took its own label (agent/healing.py): "
        "noticed, it draws label 9's holder",
        "tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario c9 --steps 8000 --seed 85854 --faults partition=2370-2439:1+6+8,delay=3@2296-2426,"
        "delay=3@3090-3963,partition=3224-3616:3+4+9,corrupt=0.02@4644-5000",
        "1 depleted (chaos, 1 of 500 schedules of seed 1, once a robot lost going up went back to its label): delayed "
        "frames displaced a branch; robot 6 Joined label 9 guided by a label 7 that stood 330 cm from its place, "
        "stayed there when label 7 moved back out of its range, never exchanged, and ran empty at step 7284",
        "a Joined robot that has heard nobody hold its predecessor's label for 60 s goes Free and finds a label "
        "again (agent/healing.py, predecessor_gone_timeout): min SoC 0.38",
        "tests/agent/test_healing.py, tests/deploy/test_chaos_schedules.py",
    ),
    (
        "swarmfw run --scenario b7 --steps 8000 --seed 23146 --faults partition=2017-2455:0,"
        "burst=0.28:19@2214-3131,partition=4795-4890:1+2+5+6",
        "min SoC 0.24 (chaos, 1 of 100 b-7 schedules of seed 1): in a burst of lost frames robot 6, weak, moved up "
        "by healing from label 3 to label 2, which robot 7 held in place; hearing it, robot 6 gave label 2 up, went "
        "Free and re-entered at a leaf, 300 steps from the queue it had been in",
        "a robot that moved from a label of its own (healing, or lost going up) and finds the new one another's "
        "applies again for the one it left, once, before it goes Free (agent/decide.py, condition 19): min SoC 0.27",
        "tests/agent/test_healing.py, tests/deploy/test_chaos_schedules.py",
    ),
)
"""Schedules ``swarmfw chaos`` found that broke the swarm, what broke, the fix and its tests (issue 22)."""


def _run_chaos(args: argparse.Namespace) -> tuple[argparse.Namespace, list[dict[str, Any]]]:
    """The chaos batch (resumed from ``--work``/chaos: runs finished there are not run again)."""
    batch = ["--schedules", str(args.chaos), "--seed", str(args.chaos_seed), "--steps", str(args.steps)]
    for scenario in args.chaos_scenario or ():
        batch += ["--scenario", scenario]
    chaos_args = chaos.parse_args([*batch, "--out", str(args.work / "chaos"), "--no-progress"])
    chaos_results = chaos.run_batch(chaos_args)
    broken = sum(bool(r["broken"]) for r in chaos_results)
    print(f"chaos: {len(chaos_results)} random schedules, {broken} broke an invariant", flush=True)
    return chaos_args, chaos_results


CHAOS_HEADING = "## Chaos: random fault schedules"


def _chaos_section(args: argparse.Namespace | None, results: list[dict[str, Any]] | None) -> str:
    lines = [CHAOS_HEADING, ""]
    if args is not None and results is not None:
        broken = sum(bool(r["broken"]) for r in results)
        kinds = args.kinds.replace(",", ", ")
        names = list(dict.fromkeys(r["scenario"] for r in results))
        on = names[0] if len(names) == 1 else f"each of {', '.join(names)}"
        given = "".join(f" --chaos-scenario {name}" for name in names if names != ["c9"])
        lines += [
            f"`swarmfw chaos --schedules {args.schedules} --seed {args.seed} --steps {results[0]['steps']}` drew "
            f"{args.schedules} random schedules on {on} ({args.faults} faults each of "
            f"{kinds}; every step of them in {results[0]['window']}; at most {args.removed} robots removed for "
            f"good) and ran them in process. Each run must show: it ran, a complete summary, 0 depleted, the "
            f"survivors' min SoC >= {args.min_soc}, every robot not removed for good Joined again after the last "
            f"fault, and the tree's prefix held again within {args.heal_within} steps of it. **{broken} of "
            f"{len(results)} runs broke an invariant.** Regenerate with:",
            "",
            "```sh",
            f".venv/bin/swarmfw reliability --chaos-only --chaos {args.schedules} --chaos-seed {args.seed}"
            f" --steps {results[0]['steps']}{given}",
            "```",
            "",
            chaos.table(results).rstrip("\n"),
            "",
        ]
    lines += [
        "Found by chaos, and fixed (each schedule is a test; `swarmfw run` reproduces it):",
        "",
        "| schedule | what broke | the fix | tests |",
        "|---|---|---|---|",
        *(f"| `{command}` | {broke} | {fix} | {tests} |" for command, broke, fix, tests in CHAOS_FOUND),
        "",
    ]
    return "\n".join(lines)


def _fuzz_section(report: FuzzReport | None) -> str:
    if report is None:
        return ""
    data = report.as_dict()
    lines = [
        "## Hostile input: the decoders under fuzzing",
        "",
        f"`swarmfw fuzz --inputs {data['inputs']} --seed {data['seed']}` fed {data['inputs']:,} random and mutated "
        "inputs (bit flips, truncations, extensions, type swaps, NaN, infinities and huge numbers in valid frames) "
        "through every decoder the world and the agents use: radio frames, the sensor, actuator, radio rx batch, "
        "telemetry and radio tx envelopes, and the world's check of a robot's commands. Every input is accepted "
        "(and must re-encode to itself) or rejected with a counted reason; anything else is a crash.",
        "",
        f"**{data['crashes']} crashes**, {data['accepted']:,} accepted, in {data['seconds']:.0f} s.",
        "",
        "| rejected because | inputs |",
        "|---|---|",
        *(f"| `{reason}` | {count:,} |" for reason, count in sorted(data["rejected"].items(), key=lambda kv: -kv[1])),
        "",
    ]
    return "\n".join(lines)


ROGUE_SECTION = """## Rogue clients on a run's bus

Every launched run gets fresh per-process credentials (`OUT/bus-auth/`, each file 0600) and a router access
control generated from `protocol/keys.py` (default deny). `tests/system/test_rogue_clients.py` attacks a lockstep
run while it steps: a client without credentials (refused: it cannot open a session), the telemetry monitor
publishing `stop` and commands, and a client holding robot 2's own credentials that puts robot 3's commands and
radio frames, the station's frames, sensor frames and the world's `stop` (all dropped by the router's access
control), and garbage, NaN and 1e9 cm/s wheel speeds on robot 2's own key (dropped by the world and counted in
`rejected`, by reason). The run's `trajectory_sha256` equals the undisturbed in-process run's, no agent is lost,
and the same attack on an open bus does change the run (its twin in the same test). What is not covered: a thief
of robot K's credentials can still speak as robot K (one login per robot, not per process), and a relay router's
link to the world carries the world's rights on the relay's side (it listens for its agents on loopback only).
"""


def _report(rows: list[_Done], args: argparse.Namespace) -> str:
    lines = [
        "# Reliability: the swarm under faults",
        "",
        f"Pattern {args.pattern}, 9 robots, {args.steps} steps, seed {args.seed}, {args.transport} lockstep "
        "(one process per robot over Zenoh unless said). Regenerate with:",
        "",
        "```sh",
        f".venv/bin/swarmfw reliability --transport {args.transport} --steps {args.steps} --seed {args.seed}",
        "```",
        "",
        "| faults | what it means | min SoC | depleted | formed | healed | Joined from 4000 | exchanges "
        "| frames dropped | checks |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        run, summary, swarm = row.run, row.summary, row.swarm
        frames = summary["faults"]["frames"]
        dropped = frames["lost"] + frames["burst_lost"] + frames["partitioned"]
        checks = "; ".join(f"{name}: {'met' if ok else '**not met**'}" for name, ok in row.verdicts)
        lines.append(
            f"| `{run.faults or 'none'}` | {run.meaning} | {summary['min_soc']} | {summary['depleted']} "
            f"| {summary['formed_step']} | {summary['healed_step']} | {swarm.joined_share(4000):.2f} "
            f"| {summary['exchanges']} | {dropped} | {checks} |"
        )
    lines += [
        "",
        "Columns: *min SoC* over the robots not removed by a fault; *depleted* counts robots that ran empty (not "
        "those killed or emptied on purpose); *formed* the first step every pattern label was in place; *healed* "
        "the first step after the last removal at which labels 1..(live robots) were each held by a Joined robot "
        "within 30 cm; *Joined from 4000* the mean share of live robots in Joined from step 4000 on; *frames "
        "dropped* lost + burst-lost + partitioned radio frames.",
        "",
    ]
    return "\n".join(lines)
