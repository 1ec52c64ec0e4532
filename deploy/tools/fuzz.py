"""``swarmfw fuzz``: feed every decoder on the bus random and mutated bytes; none may fail but in its documented way.

The targets are everything a process reads from the bus or applies from it. They are radio frames
(:func:`protocol.radio.decode`, which may raise only ``RemoteProtocolError``), the envelopes (sensor, actuator, radio rx
batch, telemetry, radio tx: ``protocol.envelope.decode_*``, only ``EnvelopeError``), the telemetry records monitors read
(``protocol.telemetry.decode``, likewise), and the world's acceptance check of a robot's outputs
(:func:`protocol.checks.check_outputs`, which never raises). Each input is a mutation of a valid seed, drawn from one
``random.Random(seed)``:

- bytes: bit flips, a byte set, truncation, extension (random bytes, a copy of the tail, a whole second seed), insertion
  and deletion, splicing two seeds, or plain random bytes. For radio frames a third of them get a fresh CRC trailer, so
  the checks after the CRC (length, beacon state) are reached too;
- structure (envelopes): the seed unpacked, one element replaced (type swaps, NaN/inf/huge/subnormal floats, ints at and
  beyond each field's limits, long payloads) or an array grown, shrunk or dropped, then repacked;
- outputs: :class:`~base.hal.TickOutputs` of special and ill-typed values against several top speeds.

An input is *accepted*, *rejected* or a *crash*. Accepted means decoded, and then it must re-encode to a fixed point: a
radio frame to the same bytes, an envelope to bytes that decode to themselves bit for bit. Rejected means the documented
error, counted by its ``reason``. A crash is anything else, or a failed round trip: there must be none. The command
prints inputs, crashes, accepted, rejected by reason and the time, and with ``--out DIR`` writes them to
``DIR/fuzz.json``. The exit status is 1 if anything crashed.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import msgpack

from base.errors import SwarmfwError
from base.hal import RadioFrame, Telemetry, TickInputs, TickOutputs
from protocol import envelope, radio, telemetry
from protocol.checks import LABEL_FIELD_MAX, MAX_BROADCASTS, MAX_FRAMES, STEP_MAX, check_outputs
from protocol.envelope import EnvelopeError
from protocol.radio import MTU_BYTES, ROBOT_ID_MAX, RemoteProtocolError
from protocol.telemetry import LoggedEvent, SceneRecord, StepRecord, Target, encode_scene, encode_step

DEFAULT_INPUTS = 1_000_000
FUZZ_FILE = "fuzz.json"
CRASH_EXAMPLES = 20

_FLOATS = (
    math.nan,
    -math.nan,
    math.inf,
    -math.inf,
    -0.0,
    0.0,
    5e-324,
    2.2250738585072014e-308,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    1e300,
    25.0,
    25.000001,
    -25.0,
    1.0,
    0.5,
    -1.0,
)
_INTS = (
    -(2**63),
    -(2**31),
    -2,
    -1,
    0,
    1,
    6,
    7,
    0xFFFE,
    ROBOT_ID_MAX,
    ROBOT_ID_MAX + 1,
    LABEL_FIELD_MAX + 1,
    STEP_MAX,
    STEP_MAX + 1,
    2**32,
    2**63 - 1,
    2**64 - 1,
)
_OTHERS: tuple[Any, ...] = (
    True,
    False,
    None,
    "",
    "x",
    b"",
    b"\x01",
    bytes(MTU_BYTES),
    bytes(MTU_BYTES + 1),
    bytes(300),
    [],
    [[]],
    {},
    {"k": 1},
    msgpack.ExtType(5, b"\x00"),
)
_SPEEDS = (25.0, 10.0, 0.0, 5e-324, math.inf, math.nan)
_BROADCASTS: tuple[tuple[Any, ...], ...] = (
    (),
    (b"\x01\x02",),
    (b"", bytes(MTU_BYTES), b"\x05"),
    (bytes(MTU_BYTES + 1),),
    (b"\x01", "not bytes"),
    (b"\x01",) * MAX_BROADCASTS,
    (b"\x01",) * (MAX_BROADCASTS + 1),
)


def _radio_seeds() -> list[bytes]:
    messages: list[radio.Message] = [
        radio.Beacon(6, 0xFFFE, 0.5),
        radio.Beacon(0, -1, 1.0),
        radio.LabelApply(0),
        radio.LabelConfirm(-1, 42),
        radio.LabelReject(7, ROBOT_ID_MAX),
        radio.Guidance(3, math.pi, 100.0, math.pi / 2),
        radio.ExchangeRequest(5, 0.25),
        radio.ExchangeApprove(5, 9),
        radio.ExchangeDeny(5, 9),
        radio.GoDownApply(12),
    ]
    return [radio.encode(message) for message in messages]


def _envelope_seeds(frames: list[bytes]) -> dict[str, list[bytes]]:
    rows = [RadioFrame(i + 1, 10.0 * i, -0.5 * i, payload) for i, payload in enumerate(frames)]
    outputs = TickOutputs(12.5, -25.0, tuple(frames[:3]), True, Telemetry(3, 7))
    return {
        "sensor": [
            envelope.encode_sensor(0, TickInputs(0, (), 1.0)),
            envelope.encode_sensor(256, TickInputs(7, tuple(rows[:2]), 0.5)),
            envelope.encode_sensor(STEP_MAX, TickInputs(STEP_MAX, tuple(rows), -0.0)),
        ],
        "actuator": [
            envelope.encode_actuator(0, TickOutputs(0.0, 0.0, (), False, Telemetry(-1, -1))),
            envelope.encode_actuator(7, outputs),
        ],
        "radio_rx_batch": [envelope.encode_radio_rx_batch([]), envelope.encode_radio_rx_batch(rows)],
        "telemetry": [
            envelope.encode_telemetry(0, 5, 1.0, -0.0, 0.0, 0, -1, 1.5),
            envelope.encode_telemetry(9000, ROBOT_ID_MAX, -150.25, 3e5, -math.pi, 6, LABEL_FIELD_MAX, 0.0),
        ],
        "radio_tx": list(frames),
        "telemetry_record": [
            encode_scene(SceneRecord("c", 8000, 0.1, 8.5, 8.0, 10.0, 30.0, 2, (1, 2), (Target(1, 0, 0.0, 0.0),))),
            encode_step(
                StepRecord(
                    7,
                    (1, 2),
                    (1.5, -0.0),
                    (2.0, 3e5),
                    (0.0, -math.pi),
                    (3, -1),
                    (1, -1),
                    (0.5, 0.0),
                    (True, False),
                    (1,),
                    ((0, 1),),
                    0.5,
                    False,
                    (LoggedEvent(7, "fault", 2, "WARN", "R2 killed"),),
                    3,
                )
            ),
        ],
    }


# --- mutations -----------------------------------------------------------------------------------------------


def _mutate_bytes(rng: random.Random, data: bytes, seeds: list[bytes]) -> bytes:
    choice = rng.randrange(9)
    buf = bytearray(data)
    if choice == 0 and buf:  # flip 1..4 bits
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(buf) * 8)
            buf[i >> 3] ^= 1 << (i & 7)
    elif choice == 1 and buf:
        buf[rng.randrange(len(buf))] = rng.randrange(256)
    elif choice == 2:
        del buf[rng.randrange(len(buf) + 1) :]
    elif choice == 3:
        buf += rng.randbytes(rng.randint(1, 16))
    elif choice == 4 and buf:
        cut = rng.randrange(len(buf))
        buf += buf[cut:] * rng.randint(1, 4)
    elif choice == 5:
        buf += rng.choice(seeds)
    elif choice == 6:
        buf.insert(rng.randrange(len(buf) + 1), rng.randrange(256))
    elif choice == 7 and buf:
        del buf[rng.randrange(len(buf))]
    elif choice == 8:
        other = rng.choice(seeds)
        buf = buf[: rng.randrange(len(buf) + 1)] + other[rng.randrange(len(other) + 1) :]
    else:
        return rng.randbytes(rng.randint(0, 24))
    return bytes(buf)


def _mutate_frame(rng: random.Random, frame: bytes, frames: list[bytes]) -> bytes:
    """A mutated radio frame; a third of them with a fresh CRC trailer, so that the checks past the CRC are hit."""
    data = _mutate_bytes(rng, frame, frames)
    if data and rng.random() < 0.33:
        data = data[:-1] + bytes((radio.crc8(data[:-1]),))
    return data


def _containers(obj: Any, out: list[list[Any]]) -> list[list[Any]]:
    if isinstance(obj, list):
        out.append(obj)
        for item in obj:
            _containers(item, out)
    return out


def _leaf(rng: random.Random) -> Any:
    pool = rng.randrange(3)
    if pool == 0:
        return rng.choice(_FLOATS)
    if pool == 1:
        return rng.choice(_INTS)
    return rng.choice(_OTHERS)


def _mutate_structure(rng: random.Random, data: bytes) -> bytes:
    tree = msgpack.unpackb(data, raw=False, use_list=True)
    arrays = _containers(tree, [])
    if not arrays:
        return data
    array = rng.choice(arrays)
    choice = rng.randrange(6)
    if choice <= 2 and array:  # replace one element
        i = rng.randrange(len(array))
        array[i] = _leaf(rng)
    elif choice == 3 and array:  # swap a value's type, keeping its meaning where possible
        i = rng.randrange(len(array))
        value = array[i]
        if type(value) is float:
            array[i] = int(value) if math.isfinite(value) else str(value)
        elif type(value) is int:
            array[i] = float(value) if rng.random() < 0.5 else bool(value & 1)
        elif type(value) is bytes:
            array[i] = value.decode("latin-1") if rng.random() < 0.5 else value * rng.randint(2, 4)
        else:
            array[i] = _leaf(rng)
    elif choice == 4:  # grow: repeat an element, a few times or beyond the limits
        if array:
            item = rng.choice(array)
            times = rng.choice((1, 2, MAX_BROADCASTS, MAX_FRAMES + 1 - len(array)))
            array.extend([item] * max(times, 1))
        else:
            array.append(_leaf(rng))
    elif array:  # shrink
        del array[rng.randrange(len(array))]
    try:
        return bytes(msgpack.packb(tree, use_bin_type=True))
    except (OverflowError, TypeError, ValueError):
        return data


def _outputs(rng: random.Random, actuator_seeds: list[bytes]) -> TickOutputs:
    if rng.random() < 0.3:  # a mutated actuator envelope that decoded, as the world would apply it
        try:
            return envelope.decode_actuator(_mutate_structure(rng, rng.choice(actuator_seeds)))[1]
        except EnvelopeError:
            pass
    values: list[Any] = [rng.choice(_FLOATS) if rng.random() < 0.8 else _leaf(rng) for _ in range(2)]
    broadcasts: Any = rng.choice(_BROADCASTS)
    if rng.random() < 0.05:
        broadcasts = list(broadcasts)
    load: Any = rng.choice((True, False, 1, None))
    state: Any = rng.choice((-2, -1, 0, 6, 7, 3.0, True))
    label: Any = rng.choice((-2, -1, 0, LABEL_FIELD_MAX, LABEL_FIELD_MAX + 1, "7"))
    return TickOutputs(values[0], values[1], broadcasts, load, Telemetry(state, label))


# --- the run -------------------------------------------------------------------------------------------------


@dataclass
class TargetStats:
    inputs: int = 0
    accepted: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    crashes: int = 0


@dataclass
class FuzzReport:
    seed: int
    inputs: int = 0
    crashes: int = 0
    accepted: int = 0
    seconds: float = 0.0
    targets: dict[str, TargetStats] = field(default_factory=dict)
    crash_examples: list[dict[str, str]] = field(default_factory=list)

    @property
    def rejected(self) -> Counter[str]:
        total: Counter[str] = Counter()
        for stats in self.targets.values():
            total.update(stats.rejected)
        return total

    def as_dict(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "inputs": self.inputs,
            "crashes": self.crashes,
            "accepted": self.accepted,
            "rejected": dict(sorted(self.rejected.items())),
            "seconds": round(self.seconds, 3),
            "by_target": {
                name: {
                    "inputs": stats.inputs,
                    "accepted": stats.accepted,
                    "crashes": stats.crashes,
                    "rejected": dict(sorted(stats.rejected.items())),
                }
                for name, stats in self.targets.items()
            },
            "crash_examples": self.crash_examples,
        }


def _radio_round_trip(data: bytes) -> None:
    if radio.encode(radio.decode(data)) != data:
        raise AssertionError("a valid radio frame did not re-encode to its own bytes")


_ENVELOPES: dict[str, tuple[Callable[[bytes], Any], Callable[[Any], bytes]]] = {
    "sensor": (envelope.decode_sensor, lambda d: envelope.encode_sensor(*d)),
    "actuator": (envelope.decode_actuator, lambda d: envelope.encode_actuator(*d)),
    "radio_rx_batch": (envelope.decode_radio_rx_batch, envelope.encode_radio_rx_batch),
    "telemetry": (envelope.decode_telemetry, lambda d: envelope.encode_telemetry(*d)),
    "radio_tx": (envelope.decode_radio_tx, lambda d: bytes(d)),
    "telemetry_record": (telemetry.decode, lambda d: encode_scene(d) if isinstance(d, SceneRecord) else encode_step(d)),
}


def fuzz(seed: int, inputs: int) -> FuzzReport:
    """Run ``inputs`` inputs drawn from ``random.Random(seed)`` through every target (module docstring)."""
    rng = random.Random(seed)
    frames = _radio_seeds()
    seeds = _envelope_seeds(frames)
    names = ["radio", *_ENVELOPES, "outputs"]
    report = FuzzReport(seed, targets={name: TargetStats() for name in names})
    every_seed = [data for group in seeds.values() for data in group] + frames
    started = time.perf_counter()
    for n in range(inputs):
        name = names[n % len(names)]
        stats = report.targets[name]
        stats.inputs += 1
        data = b""
        outputs: TickOutputs | None = None
        try:
            if name == "outputs":
                outputs = _outputs(rng, seeds["actuator"])
                reason = check_outputs(outputs, rng.choice(_SPEEDS))
                if reason is None:
                    stats.accepted += 1
                else:
                    stats.rejected[reason] += 1
                continue
            if name == "radio":
                base = rng.choice(frames)
                data = base if rng.random() < 0.02 else _mutate_frame(rng, base, frames)
                try:
                    radio.decode(data)
                except RemoteProtocolError as err:
                    stats.rejected[err.reason] += 1
                    continue
                _radio_round_trip(data)
                stats.accepted += 1
                continue
            decode, encode = _ENVELOPES[name]
            base = rng.choice(seeds[name])
            roll = rng.random()
            if roll < 0.02:
                data = base
            elif roll < 0.5 and name != "radio_tx":
                data = _mutate_structure(rng, base)
            else:
                data = _mutate_bytes(rng, base, every_seed)
            try:
                decoded = decode(data)
            except EnvelopeError as err:
                stats.rejected[err.reason] += 1
                continue
            again = encode(decoded)
            if encode(decode(again)) != again:
                raise AssertionError("an accepted envelope did not re-encode to a fixed point")
            stats.accepted += 1
        except Exception as err:  # anything but the documented error is a crash
            stats.crashes += 1
            if len(report.crash_examples) < CRASH_EXAMPLES:
                error = f"{type(err).__name__}: {err}"
                shown = data.hex() if outputs is None else repr(outputs)
                report.crash_examples.append({"target": name, "input": shown, "error": error})
    report.seconds = time.perf_counter() - started
    report.inputs = inputs
    report.crashes = sum(stats.crashes for stats in report.targets.values())
    report.accepted = sum(stats.accepted for stats in report.targets.values())
    return report


def print_report(report: FuzzReport, out: TextIO | None = None) -> None:
    out = sys.stdout if out is None else out
    rate = report.inputs / report.seconds if report.seconds > 0 else 0.0
    print(f"swarmfw fuzz: seed {report.seed}", file=out)
    print(f"  inputs    {report.inputs:>12,}", file=out)
    print(f"  crashes   {report.crashes:>12,}", file=out)
    print(f"  accepted  {report.accepted:>12,}", file=out)
    rejected = report.rejected
    print(f"  rejected  {sum(rejected.values()):>12,}", file=out)
    for reason, count in sorted(rejected.items(), key=lambda item: (-item[1], item[0])):
        print(f"    {reason:<16}{count:>10,}", file=out)
    print(f"  time      {report.seconds:>11.1f} s ({rate:,.0f} inputs/s)", file=out)
    print("  by target:", file=out)
    for name, stats in report.targets.items():
        reasons = ", ".join(f"{reason} {count:,}" for reason, count in sorted(stats.rejected.items()))
        line = f"    {name:<15}{stats.inputs:>9,} in, {stats.accepted:>8,} accepted, {stats.crashes} crashes"
        print(f"{line}; rejected: {reasons}", file=out)
    for example in report.crash_examples:
        print(f"  CRASH {example['target']}: {example['error']} on {example['input'][:80]}", file=out)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarmfw fuzz", description="Feed every bus decoder random and mutated inputs; count crashes (must be 0)."
    )
    parser.add_argument("--seed", type=int, default=1, help="seed of the one random generator (default 1)")
    parser.add_argument("--inputs", type=int, default=DEFAULT_INPUTS, help=f"inputs (default {DEFAULT_INPUTS:,})")
    parser.add_argument("--out", type=Path, help=f"write {FUZZ_FILE} into this directory")
    return parser


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.inputs < 0:
        raise SwarmfwError(f"--inputs {args.inputs}: must be 0 or more")
    report = fuzz(args.seed, args.inputs)
    print_report(report)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / FUZZ_FILE
        path.write_text(json.dumps(report.as_dict(), indent=2) + "\n", encoding="utf-8")
        print(f"  wrote {path}")
    return 1 if report.crashes else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
