"""The memo of decoded payloads: shared by the firmwares of one process, it changes no decision, only how often a
payload is decoded; each firmware still counts its own bad frames."""

from __future__ import annotations

from agent.sense import DecodeMemo, FrameDecoder
from deploy.config.scenario import apply_overrides, default_scenario, firmware_for
from deploy.processes.run import InProcessRun
from protocol import radio

BEACON = radio.encode(radio.Beacon(state=4, label=3, soc=0.5))


def test_decoders_sharing_a_memo_decode_a_payload_once_and_count_their_own_bad_frames() -> None:
    memo = DecodeMemo(8)
    first, second = FrameDecoder(memo), FrameDecoder(memo)
    message = first.decode(BEACON)
    assert message == radio.decode(BEACON)
    assert second.decode(BEACON) is message  # the second decoder found it in the shared memo
    assert second.decode(b"\xff\x00") is None and first.decode(BEACON[:-1] + b"\x00") is None
    assert (first.bad_frames, second.bad_frames) == (1, 1)
    assert list(memo.decoded) == [BEACON]  # bad frames are never remembered


def test_a_full_memo_forgets_and_starts_again() -> None:
    memo = DecodeMemo(2)
    decoder = FrameDecoder(memo)
    payloads = [radio.encode(radio.Beacon(state=1, label=label, soc=1.0)) for label in (1, 2, 3)]
    for payload in payloads:
        assert decoder.decode(payload) == radio.decode(payload)
    assert list(memo.decoded) == payloads[2:]


def test_a_swarm_sharing_one_memo_moves_as_one_with_a_memo_each() -> None:
    scenario = apply_overrides(default_scenario("c"), robots=9, steps=400, seed=2)
    shared = InProcessRun(scenario, None)  # every firmware built by deploy.config.scenario.swarm_firmware
    alone = InProcessRun(scenario, None, lambda robot_id, station: firmware_for(scenario, robot_id, station))
    shared.run_to(400)
    alone.run_to(400)
    assert shared.finish()["trajectory_sha256"] == alone.finish()["trajectory_sha256"]
