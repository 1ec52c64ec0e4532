"""Sense: the radio frames and the battery gauge of one tick, turned into what matters to this robot.

:func:`sense` decodes every frame heard since the last tick and stamps its sender into the neighbour table: range and
bearing, and state, label and energy from beacons. For a holding state it also stamps the tick, as the last time the
announced label was heard held. It sorts the rest into a :class:`Heard` record: applications and exchange requests for
our successor labels, vacancy notices, replies to our own application or request, and the latest guidance for our label.
That guidance comes from our predecessor, or from a GoDown robot applying for a sibling label, which still stands on our
predecessor's place. Going up, it comes from our original predecessor when the new one is not heard. Sensing updates the
neighbour table the state holds and nothing else; what the guidance means is :mod:`agent.estimate`'s business.

:class:`FrameDecoder` is the shell's decoder, not robot state: a :class:`DecodeMemo` of recent payloads and its count of
bad frames, in all and by reason. Decoding is a pure function of the bytes, so the firmwares of one process may share
one memo. In process every robot in earshot hears the same beacon, and one of them decodes it. Each firmware counts its
own bad frames.
"""

from __future__ import annotations

from typing import Final

from agent.fsm import State, holding
from agent.state import FirmwareState, GuidanceFix, Setup
from base.hal import RadioFrame
from protocol import radio


class Heard:
    """Frames of one tick that matter to this robot, sorted by kind.

    A plain class, not a dataclass: one is made every tick, and mypyc compiles an ``__init__`` written out, where a
    dataclass's generated one runs interpreted (3,600 instructions, an eighth of sensing at 1,000 robots)."""

    def __init__(
        self,
        *,
        applications: list[tuple[int, int, bool]] | None = None,
        exchange_requests: list[tuple[int, int, float]] | None = None,
        label_reply: bool | None = None,
        exchange_reply: bool | None = None,
        exchange_replier: int = -1,
        guidance: GuidanceFix | None = None,
        vacancy_notices: list[tuple[int, int]] | None = None,
    ) -> None:
        # (sender, label, is_go_down)
        self.applications: list[tuple[int, int, bool]] = [] if applications is None else applications
        # (sender, label, soc)
        self.exchange_requests: list[tuple[int, int, float]] = [] if exchange_requests is None else exchange_requests
        self.label_reply = label_reply  # True confirmed, False rejected, None no reply
        self.exchange_reply = exchange_reply  # True approved, False denied, None no reply
        self.exchange_replier = exchange_replier  # the predecessor that replied to our exchange request
        self.guidance = guidance  # the last guidance this tick for our label from our predecessor
        # (label, hops left) (agent.healing)
        self.vacancy_notices: list[tuple[int, int]] = [] if vacancy_notices is None else vacancy_notices


GO_DOWN: Final = int(State.GO_DOWN)


class Decoded:
    """A good payload's message, and a beacon's fields as this module's own attributes: the message classes are
    interpreted (:mod:`protocol.radio`), and at 1,000 robots nearly every frame heard is a beacon, whose three
    fields sensing would otherwise read through the interpreter on every frame."""

    __slots__ = ("beacon", "label", "message", "soc", "state")

    def __init__(self, message: radio.Message) -> None:
        self.message = message
        if isinstance(message, radio.Beacon):
            self.beacon, self.state, self.label, self.soc = True, message.state, message.label, message.soc
        else:
            self.beacon, self.state, self.label, self.soc = False, -1, -1, 0.0


class DecodeMemo:
    """Payloads decoded lately and their messages (good frames only); forgets them all once ``size`` are held."""

    __slots__ = ("decoded", "size")

    def __init__(self, size: int) -> None:
        self.decoded: dict[bytes, Decoded] = {}
        self.size = size


class FrameDecoder:
    """Decode frames, remembering recent payloads: beacons and guidance repeat byte for byte while robots hold
    still, so most frames are decoded once. A bad frame is counted, in all and by the codec's reason
    (``RemoteProtocolError.reason``: empty, unknown_type, bad_length, bad_crc, out_of_range), and dropped."""

    __slots__ = ("_memo", "bad_frames", "rejected")

    def __init__(self, memo: DecodeMemo) -> None:
        self._memo = memo
        self.bad_frames = 0
        self.rejected: dict[str, int] = {}  # reason -> frames

    def decode(self, payload: bytes) -> radio.Message | None:
        """The message in ``payload``; None for a bad frame."""
        decoded = self.decoded(payload)
        return None if decoded is None else decoded.message

    def decoded(self, payload: bytes) -> Decoded | None:
        """:meth:`decode`, as a :class:`Decoded`."""
        cache = self._memo.decoded
        decoded = cache.get(payload)
        if decoded is None:
            try:
                decoded = Decoded(radio.decode(payload))
            except radio.RemoteProtocolError as err:
                self.bad_frames += 1
                self.rejected[err.reason] = self.rejected.get(err.reason, 0) + 1
                return None
            if len(cache) >= self._memo.size:
                cache.clear()
            cache[payload] = decoded
        return decoded


def sense(setup: Setup, s: FirmwareState, frames: tuple[RadioFrame, ...], t: int, decoder: FrameDecoder) -> Heard:
    """Everything heard at tick ``t``; ``s.neighbours`` is brought up to date (and stale neighbours forgotten)."""
    heard = Heard()
    table = s.neighbours
    held_tick = table.held_tick
    me, label, target_label = setup.robot_id, s.label, s.target_label
    tree = setup.tree
    original_pred = s.partner_id if s.state is State.GO_UP else -1
    for frame in frames:
        nb = table.heard(frame.sender, frame.range_cm, frame.bearing_rad, t)
        decoded = decoder.decoded(frame.payload)
        if decoded is None:
            continue
        msg = decoded.message
        if decoded.beacon:
            nb.state, nb.label, nb.soc = decoded.state, decoded.label, decoded.soc
        elif isinstance(msg, radio.Guidance):
            # from our predecessor (or a sender whose beacon we have not heard yet: it gets the benefit); going up,
            # from our original predecessor while our new one is not heard (paper, GoUp)
            if msg.label == label and label > 0:
                pred = tree.pred(label)
                # a GoDown robot applying for a sibling label of ours still stands on our predecessor's place
                from_pred = (
                    nb.state < 0
                    or nb.label == pred
                    or (nb.state == GO_DOWN and nb.label > 0 and tree.pred(nb.label) == pred)
                )
                if from_pred or (frame.sender == original_pred and heard.guidance is None):
                    heard.guidance = GuidanceFix(
                        t, frame.sender, frame.range_cm, frame.bearing_rad, msg.bearing_rad, msg.error_angle_rad
                    )
        elif isinstance(msg, radio.LabelApply | radio.GoDownApply):
            heard.applications.append((frame.sender, msg.label, isinstance(msg, radio.GoDownApply)))
        elif isinstance(msg, radio.LabelConfirm | radio.LabelReject):
            if msg.applicant == me and msg.label == target_label:
                heard.label_reply = isinstance(msg, radio.LabelConfirm)
        elif isinstance(msg, radio.ExchangeRequest):
            heard.exchange_requests.append((frame.sender, msg.label, msg.soc))
        elif isinstance(msg, radio.ExchangeApprove | radio.ExchangeDeny) and msg.requester == me and msg.label == label:
            heard.exchange_reply = isinstance(msg, radio.ExchangeApprove)  # a reply to our own request
            heard.exchange_replier = frame.sender
        elif isinstance(msg, radio.VacancyNotice):
            heard.vacancy_notices.append((msg.label, msg.hops))
        if holding(nb.state):  # the label its beacon announces is held, as of now
            held_tick[nb.label] = t
    table.expire(t)
    return heard


def quantised_soc(soc: float) -> float:
    """The energy as the radio carries it, so that a robot compares like with like."""
    return round(min(1.0, max(0.0, soc)) * 255.0) / 255.0
