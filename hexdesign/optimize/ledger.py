"""The budget ledger: which worker holds which evaluation slot of a study's stage.

Optuna alone cannot make a study's budget exact under concurrent workers: counting trials and
creating one are two steps, its QMC sampler reads the next index before writing it, and a killed
worker's trial only goes stale when it has a heartbeat row. The ledger is two small tables of our
own in the study's database (created if missing) that turn every such decision into ONE SQL
statement, atomic on SQLite and PostgreSQL alike:

- ``hexdesign_slots(study, stage, slot)``: slot k of a stage is claimed by INSERT (the primary key
  makes exactly one worker win) and taken over by compare-and-swap on its ``claims`` counter; the
  row holds the owner (host, pid, process start, token), a lease its heartbeat refreshes, the design
  once drawn (so a retry evaluates the same point) and, before the trial is told, the outcome (so a
  worker killed inside ``tell`` or the MLflow logging loses nothing and repeats nothing).
  A design's digest is unique in the study: two workers whose samplers propose the same point (a GP
  whose acquisition maximum both found) cannot both keep it.
- ``hexdesign_once(study, key)``: values written once (CMA-ES start point, each generation's points; with
  feasible_only, the one trial told for each rejected draw of a Sobol or random slot, ``rejection:<stage>:<slot>:<n>``).
- ``hexdesign_counters(study, key)``: counters advanced by compare-and-swap (the next Sobol index of a
  stage that rejects infeasible points: concurrent workers never draw one index twice), each index taken
  stored under its holder's key in ``hexdesign_once`` in the same transaction (a retry draws the same).

Slot states: ``claimed`` (being drawn or evaluated) -> ``telling`` (outcome durable) -> ``done``.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import sqlalchemy as sa

META = sa.MetaData()
SLOTS = sa.Table(
    "hexdesign_slots", META,
    sa.Column("study", sa.String(512), primary_key=True),
    sa.Column("stage", sa.String(256), primary_key=True),
    sa.Column("slot", sa.Integer, primary_key=True, autoincrement=False),
    sa.Column("state", sa.String(16), nullable=False),
    sa.Column("claims", sa.Integer, nullable=False),
    sa.Column("owner", sa.String(256)),
    sa.Column("lease", sa.Float, nullable=False),
    sa.Column("interruptions", sa.Integer, nullable=False, default=0),
    sa.Column("trial_id", sa.Integer),
    sa.Column("design", sa.Text),  # JSON {"xi": [...], "sampler": name}
    sa.Column("outcome", sa.Text),  # JSON of the Outcome, written before the trial is told
    sa.Column("digest", sa.String(64)),  # of the design: unique, so two slots never hold one design
    sa.UniqueConstraint("study", "digest", name="hexdesign_slots_unique_design"),
)
ONCE = sa.Table(
    "hexdesign_once", META,
    sa.Column("study", sa.String(512), primary_key=True),
    sa.Column("key", sa.String(256), primary_key=True),
    sa.Column("value", sa.Text, nullable=False),
)

COUNTERS = sa.Table(
    "hexdesign_counters", META,
    sa.Column("study", sa.String(512), primary_key=True),
    sa.Column("key", sa.String(256), primary_key=True),
    sa.Column("value", sa.Integer, nullable=False),
)

class _Moved(Exception):
    """A compare-and-swap that found the value moved (rolls its transaction back)."""


def design_digest(xi) -> str:
    """The design's identity in the ledger (unique per study)."""
    return hashlib.sha256(json.dumps([float(v) for v in xi]).encode()).hexdigest()


_LIVE_TOKENS: set[str] = set()  # owners alive in this process (a runner that raised is not)


def _proc_start(pid: int) -> str:
    """The process's start time in clock ticks (Linux), '' where /proc is not there."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return "Z" if fields[0] in ("Z", "X") else fields[19]
    except (OSError, IndexError):
        return ""


def process_age_s() -> float:
    """Seconds since this process started (Linux: its /proc start time against the uptime; elsewhere 0)."""
    ticks = _proc_start(os.getpid())
    try:
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return max(0.0, uptime - int(ticks) / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0


@dataclass(frozen=True)
class Owner:
    """Who holds a slot: host and pid (a dead pid of this host frees its slots at once;
    another host's slots go free when their lease expires), process start time
    (a reused pid is not the same owner) and a token per runner."""

    host: str
    pid: int
    start: str
    token: str

    @classmethod
    def me(cls) -> Owner:
        return cls(socket.gethostname(), os.getpid(), _proc_start(os.getpid()), uuid.uuid4().hex[:12])

    def encode(self) -> str:
        return f"{self.host}|{self.pid}|{self.start}|{self.token}"

    @classmethod
    def decode(cls, s: str) -> Owner:
        host, pid, start, token = s.rsplit("|", 3)
        return cls(host, int(pid), start, token)


def owner_alive(encoded: str | None, lease: float, grace_s: float, now: float | None = None) -> bool:
    """False when the slot's owner is gone: no owner, a runner of this process that stopped, a pid of
    this host that exited (or was reused); on another host, a lease not refreshed for grace_s. A live
    process of this host keeps its slots however slow it is (its heartbeat may starve under load)."""
    if not encoded:
        return False
    o = Owner.decode(encoded)
    if o.host != socket.gethostname():
        return (now if now is not None else time.time()) - lease <= grace_s
    if o.pid == os.getpid():
        return o.token in _LIVE_TOKENS
    try:
        os.kill(o.pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    start = _proc_start(o.pid)
    return not (start == "Z" or (start and o.start and start != o.start))


@dataclass
class Slot:
    stage: str
    slot: int
    state: str
    claims: int
    owner: str | None
    lease: float
    interruptions: int
    trial_id: int | None
    design: dict | None
    outcome: dict | None

    @classmethod
    def of(cls, r) -> Slot:
        return cls(r.stage, r.slot, r.state, r.claims, r.owner, r.lease, r.interruptions or 0, r.trial_id,
                   json.loads(r.design) if r.design else None, json.loads(r.outcome) if r.outcome else None)


class Ledger:
    """The slot and write-once tables of one study, on the study's own SQLAlchemy engine."""

    def __init__(self, engine: sa.Engine, study: str, owner: Owner, grace_s: float):
        self.engine, self.study, self.owner, self.grace_s = engine, study, owner, grace_s
        for attempt in range(5):
            try:
                META.create_all(engine, checkfirst=True)
                break
            except sa.exc.DatabaseError:  # another worker created them at the same moment
                time.sleep(0.2 * (attempt + 1))
        else:
            META.create_all(engine, checkfirst=True)

    def _key(self, stage: str, slot: int):
        return sa.and_(SLOTS.c.study == self.study, SLOTS.c.stage == stage, SLOTS.c.slot == slot)

    def _update(self, where, **values) -> bool:
        with self.engine.begin() as c:
            return c.execute(SLOTS.update().where(where).values(**values)).rowcount == 1

    # ------------------------------------------------------------------ reading
    def slots(self, stage: str) -> dict[int, Slot]:
        with self.engine.connect() as c:
            rows = c.execute(SLOTS.select().where(SLOTS.c.study == self.study, SLOTS.c.stage == stage)).fetchall()
        return {r.slot: Slot.of(r) for r in rows}

    def alive(self, s: Slot) -> bool:
        return owner_alive(s.owner, s.lease, self.grace_s)

    # ------------------------------------------------------------------ claiming
    def insert(self, stage: str, slot: int) -> Slot | None:
        """Claim a slot nobody has claimed yet; None when another worker's INSERT came first."""
        row = dict(study=self.study, stage=stage, slot=slot, state="claimed", claims=1, owner=self.owner.encode(),
                   lease=time.time(), interruptions=0)
        try:
            with self.engine.begin() as c:
                c.execute(SLOTS.insert().values(**row))
        except sa.exc.IntegrityError:
            return None
        return Slot(stage, slot, "claimed", 1, row["owner"], row["lease"], 0, None, None, None)

    def take(self, s: Slot) -> Slot | None:
        """Take over a slot that is free or whose owner is gone (compare-and-swap on its claims counter)."""
        now = time.time()
        lost = s.interruptions + (1 if s.owner is not None and s.state == "claimed" else 0)
        if not self._update(sa.and_(self._key(s.stage, s.slot), SLOTS.c.claims == s.claims, SLOTS.c.state == s.state),
                            claims=s.claims + 1, owner=self.owner.encode(), lease=now, interruptions=lost):
            return None
        return Slot(s.stage, s.slot, s.state, s.claims + 1, self.owner.encode(), now, lost, s.trial_id, s.design, s.outcome)

    def free(self, s: Slot) -> Slot | None:
        """Free a dead owner's claimed slot for any worker to retry; the freed row, or None if it moved."""
        if not self._update(sa.and_(self._key(s.stage, s.slot), SLOTS.c.claims == s.claims, SLOTS.c.state == "claimed"),
                            claims=s.claims + 1, owner=None, lease=0.0, interruptions=s.interruptions + 1):
            return None
        return Slot(s.stage, s.slot, s.state, s.claims + 1, None, 0.0, s.interruptions + 1, s.trial_id, s.design, s.outcome)

    def _mine(self, s: Slot, state: str = "claimed"):
        return sa.and_(self._key(s.stage, s.slot), SLOTS.c.claims == s.claims, SLOTS.c.state == state)

    def set_trial(self, s: Slot, trial_id: int, design: dict) -> bool | None:
        """Store the slot's trial and design: True; False when the slot was taken over; None when another
        slot holds the same design (two samplers proposed one point: the caller draws again)."""
        digest = design_digest(design["xi"])
        try:
            ok = self._update(self._mine(s), trial_id=trial_id, design=json.dumps(design), digest=digest)
        except sa.exc.IntegrityError:
            return None
        if ok:
            s.trial_id, s.design = trial_id, design
        return ok

    def made_progress(self, s: Slot, stages_done: int) -> bool:
        """The slot's evaluation kept a checkpoint after `stages_done` halving stages. Further than any attempt of the
        slot got before, its interruptions so far no longer count toward giving up; the same boundary again (a retry
        whose batch had other partners starts over) is no progress. False when not reset (or taken over)."""
        key = f"progress:{s.stage}:{s.slot}"
        where = sa.and_(COUNTERS.c.study == self.study, COUNTERS.c.key == key)
        try:
            with self.engine.begin() as c:
                best = c.execute(sa.select(COUNTERS.c.value).where(where)).scalar()
                if best is not None and stages_done <= best:
                    return False
                if c.execute(SLOTS.update().where(self._mine(s)).values(interruptions=0)).rowcount != 1:
                    return False
                if best is None:
                    c.execute(COUNTERS.insert().values(study=self.study, key=key, value=int(stages_done)))
                else:
                    c.execute(COUNTERS.update().where(where).values(value=int(stages_done)))
        except sa.exc.IntegrityError:  # a worker that took the slot over recorded it first
            return False
        s.interruptions = 0
        return True

    def set_trial_id(self, s: Slot, trial_id: int) -> bool:
        """Point the slot at its trial without a design (a slot given up before one was drawn)."""
        if self._update(self._mine(s), trial_id=trial_id):
            s.trial_id = trial_id
            return True
        return False

    def to_telling(self, s: Slot, outcome: dict) -> bool:
        """Make the outcome durable; False when the slot was taken over (this worker was given up)."""
        if self._update(self._mine(s), state="telling", outcome=json.dumps(outcome, default=str)):
            s.state, s.outcome = "telling", outcome
            return True
        return False

    def to_done(self, s: Slot) -> bool:
        return self._update(self._mine(s, "telling"), state="done", owner=None)

    def release(self, s: Slot, interrupted: bool = True) -> bool:
        """Give an interrupted slot back (its design kept) so that any worker retries it; interrupted=False: a slot
        returned before its evaluation began (a time budget), which does not count toward giving it up."""
        return self._update(self._mine(s), claims=s.claims + 1, owner=None, lease=0.0,
                            interruptions=s.interruptions + (1 if interrupted else 0))

    # ------------------------------------------------------------------ liveness
    def refresh(self) -> None:
        with self.engine.begin() as c:
            c.execute(SLOTS.update().where(SLOTS.c.study == self.study, SLOTS.c.owner == self.owner.encode(),
                                           SLOTS.c.state != "done").values(lease=time.time()))

    # ------------------------------------------------------------------ write-once values
    def peek(self, key: str):
        """The value stored under key, or None while there is none."""
        with self.engine.connect() as c:
            got = c.execute(sa.select(ONCE.c.value).where(ONCE.c.study == self.study, ONCE.c.key == key)).scalar()
        return None if got is None else json.loads(got)

    def read_once(self, key: str):
        got = self.peek(key)
        if got is None:
            raise RuntimeError(f"the ledger of study {self.study} has no '{key}'")
        return got

    def once(self, key: str, make):
        """The value stored under key; the first caller stores make()'s value, everyone reads that one."""
        with self.engine.connect() as c:
            got = c.execute(sa.select(ONCE.c.value).where(ONCE.c.study == self.study, ONCE.c.key == key)).scalar()
        if got is not None:
            return json.loads(got)
        try:
            with self.engine.begin() as c:
                c.execute(ONCE.insert().values(study=self.study, key=key, value=json.dumps(make())))
        except sa.exc.IntegrityError:
            pass
        with self.engine.connect() as c:
            return json.loads(c.execute(sa.select(ONCE.c.value).where(ONCE.c.study == self.study, ONCE.c.key == key)).scalar())

    # ------------------------------------------------------------------ counters
    def reserve_index(self, counter: str, key: str) -> int:
        """The counter index reserved under `key`: the first call takes the counter's value and advances it, and
        stores it under key, in ONE transaction (a worker killed in between burns no index: a retry of the slot
        reads the same one); concurrent callers with other keys never get one index twice."""
        where = sa.and_(COUNTERS.c.study == self.study, COUNTERS.c.key == counter)
        while True:
            with self.engine.connect() as c:
                held = c.execute(sa.select(ONCE.c.value).where(ONCE.c.study == self.study, ONCE.c.key == key)).scalar()
                got = c.execute(sa.select(COUNTERS.c.value).where(where)).scalar()
            if held is not None:
                return json.loads(held)
            try:
                with self.engine.begin() as c:
                    if got is None:
                        c.execute(COUNTERS.insert().values(study=self.study, key=counter, value=1))
                    elif c.execute(COUNTERS.update().where(where, COUNTERS.c.value == got).values(value=got + 1)).rowcount != 1:
                        raise _Moved  # another worker advanced it first: roll back, read again
                    c.execute(ONCE.insert().values(study=self.study, key=key, value=json.dumps(0 if got is None else got)))
                return 0 if got is None else got
            except (sa.exc.IntegrityError, _Moved):
                pass  # the counter's row inserted or advanced by another worker, or key reserved meanwhile: read again

    def add_done(self, stage: str, slot: int, trial_id: int, design: dict, outcome: dict) -> None:
        """A finished slot written whole (converting a study from before the ledger: hexdesign.optimize.migrate)."""
        with self.engine.begin() as c:
            c.execute(SLOTS.insert().values(study=self.study, stage=stage, slot=slot, state="done", claims=1, owner=None, lease=0.0,
                                            interruptions=0, trial_id=trial_id, design=json.dumps(design),
                                            outcome=json.dumps(outcome, default=str), digest=design_digest(design["xi"])))

    def has_rows(self) -> bool:
        with self.engine.connect() as c:
            return c.execute(sa.select(SLOTS.c.slot).where(SLOTS.c.study == self.study).limit(1)).first() is not None


class Lease:
    """Keeps this runner's slots alive: registers its token in the process and refreshes the lease
    of every slot it holds each `interval` seconds, from a thread (evaluations may block for hours)."""

    def __init__(self, ledger: Ledger, interval: float):
        self.ledger, self.interval, self.stop = ledger, interval, threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True, name="hexdesign-lease")

    def _run(self):
        while not self.stop.wait(self.interval):
            try:
                self.ledger.refresh()
            except sa.exc.SQLAlchemyError:
                pass  # a busy database: the next tick refreshes; the grace is two intervals

    def __enter__(self):
        _LIVE_TOKENS.add(self.ledger.owner.token)
        self.thread.start()
        return self

    def __exit__(self, *exc):
        _LIVE_TOKENS.discard(self.ledger.owner.token)
        self.stop.set()
        # not waiting out a refresh stuck on a lock (Ctrl-C inside a write of this process holds it until the interrupted
        # frames are gone): the thread is a daemon, and a late refresh matches none of the slots given back by then
        self.thread.join(timeout=max(1.0, 2 * self.interval))
