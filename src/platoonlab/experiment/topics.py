"""Which topic and field of a recording holds which signal of which vehicle.

The ``[experiment]`` section may name every topic; what it leaves out comes from a
*preset*: ``platoonlab`` for bags recorded by ``platoonlab launch`` (``platoonlab_msgs``)
and ``ros`` for a typical ROS robot (namespaces ``/robot1``, ``/robot2``, ... with
``odom`` nav_msgs/Odometry, ``imu`` sensor_msgs/Imu, ``cmd_vel`` geometry_msgs/Twist and
``scan`` sensor_msgs/LaserScan or ``range`` sensor_msgs/Range). ``auto`` picks the preset
from the message types in the bag. A topic the config names explicitly must exist; a
preset's topic that is absent just means that signal was not recorded.

Pure: works on the bag's topic list (``{topic: msgtype}``), never opens a file.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from platoonlab.config import ExperimentSection, SignalSection, V2VSection
from platoonlab.errors import ConfigError, InputError
from platoonlab.experiment.tracks import CommandKind

SIGNAL_KEYS = {"p": "position", "v": "speed", "a": "acceleration", "u": "command", "gap": "range"}
"""Recording signal name -> ``[experiment]`` key."""


@dataclass(frozen=True)
class SignalSpec:
    """Read ``field`` of ``topic`` (time from ``stamp``) as one vehicle's signal."""

    topic: str
    field: str
    stamp: str | None = None
    explicit: bool = False  # named in the config: must exist


@dataclass(frozen=True)
class LinkSpec:
    """V2V messages received by ``receiver`` on ``topic``; sender fixed or read from a field.

    ``owner_only``: the topic does not name the receiver (``platoonlab launch`` records what
    vehicle ``i`` received in its own bag, under the sender's topic), so only messages
    from the bags of vehicle ``receiver`` count.
    """

    topic: str
    receiver: int
    sender: int | None
    sender_field: str | None
    seq: str
    stamp: str
    explicit: bool = False
    owner_only: bool = False


@dataclass(frozen=True)
class Preset:
    """Default topics of one kind of recording; ``{ns}``/``{i}`` as in :class:`SignalSection`.

    ``namespace`` is formatted with ``i`` (index), ``k`` (= i + 1) and the keys that
    ``context`` finds in the topic names; ``platform_time`` converts the V2V stamps (wall
    clock, ``stamp_ns`` and log time) to the platform time of the samples by the line
    through the (stamp_ns, t) pairs of the vehicles' own messages.
    """

    namespace: str
    signals: Mapping[str, tuple[SignalSpec, ...]]  # candidates, first present wins
    command_kind: CommandKind
    v2v: tuple[V2VSection, ...] = ()
    pattern: str = ""  # a topic matching this regex identifies the preset (auto)
    platform_time: bool = False

    def context(self, topics: Mapping[str, str]) -> dict[str, str]:
        """Template keys found in the topic names (the regex's named groups)."""
        if not self.pattern:
            return {}
        for topic in sorted(topics):
            m = re.match(self.pattern, topic)
            if m:
                return {k: v for k, v in m.groupdict().items() if v is not None}
        return {}


def _sig(topic: str, fld: str, stamp: str | None = None) -> SignalSpec:
    return SignalSpec(topic, fld, stamp)


PRESETS: dict[str, Preset] = {
    "ros": Preset(
        namespace="/robot{k}",
        signals={
            "p": (_sig("{ns}/odom", "pose.pose.position.x"),),
            "v": (_sig("{ns}/odom", "twist.twist.linear.x"),),
            "a": (_sig("{ns}/imu", "linear_acceleration.x"),),
            "u": (_sig("{ns}/cmd_vel", "linear.x"),),
            "gap": (_sig("{ns}/scan", "forward"), _sig("{ns}/range", "range")),
        },
        command_kind="speed",
        # No standard V2V message exists: a stamped message per sender (ROS 1 headers carry
        # seq), or one topic of platoonlab_msgs/VehicleState (vehicle, seq, stamp_ns).
        v2v=(
            V2VSection(topic="{ns}/v2v/{sender}"),
            V2VSection(topic="{ns}/v2v", sender="vehicle", seq="seq", stamp="stamp_ns"),
        ),
    ),
    "platoonlab": Preset(
        namespace="/platoon/{platoon}/vehicle/{i}",
        signals={
            "p": (_sig("{ns}/truth", "p", "t"), _sig("{ns}/cmd", "p_est", "t")),
            "v": (_sig("{ns}/truth", "v", "t"), _sig("{ns}/cmd", "v_est", "t")),
            "a": (_sig("{ns}/truth", "a", "t"), _sig("{ns}/cmd", "a_est", "t")),
            "u": (_sig("{ns}/cmd", "u", "t"),),
            "gap": (_sig("{ns}/cmd", "gap", "t"),),
        },
        command_kind="acceleration",
        v2v=(
            V2VSection(
                topic="/platoon/{platoon}/vehicle/{sender}/state", seq="seq", stamp="stamp_ns"
            ),
        ),
        pattern=r"^/platoon/(?P<platoon>[^/]+)/vehicle/\d+/",
        platform_time=True,
    ),
}


@dataclass(frozen=True)
class TopicMap:
    """Where every signal of every vehicle is: ``signals[i][name]``, and the V2V topics."""

    n: int
    signals: tuple[Mapping[str, SignalSpec], ...]
    links: tuple[LinkSpec, ...] = field(default=())
    command_kind: CommandKind = "acceleration"
    preset: str = ""
    platform_time: bool = False


def detect_preset(section: ExperimentSection, topics: Mapping[str, str]) -> str:
    """The preset named in the config, or ``platoonlab`` when its topics are in the bag."""
    if section.preset != "auto":
        return section.preset
    return "platoonlab" if PRESETS["platoonlab"].context(topics) else "ros"


def _namespaces(
    section: ExperimentSection, preset: Preset, n: int, topics: Mapping[str, str]
) -> tuple[str, ...]:
    if section.namespaces is not None:
        if len(section.namespaces) != n:
            raise ConfigError(
                f"experiment.namespaces: needs {n} entries (one per vehicle),"
                f" got {len(section.namespaces)}"
            )
        return tuple(ns.rstrip("/") for ns in section.namespaces)
    ctx = preset.context(topics)
    return tuple(_fmt(preset.namespace, i, "", k=i + 1, **ctx) for i in range(n))


def count_vehicles(section: ExperimentSection, topics: Mapping[str, str]) -> int:
    """How many vehicles the recording holds (namespaces given, or probed: vehicle ``i``
    exists while its speed or position topic, the config's or the preset's, does)."""
    if section.namespaces is not None:
        return len(section.namespaces)
    name = detect_preset(section, topics)
    preset = PRESETS[name]
    ctx = preset.context(topics)
    probes = [_override(section, key) for key in ("speed", "position")]
    specs = [p for p in probes if p is not None]
    specs += [c for key in ("v", "p") for c in preset.signals[key]]

    def present(i: int) -> list[str]:
        ns = _fmt(preset.namespace, i, "", **ctx)
        return [_fmt(s.topic, i, ns, **ctx) for s in specs]

    n = 0
    while any(t in topics for t in present(n)):
        n += 1
    if n == 0:
        raise InputError(
            f"no vehicle found: none of {', '.join(dict.fromkeys(present(0)))} (preset"
            f" {name!r}); set [experiment] namespaces or topics (the recording has"
            f" {_listing(topics)})"
        )
    return n


def _override(section: ExperimentSection, key: str) -> SignalSpec | None:
    sec: SignalSection | None = getattr(section, key)
    if sec is None:
        return None
    return SignalSpec(sec.topic, sec.field, sec.stamp, explicit=True)


def _fmt(template: str, i: int, ns: str, **extra: object) -> str:
    try:
        return template.format(i=i, ns=ns, **{"k": i + 1, **extra})
    except (KeyError, IndexError, ValueError) as exc:
        raise ConfigError(f"experiment: bad topic template {template!r} ({exc})") from None


def resolve(section: ExperimentSection, n: int, topics: Mapping[str, str]) -> TopicMap:
    """The :class:`TopicMap` for ``n`` vehicles in a recording with ``topics``.

    Raises :class:`InputError` when a topic the config names is not in the recording.
    """
    pname = detect_preset(section, topics)
    preset = PRESETS[pname]
    names = _namespaces(section, preset, n, topics)
    ctx = preset.context(topics)
    per_vehicle: list[dict[str, SignalSpec]] = []
    for i, ns in enumerate(names):
        chosen: dict[str, SignalSpec] = {}
        for sig, key in SIGNAL_KEYS.items():
            over = _override(section, key)
            candidates = (over,) if over is not None else preset.signals.get(sig, ())
            for cand in candidates:
                topic = _fmt(cand.topic, i, ns, **ctx)
                if topic in topics:
                    chosen[sig] = SignalSpec(topic, cand.field, cand.stamp, cand.explicit)
                    break
                if cand.explicit:
                    raise InputError(
                        f"experiment.{key}.topic: no topic {topic!r} in the recording"
                        f" (it has {_listing(topics)})"
                    )
        per_vehicle.append(chosen)
    links = _links(section, preset, names, topics)
    kind = section.command_kind or preset.command_kind
    return TopicMap(n, tuple(per_vehicle), links, kind, pname, preset.platform_time)


def _links(
    section: ExperimentSection, preset: Preset, names: tuple[str, ...], topics: Mapping[str, str]
) -> tuple[LinkSpec, ...]:
    templates = (section.v2v,) if section.v2v is not None else preset.v2v
    explicit = section.v2v is not None
    ctx = preset.context(topics)
    out: list[LinkSpec] = []
    for tmpl in templates:
        per_sender = "{sender" in tmpl.topic
        owner_only = "{ns}" not in tmpl.topic and "{i}" not in tmpl.topic
        for i, ns in enumerate(names):
            for j in range(len(names)) if per_sender else [None]:
                if j == i:
                    continue
                extra = {} if j is None else {"sender": j, "sender_ns": names[j]}
                topic = _fmt(tmpl.topic, i, ns, **ctx, **extra)
                if topic in topics:
                    field_ = tmpl.sender if j is None else None
                    out.append(
                        LinkSpec(topic, i, j, field_, tmpl.seq, tmpl.stamp, explicit, owner_only)
                    )
        if out:
            break  # the first template that matches
    if explicit and not out:
        raise InputError(
            f"experiment.v2v.topic: no topic matching {templates[0].topic!r} in the recording"
            f" (it has {_listing(topics)})"
        )
    return tuple(out)


def _listing(topics: Mapping[str, str], limit: int = 8) -> str:
    names = sorted(topics)
    more = f", ... ({len(names)} topics)" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more if names else "no topics"
