"""The lockstep rule of docs/link.md, sans-IO: when to wait for a client, and for what.

After publishing sample k the simulator waits for the SET_ATTITUDE_TARGET carrying the
time_boot_ms of sample k, if a client is answering: one has sent a keyed target (non-zero
time_boot_ms) in the last second of vehicle time, has not missed its last deadline, and
has not ended its pass (ILC_PASS -1). Otherwise it waits only until any message arrives,
or for the short idle bound, so an idle client still sees time pass. A sample that was
dropped on its way out is not waited for: no client can have answered it. One delayed on
its way out is waited for when it is delivered (``sitl.simulation``), unless a newer one
overtook it: the client answers it in no vehicle time, as it does an undelayed one.
Until some client has sent its first message, time stands still (for a few seconds of
wall time at most): a run is the same however late its client connects, which is what
makes a seeded lockstep run repeatable.
"""

from __future__ import annotations

from enum import Enum

ANSWER_WINDOW_US = 1_000_000
FRAME_US = 10_000  # wait points when no ATTITUDE is streamed


class Wait(Enum):
    NONE = 0  # step at once
    ANSWER = 1  # for the target keyed to this sample
    IDLE = 2  # for any message


class LockstepRule:
    def __init__(self) -> None:
        self.last_keyed_us: int | None = None
        self.answered_ms = -1
        self.lost = True
        self.any_message = False
        self.sample_ms = -1
        self.misses = 0
        self.answers = 0
        self.current = Wait.NONE  # what the open wait point waits for
        self.heard = False  # has any client spoken yet

    def on_message(self) -> None:
        self.any_message = True
        self.heard = True

    def on_keyed_target(self, time_boot_ms: int, now_us: int) -> None:
        self.last_keyed_us = now_us
        self.answered_ms = time_boot_ms
        self.lost = False

    def on_pass_start(self, time_boot_ms: int, now_us: int) -> None:
        """ILC_PASS j comes with the pass's first target: wait for that target now."""
        self.last_keyed_us = now_us
        self.lost = False
        if self.current is Wait.IDLE and self.sample_ms == time_boot_ms:
            self.current = Wait.ANSWER

    def on_pass_end(self) -> None:
        self.lost = True

    def answering(self, now_us: int) -> bool:
        """A client answers samples (keyed targets lately, no missed deadline, no pass end)."""
        return (
            not self.lost
            and self.last_keyed_us is not None
            and now_us - self.last_keyed_us <= ANSWER_WINDOW_US
        )

    def begin(self, sample_ms: int | None, delivered: bool, now_us: int) -> Wait:
        """What to wait for at this wait point (``sample_ms`` None: a frame, no sample)."""
        self.any_message = False
        self.sample_ms = -1 if sample_ms is None else sample_ms
        if sample_ms is not None and delivered and self.answering(now_us):
            self.current = Wait.NONE if self.answered_ms == sample_ms else Wait.ANSWER
        else:
            self.current = Wait.IDLE
        return self.current

    def satisfied(self) -> bool:
        if self.current is Wait.ANSWER:
            return self.answered_ms == self.sample_ms
        if self.current is Wait.IDLE:
            return self.any_message
        return True

    def timed_out(self) -> None:
        if self.current is Wait.ANSWER:
            self.misses += 1
            self.lost = True
        self.current = Wait.NONE

    def done(self) -> None:
        if self.current is Wait.ANSWER:
            self.answers += 1
        self.current = Wait.NONE
