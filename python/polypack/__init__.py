"""polypack recordings as numpy arrays, and polypack's own analysis, from Python.

    import polypack
    rec = polypack.open("run.mcap")            # every topic, as arrays
    rec["/state"]["sigma1"]                    # one row per recorded /state, float64
    rec["/particles"]["x"]                     # (frames, particles)
    for frame in rec.relaxed_states():         # /state rows joined with the raw frames of their step
        print(frame.time, polypack.love_stress(frame.particles, frame.contacts, frame.membrane))
    result = polypack.analyze("run.mcap")      # exactly `polypack analyze`'s analysis.json

The reading and every computed number come from the Rust library (the extension module
``polypack._polypack``); this module only arranges them. Units are polypack's dimensionless ones
(lengths in lattice cells, time in t0, stresses over k_n) unless a name ends in ``_mpa``; the
fields are those of ``proto/polypack/v1/recording.proto``.

Arrays: a scalar field is 1-D (one entry per message). A repeated field is 2-D (messages, width)
when every message has the same length (``/particles``), otherwise the flat concatenation of all
messages; ``Topic.offsets[field]`` (CSR, messages + 1 entries) says where each message's values
are, for every repeated field. A nested message's fields are ``name.field`` with a boolean
``has_name`` (e.g. ``/probe``'s ``state.sigma1``, ``has_state``). String fields are lists.
"""

from __future__ import annotations

import json
import tomllib
import warnings
from dataclasses import dataclass
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from . import _polypack
from ._polypack import NORMAL_BINS, SCHEMA_VERSION, RecordingError

__all__ = [
    "Frame",
    "NORMAL_BINS",
    "Recording",
    "RecordingError",
    "SCHEMA_VERSION",
    "TOPICS",
    "Topic",
    "analyze",
    "damage",
    "displacement_gradient",
    "enum_names",
    "envelope",
    "fabric",
    "failure_surface",
    "love_stress",
    "open",
    "strain_increment",
    "tiling_coordination",
]

#: Every polypack topic, in the order ``polypack info`` lists them.
TOPICS = (
    "/sample",
    "/particles",
    "/contacts",
    "/membrane",
    "/state",
    "/events",
    "/checkpoint",
    "/probe",
    "/failure",
    "/gaps",
)

#: log_time units per t0 (log_time = round(t · 1e9)).
LOG_TIME_PER_T0 = 1e9

_ENUMS: dict[str, dict[int, str]] = _polypack.enum_names()


def enum_names(enum: str) -> dict[int, str]:
    """Value → name of one of the schema's enums: EventKind, SegmentKind, Localization,
    ProbePhase."""
    return dict(_ENUMS[enum])


class Topic:
    """The messages of one topic as columns (structure of arrays), one row per message.

    ``topic[field]`` is a column; ``topic.row(k)`` is message k as a dict; ``len(topic)`` the
    number of messages; ``topic.time`` each message's log time in t0.
    """

    def __init__(self, name: str, log_time: np.ndarray, columns: dict[str, Any],
                 offsets: dict[str, np.ndarray]):
        self.name = name
        #: Message log times, nanoseconds of t0 (uint64).
        self.log_time = log_time
        #: Field name → array (or list, for strings).
        self.columns = columns
        #: Repeated field name → CSR offsets (uint64, rows + 1 entries).
        self.offsets = offsets

    @property
    def time(self) -> np.ndarray:
        """Log time of each message in t0 (log_time / 1e9, exactly as the Rust reader)."""
        return self.log_time / LOG_TIME_PER_T0

    @property
    def fields(self) -> list[str]:
        return list(self.columns)

    def __len__(self) -> int:
        return len(self.log_time)

    def __getitem__(self, field: str) -> Any:
        return self.columns[field]

    def __contains__(self, field: str) -> bool:
        return field in self.columns

    def __repr__(self) -> str:
        return f"Topic({self.name!r}, {len(self)} messages, {len(self.columns)} fields)"

    def values(self, field: str, k: int) -> Any:
        """Message k's value of `field` (a view for a repeated field)."""
        column = self.columns[field]
        if field in self.offsets and not (isinstance(column, np.ndarray) and column.ndim == 2):
            offsets = self.offsets[field]
            return column[int(offsets[k]):int(offsets[k + 1])]
        return column[k]

    def row(self, k: int) -> dict[str, Any]:
        """Message k as a dict field → value (views into the columns, nothing copied), with its
        ``log_time``. Any function of this module that takes a row takes this dict."""
        if not -len(self) <= k < len(self):
            raise IndexError(f"{self.name} has {len(self)} messages, not message {k}")
        k %= len(self)
        out = {field: self.values(field, k) for field in self.columns}
        out["log_time"] = int(self.log_time[k])
        return out

    def __iter__(self) -> Iterator[dict[str, Any]]:
        """The rows, in file (= time) order."""
        return (self.row(k) for k in range(len(self)))

    def take(self, rows: Sequence[int] | np.ndarray) -> Topic:
        """A topic of the given rows (indices or a boolean mask), copied."""
        rows = np.arange(len(self))[np.asarray(rows)] if len(self) else np.zeros(0, dtype=int)
        columns, offsets = {}, {}
        for field, column in self.columns.items():
            if isinstance(column, list):
                columns[field] = [column[k] for k in rows]
            elif field in self.offsets and column.ndim == 1:
                o = self.offsets[field]
                parts = [column[int(o[k]):int(o[k + 1])] for k in rows]
                columns[field] = np.concatenate(parts) if parts else column[:0].copy()
                lengths = np.array([len(p) for p in parts], dtype=np.uint64)
                offsets[field] = np.concatenate([[0], np.cumsum(lengths)]).astype(np.uint64)
            else:
                columns[field] = column[rows]
                if field in self.offsets:
                    width = column.shape[1]
                    offsets[field] = (np.arange(len(rows) + 1) * width).astype(np.uint64)
        return Topic(self.name, self.log_time[rows], columns, offsets)

    def between(self, start: float | None = None, end: float | None = None) -> Topic:
        """The messages logged at start ≤ t ≤ end (t0; either may be None)."""
        t = self.time
        mask = np.ones(len(self), dtype=bool)
        if start is not None:
            mask &= t >= start
        if end is not None:
            mask &= t <= end
        return self.take(mask)

    def index_of_step(self, step: int) -> int | None:
        """The row of the last message of engine step `step`, or None (topics with a step
        field)."""
        steps = self.columns.get("step")
        if steps is None:
            raise KeyError(f"{self.name} has no step field")
        hits = np.flatnonzero(np.asarray(steps) == step)
        return int(hits[-1]) if len(hits) else None

    def at_step(self, step: int) -> dict[str, Any] | None:
        """The row of step `step`, or None."""
        k = self.index_of_step(step)
        return None if k is None else self.row(k)


@dataclass
class Frame:
    """One recorded /state with the raw frames of the same engine step (None where that topic
    was not recorded at this step)."""

    step: int
    time: float
    state: dict[str, Any]
    particles: dict[str, Any] | None
    contacts: dict[str, Any] | None
    membrane: dict[str, Any] | None


class Recording:
    """A recording read into arrays (see :func:`open`)."""

    def __init__(self, data: dict[str, Any]):
        self.path: str = data["path"]
        #: The writer finished the file (it has a footer).
        self.complete: bool = data["complete"]
        #: The truncation warning of an unfinished file (as ``polypack info`` prints it), or None.
        self.truncation: str | None = data["truncation"]
        #: Metadata records: name → {key: value}.
        self.metadata: dict[str, dict[str, str]] = data["metadata"]
        #: Attachments: dicts with name, media_type, log_time and data (bytes).
        self.attachments: list[dict[str, Any]] = data["attachments"]
        #: Topic name → Topic, for every topic read.
        self.topics: dict[str, Topic] = {
            name: Topic(name, t["log_time"], t["columns"], t["offsets"])
            for name, t in data["topics"].items()
        }

    def __repr__(self) -> str:
        counts = ", ".join(f"{n} {len(t)}" for n, t in self.topics.items())
        return f"Recording({self.path!r}: {counts})"

    def __getitem__(self, topic: str) -> Topic:
        return self.topic(topic)

    def topic(self, name: str) -> Topic:
        """The topic `name` (e.g. "/contacts"); KeyError when it was not read."""
        try:
            return self.topics[name]
        except KeyError:
            raise KeyError(f"{name} was not read from {self.path}; read: "
                           f"{', '.join(self.topics)}") from None

    @property
    def run_metadata(self) -> dict[str, str]:
        """The ``polypack`` metadata record: program and schema version, seed, resolved
        configuration, time scale."""
        return self.metadata.get("polypack", {})

    @property
    def scene(self) -> str | None:
        """The scene file as the user wrote it (the .toml attachment), or None."""
        for a in self.attachments:
            if a["name"].endswith(".toml"):
                return a["data"].decode("utf-8")
        return None

    @property
    def scene_config(self) -> dict[str, Any] | None:
        """The resolved scene configuration the run used, parsed (TOML)."""
        text = self.run_metadata.get("resolved_config")
        return None if text is None else tomllib.loads(text)

    @property
    def sample(self) -> dict[str, Any] | None:
        """The /sample message (the polygons in their body frames) as a row, or None."""
        t = self.topics.get("/sample")
        return t.row(0) if t is not None and len(t) else None

    @property
    def events(self) -> list[dict[str, Any]]:
        """The /events messages as rows, with ``kind_name`` (e.g. "EVENT_KIND_RELAXED")."""
        t = self.topics.get("/events")
        if t is None:
            return []
        names = _ENUMS["EventKind"]
        return [dict(r, kind_name=names.get(int(r["kind"]), str(r["kind"]))) for r in t]

    def _row_at_step(self, topic: str, index: dict[int, int], step: int) -> dict[str, Any] | None:
        k = index.get(step)
        return None if k is None else self.topics[topic].row(k)

    def frames(self, relaxed_only: bool = False, start: float | None = None,
               end: float | None = None) -> Iterator[Frame]:
        """Every /state (or only the relaxed ones) with the /particles, /contacts and /membrane
        of its step, in time order; start and end select by time (t0)."""
        state = self.topic("/state")
        indexes = {}
        for name in ("/particles", "/contacts", "/membrane"):
            t = self.topics.get(name)
            indexes[name] = {} if t is None else {
                int(s): k for k, s in enumerate(np.asarray(t["step"]))}
        relaxed = np.asarray(state["relaxed"])
        times = state.time
        for k in range(len(state)):
            if relaxed_only and not relaxed[k]:
                continue
            if (start is not None and times[k] < start) or (end is not None and times[k] > end):
                continue
            step = int(state["step"][k])
            yield Frame(step=step, time=float(state["time"][k]), state=state.row(k),
                        particles=self._row_at_step("/particles", indexes["/particles"], step),
                        contacts=self._row_at_step("/contacts", indexes["/contacts"], step),
                        membrane=self._row_at_step("/membrane", indexes["/membrane"], step))

    def relaxed_states(self) -> Iterator[Frame]:
        """The relaxed states (ends of stages), with their raw frames."""
        return self.frames(relaxed_only=True)

    def frame_at_step(self, step: int) -> Frame | None:
        """The frame of engine step `step`, or None when no /state was recorded there."""
        state = self.topic("/state")
        k = state.index_of_step(step)
        if k is None:
            return None
        t = float(state.time[k])
        return next((f for f in self.frames(start=t, end=t) if f.step == step), None)

    def probe_states(self) -> Iterator[dict[str, Any]]:
        """The /probe messages (BASE, then LOADED and UNLOADED per direction) as rows, with
        ``phase_name``; their ``state.*``, ``particles.*``, ``contacts.*`` and ``membrane.*``
        fields are the relaxed state's."""
        t = self.topics.get("/probe")
        if t is None:
            return iter(())
        names = _ENUMS["ProbePhase"]
        return (dict(r, phase_name=names.get(int(r["phase"]), str(r["phase"]))) for r in t)


def open(path: str, topics: Iterable[str] | None = None, start: float | None = None,
         end: float | None = None) -> Recording:
    """Reads a recording with polypack's reader into arrays.

    `topics` limits the topics read (default: every topic in the file); `start` and `end`
    (t0) keep the messages logged in [start, end] (chunks before `start` are skipped unread).
    An unfinished (truncated) file warns (``warnings.warn``, RuntimeWarning) and gives every
    complete chunk; a damaged one raises :class:`RecordingError` whose message names the file
    and the byte offset (``.offset``).
    """
    data = _polypack.read(str(path), None if topics is None else list(topics), start, end)
    if data["truncation"] is not None:
        warnings.warn(data["truncation"], RuntimeWarning, stacklevel=2)
    return Recording(data)


def analyze(path: str) -> dict[str, Any]:
    """`polypack analyze`'s analysis.json of one recording, as a dict: every state's N, N(φ)
    and its fits, d, fabric tensor and Love stress, the strain increments between relaxed
    states, the envelope fits (``probe``: E, ν, α, φ, ψ, h), the failure fit (``failure``).
    Computed by the same Rust code and serialised by the same serializer, so the numbers are
    the file's, bit for bit. Warns like :func:`open` for a truncated file."""
    result = json.loads(_polypack.analyze_json(str(path)))
    if result.get("truncated"):
        warnings.warn(_polypack.truncation(str(path)) or result["truncated"], RuntimeWarning,
                      stacklevel=2)
    return result


def fabric(contacts: Mapping[str, Any], particles: int, bins: int = NORMAL_BINS) -> dict[str, Any]:
    """N(φ) of one /contacts row among `particles` particles (Rust ``analysis::fabric``):
    coordination N, bins (φ, N(φ)), the Eq. (14) amplitude, the a + b cos 2(φ − φ0) fit and
    the fabric tensor."""
    return json.loads(_polypack.fabric_json(dict(contacts), particles, bins))


def tiling_coordination(sample: Mapping[str, Any]) -> float:
    """N0 of the tiling from the /sample row."""
    return _polypack.tiling_coordination(dict(sample))


def damage(n0: float, n: float) -> float:
    """d = (N0 − N)/N0, Eq. (16)."""
    return _polypack.damage(n0, n)


def love_stress(particles: Mapping[str, Any], contacts: Mapping[str, Any],
                membrane: Mapping[str, Any]) -> np.ndarray:
    """The Love–Weber stress (2×2, compression positive, over k_n) of one state from its
    /particles, /contacts and /membrane rows."""
    return np.array(_polypack.love_stress(dict(particles), dict(contacts), dict(membrane)))


def displacement_gradient(membrane: Mapping[str, Any], from_particles: Mapping[str, Any],
                          to_particles: Mapping[str, Any]) -> np.ndarray:
    """The average displacement gradient (2×2, extension positive) between two /particles rows
    on the material points of `membrane`."""
    return np.array(_polypack.displacement_gradient(dict(membrane), dict(from_particles),
                                                    dict(to_particles)))


def strain_increment(membrane: Mapping[str, Any], from_particles: Mapping[str, Any],
                     to_particles: Mapping[str, Any]) -> tuple[float, float]:
    """(dε1, dε3) of Eq. (6) between two states, compression positive, on the earlier state's
    membrane."""
    return _polypack.strain_increment(dict(membrane), dict(from_particles), dict(to_particles))


def envelope(probe_rows: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """The response-envelope analysis of a probe's /probe rows (``Recording.probe_states()``):
    the elastic fit (E, ν), the plastic fit (α, φ, ψ, h), the noise floor, as in
    analysis.json's ``probe``."""
    return json.loads(_polypack.envelope_json([dict(r) for r in probe_rows]))


def failure_surface(trial_rows: Iterable[Mapping[str, Any]], k_n_mpa: float) -> dict[str, Any]:
    """The failure surface (critical points, Eq. (13) fit) of /failure rows, as in
    analysis.json's ``failure``."""
    return json.loads(_polypack.failure_json([dict(r) for r in trial_rows], k_n_mpa))
