"""Pack the telemetry a flight needs into the fewest, smallest log blocks the firmware allows.

A flight states what it needs as :class:`Need` records (firmware name, period, coarsest
acceptable resolution in the variable's own unit, expected magnitude). :func:`plan_logs` picks
for each the cheapest representation whose resolution suffices over that magnitude:

(a) a compressed equivalent the firmware logs (``stateEstimateZ.*``: int16 mm, mm/s, mrad/s);
(b) the variable fetched as FP16 (11-bit significand), for float variables;
(c) the variable as the firmware stores it;

then first-fit-decreasing bin-packs each period into blocks of at most 26 bytes of data, moves
whole slower blocks into free room of faster ones (a packet saved costs nothing), names the
blocks deterministically, and checks the firmware's limits (16 blocks, 128 variables) and the
downlink budget. The :class:`LogPlan` decodes what cflib delivers (``{toc_name: raw}``) back to
the need's name and unit, so a consumer reads ``stateEstimate.x`` in metres whatever was packed.

Planning is a pure function of a TOC lookup (name → cflib C type, or None), so it is tested
without a link; :func:`plan_for` takes a connected cflib ``Crazyflie``.

Firmware FP16 (``log.c`` ``single2half``) rounds to nearest, sends ±inf beyond 65504 and flushes
magnitudes below 2⁻¹⁴ with an error of at most 2⁻¹⁵; the resolution test accounts for both.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from cflib.crazyflie.log import LogConfig

from groundstation.link.telemetry import LOG_TYPE_SIZES, TelemetryBlock

MAX_BLOCK_BYTES = 26
MAX_BLOCKS = 16
MAX_VARIABLES = 128
DEFAULT_BUDGET_PACKETS_PER_S = 400.0
FP16_MAX = 65504.0
FP16_MIN_NORMAL = 2.0**-14
INT_RANGES = {
    "uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535),
    "int16_t": (-32768, 32767), "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1),
}

TocLookup = Callable[[str], "str | None"]
"""``"group.name"`` → the variable's cflib C type (``"float"``, ``"int16_t"``, …), or None."""


class LogPlanError(Exception):
    """The needs cannot be logged; the message is one line naming the variable or the limit."""


@dataclass(frozen=True)
class Need:
    """One variable the flight needs: how often, and how finely.

    ``resolution``: the coarsest acceptable quantisation step, in the variable's own unit
    (None: exactly as stored). ``max_abs``: the largest magnitude expected (None: unknown, so
    only the stored representation is safe). ``optional``: leave it out if the TOC lacks it.
    """

    name: str
    period_ms: int
    resolution: float | None = None
    max_abs: float | None = None
    optional: bool = False


@dataclass(frozen=True)
class Compressed:
    """A compressed firmware variable equal to ``scale`` × raw of a need's variable."""

    toc_name: str
    ctype: str
    scale: float


DEG_PER_MRAD = 0.001 * 180.0 / math.pi

COMPRESSED: dict[str, Compressed] = {
    **{f"stateEstimate.{a}": Compressed(f"stateEstimateZ.{a}", "int16_t", 0.001)
       for a in ("x", "y", "z", "vx", "vy", "vz")},
    # stateEstimateZ.a* is the estimator's acceleration in mm/s² (firmware: × 9.81 × 1000)
    **{f"stateEstimate.{a}": Compressed(f"stateEstimateZ.{a}", "int16_t", 1.0 / 9810.0)
       for a in ("ax", "ay", "az")},
    # gyro in deg/s; stateEstimateZ.rate* in mrad/s, ratePitch with the legacy sign flipped
    "gyro.x": Compressed("stateEstimateZ.rateRoll", "int16_t", DEG_PER_MRAD),
    "gyro.y": Compressed("stateEstimateZ.ratePitch", "int16_t", -DEG_PER_MRAD),
    "gyro.z": Compressed("stateEstimateZ.rateYaw", "int16_t", DEG_PER_MRAD),
}
"""Known compressed equivalents (firmware ``stabilizer.c`` ``stateCompressed``)."""


@dataclass(frozen=True)
class Packed:
    """How one need travels: ``need_name = scale × raw(toc_name fetched as fetch_as)``."""

    need: str
    toc_name: str
    fetch_as: str
    scale: float = 1.0
    kind: str = "native"
    """``compressed``, ``fp16`` or ``native``."""
    step: float = 0.0
    """Worst quantisation step over the need's range (0: exact)."""

    @property
    def size(self) -> int:
        return LOG_TYPE_SIZES[self.fetch_as]

    def decode(self, raw: Any) -> Any:
        if self.scale == 1.0:
            return raw
        return raw * self.scale


@dataclass(frozen=True)
class Block:
    name: str
    period_ms: int
    items: tuple[Packed, ...]

    @property
    def variables(self) -> list[tuple[str, str]]:
        """``[(toc_name, fetch_as)]`` in packet order."""
        return [(p.toc_name, p.fetch_as) for p in self.items]

    @property
    def size_bytes(self) -> int:
        return sum(p.size for p in self.items)

    @property
    def packets_per_s(self) -> float:
        return 1000.0 / self.period_ms

    def record_variables(self) -> list[tuple[str, str]]:
        """``[(need_name, type)]`` of the decoded sample (what ``Recorder.add_log_block`` takes
        when the decoded values are recorded): scaled and FP16 values are floats."""
        return [(p.need, p.fetch_as if p.scale == 1.0 and p.kind != "fp16" else "float")
                for p in self.items]

    @cached_property
    def _decoding(self) -> tuple[tuple[str, str, float | None], ...]:
        """``(toc_name, need_name, scale)`` per item, in packet order, the scale None where
        it is 1 (the raw value as it is) (:meth:`decode` runs on cflib's receive thread for
        every packet)."""
        return tuple((p.toc_name, p.need, None if p.scale == 1.0 else p.scale)
                     for p in self.items)

    def decode(self, data: Mapping[str, Any]) -> dict[str, Any]:
        """This block's cflib sample ``{toc_name: raw}`` → ``{need_name: value}``
        (:meth:`Packed.decode` of each item; of those the sample has)."""
        out: dict[str, Any] = {}
        try:
            for toc_name, need, scale in self._decoding:
                out[need] = data[toc_name] if scale is None else data[toc_name] * scale
        except KeyError:  # a sample without some of the block's variables
            return {need: data[toc_name] if scale is None else data[toc_name] * scale
                    for toc_name, need, scale in self._decoding if toc_name in data}
        return out


@dataclass(frozen=True)
class LogPlan:
    blocks: tuple[Block, ...]
    skipped: tuple[str, ...] = ()
    """Optional needs the TOC lacked."""
    budget_packets_per_s: float = DEFAULT_BUDGET_PACKETS_PER_S
    _by_toc: dict[str, tuple[Packed, ...]] = field(default_factory=dict, repr=False,
                                                   compare=False)

    def __post_init__(self) -> None:
        by_toc: dict[str, list[Packed]] = {}
        for b in self.blocks:
            for p in b.items:
                by_toc.setdefault(p.toc_name, []).append(p)
        self._by_toc.update({k: tuple(v) for k, v in by_toc.items()})

    # -- figures -------------------------------------------------------------------------
    @property
    def packets_per_s(self) -> float:
        return sum(b.packets_per_s for b in self.blocks)

    @property
    def bytes_per_block(self) -> dict[str, int]:
        return {b.name: b.size_bytes for b in self.blocks}

    @property
    def bytes_per_s(self) -> float:
        """Log payload bytes per second, headers (block id, timestamp) excluded."""
        return sum(b.size_bytes * b.packets_per_s for b in self.blocks)

    @property
    def packed(self) -> dict[str, Packed]:
        """Need name → how it is packed."""
        return {p.need: p for b in self.blocks for p in b.items}

    @property
    def need_names(self) -> list[str]:
        return [p.need for b in self.blocks for p in b.items]

    def block(self, name: str) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    def summary(self) -> str:
        lines = [f"{len(self.blocks)} blocks, {self.packets_per_s:g} packets/s "
                 f"(budget {self.budget_packets_per_s:g}), {self.bytes_per_s:g} B/s of data"]
        for b in self.blocks:
            items = ", ".join(
                p.toc_name + ("" if p.kind == "native" and p.toc_name == p.need else
                              f" as {p.fetch_as}" if p.kind != "compressed" else "")
                + ("" if p.toc_name == p.need else f" (→ {p.need})")
                for p in b.items)
            lines.append(f"  {b.name}: {b.period_ms} ms, {b.size_bytes} B: {items}")
        if self.skipped:
            lines.append(f"  not in the TOC (optional): {', '.join(self.skipped)}")
        return "\n".join(lines)

    # -- decoding ------------------------------------------------------------------------
    def decode(self, data: Mapping[str, Any]) -> dict[str, Any]:
        """cflib's ``{toc_name: raw}`` (one block's or several) → ``{need_name: value}``."""
        out: dict[str, Any] = {}
        for toc_name, raw in data.items():
            for p in self._by_toc.get(toc_name, ()):
                out[p.need] = p.decode(raw)
        return out

    # -- cflib and the recorder ----------------------------------------------------------
    def to_log_configs(self) -> list[LogConfig]:
        """One cflib ``LogConfig`` per block, each variable with its fetch type."""
        configs = []
        for b in self.blocks:
            lc = LogConfig(b.name, b.period_ms)
            for p in b.items:
                lc.add_variable(p.toc_name, p.fetch_as)
            configs.append(lc)
        return configs

    def log_configs(self) -> list[tuple[LogConfig, Callable[[Mapping[str, Any]], dict[str, Any]]]]:
        """:meth:`to_log_configs` paired with each block's decoder (``Block.decode``)."""
        return list(zip(self.to_log_configs(), (b.decode for b in self.blocks), strict=True))

    def telemetry_blocks(self, decoded: bool = False) -> tuple[TelemetryBlock, ...]:
        """The blocks as :class:`TelemetryBlock` (what ``Recorder.add_log_block`` takes).

        ``decoded=False``: the raw ``(toc_name, fetch_as)`` cflib delivers; ``decoded=True``:
        ``(need_name, type)`` of :meth:`decode`'s output (scaled and FP16 values are floats).
        """
        return tuple(
            TelemetryBlock(b.name, b.period_ms,
                           tuple(b.record_variables() if decoded else b.variables))
            for b in self.blocks)


# -- representations -------------------------------------------------------------------------
def fp16_step(max_abs: float) -> float:
    """IEEE half's quantisation step (one ulp) at magnitudes up to ``max_abs``.

    The firmware adds an error of up to 2⁻¹⁵ below 2⁻¹⁴ (it flushes instead of producing
    subnormals), which :func:`choose` accounts for by asking a resolution of at least 2⁻¹⁴.
    """
    m = max(abs(max_abs), FP16_MIN_NORMAL)
    _, e = math.frexp(m)  # m = f·2^e, f in [0.5, 1)
    return 2.0 ** (e - 11)


def _candidates(need: Need, toc: TocLookup) -> tuple[list[Packed], list[str]]:
    """Representations that meet the need, and why the others do not."""
    ok: list[Packed] = []
    why: list[str] = []
    res, max_abs = need.resolution, need.max_abs
    comp = COMPRESSED.get(need.name)
    if comp is not None:
        if toc(comp.toc_name) is None:
            why.append(f"{comp.toc_name} not in the TOC")
        elif res is None or max_abs is None:
            why.append(f"{comp.toc_name} needs a resolution and max_abs")
        elif abs(comp.scale) > res:
            why.append(f"{comp.toc_name} steps {abs(comp.scale):.3g} > {res:g}")
        elif max_abs > INT_RANGES[comp.ctype][1] * abs(comp.scale):
            why.append(f"{comp.toc_name} spans ±{INT_RANGES[comp.ctype][1] * abs(comp.scale):.4g}"
                       f" < {max_abs:g}")
        else:
            ok.append(Packed(need.name, comp.toc_name, comp.ctype, comp.scale, "compressed",
                             abs(comp.scale)))
    ctype = toc(need.name)
    if ctype is None:
        why.append(f"{need.name} not in the TOC")
        return ok, why
    if ctype == "float" and res is not None and max_abs is not None:
        step = max(fp16_step(max_abs), FP16_MIN_NORMAL)  # the firmware's flush near zero
        if max_abs >= FP16_MAX:
            why.append(f"FP16 overflows at {max_abs:g}")
        elif step > res:
            why.append(f"FP16 steps {step:.3g} at {max_abs:g} > {res:g}")
        else:
            ok.append(Packed(need.name, need.name, "FP16", 1.0, "fp16", step))
    ok.append(Packed(need.name, need.name, ctype, 1.0, "native", 0.0))
    return ok, why


def choose(need: Need, toc: TocLookup) -> Packed | None:
    """The cheapest representation that meets ``need`` (ties: compressed, FP16, native);
    None for an optional need the TOC lacks; LogPlanError for a required one."""
    ok, why = _candidates(need, toc)
    if not ok:
        if need.optional:
            return None
        others = [w for w in why if w != f"{need.name} not in the TOC"]
        raise LogPlanError(f"log plan: {need.name} is not in the Crazyflie's log TOC"
                           + (f" and no substitute fits ({'; '.join(others)})" if others else ""))
    return min(enumerate(ok), key=lambda ip: (ip[1].size, ip[0]))[1]


def _merge(needs: Iterable[Need]) -> list[Need]:
    """One need per name: the fastest period, the finest resolution, the largest range."""
    merged: dict[str, Need] = {}
    for n in needs:
        if not isinstance(n.period_ms, int) or not 10 <= n.period_ms <= 2550 \
                or n.period_ms % 10:
            raise LogPlanError(f"log plan: {n.name} period {n.period_ms!r} ms must be a multiple "
                               f"of 10 within 10..2550 (the firmware counts in 10 ms)")
        if n.resolution is not None and not (math.isfinite(n.resolution) and n.resolution > 0):
            raise LogPlanError(f"log plan: {n.name} resolution must be > 0, got {n.resolution!r}")
        old = merged.get(n.name)
        if old is None:
            merged[n.name] = n
            continue
        res = (None if old.resolution is None or n.resolution is None
               else min(old.resolution, n.resolution))
        mx = (None if old.max_abs is None or n.max_abs is None else max(old.max_abs, n.max_abs))
        merged[n.name] = Need(n.name, min(old.period_ms, n.period_ms), res, mx,
                              old.optional and n.optional)
    return list(merged.values())


def _first_fit_decreasing(items: list[Packed]) -> list[list[Packed]]:
    """First-fit decreasing over groups (``stateEstimate``, ``gyro``, …), so that a group
    travels in one packet where it fits; a group too large for one block goes item by item."""
    groups: dict[str, list[Packed]] = {}
    for p in items:
        groups.setdefault(p.need.partition(".")[0], []).append(p)
    units: list[list[Packed]] = []
    for g in groups.values():
        if sum(p.size for p in g) <= MAX_BLOCK_BYTES:
            units.append(g)
        else:
            units.extend([p] for p in g)
    bins: list[list[Packed]] = []
    for unit in sorted(units, key=lambda u: -sum(p.size for p in u)):  # stable
        size = sum(p.size for p in unit)
        for b in bins:
            if sum(q.size for q in b) + size <= MAX_BLOCK_BYTES:
                b.extend(unit)
                break
        else:
            bins.append(list(unit))
    return bins


def plan_logs(
    needs: Iterable[Need],
    toc: TocLookup | Mapping[str, str],
    *,
    budget_packets_per_s: float = DEFAULT_BUDGET_PACKETS_PER_S,
    max_blocks: int = MAX_BLOCKS,
    max_variables: int = MAX_VARIABLES,
    absorb: bool = True,
) -> LogPlan:
    """Plan the log blocks for ``needs`` against a TOC lookup (pure; see the module doc).

    ``max_blocks`` / ``max_variables`` leave room for other blocks; ``absorb`` moves whole
    slower blocks into free room of faster ones when that saves packets.
    """
    lookup: TocLookup = toc.get if isinstance(toc, Mapping) else toc  # type: ignore[assignment]
    by_period: dict[int, list[Packed]] = {}
    skipped: list[str] = []
    for need in _merge(needs):
        p = choose(need, lookup)
        if p is None:
            skipped.append(need.name)
        else:
            by_period.setdefault(need.period_ms, []).append(p)
    bins: list[tuple[int, list[Packed]]] = [
        (period, b) for period in sorted(by_period)
        for b in _first_fit_decreasing(by_period[period])
    ]
    if absorb:
        bins = _absorb(bins)
    counters: dict[int, int] = {}
    blocks = []
    for period, items in bins:
        k = counters.get(period, 0)
        counters[period] = k + 1
        blocks.append(Block(f"p{period}_{k}", period, tuple(items)))
    plan = LogPlan(tuple(blocks), tuple(skipped), budget_packets_per_s)
    n_vars = sum(len(b.items) for b in blocks)
    if len(blocks) > max_blocks:
        raise LogPlanError(f"log plan: {len(blocks)} blocks needed, the firmware allows "
                           f"{max_blocks}")
    if n_vars > max_variables:
        raise LogPlanError(f"log plan: {n_vars} variables needed, the firmware allows "
                           f"{max_variables}")
    if plan.packets_per_s > budget_packets_per_s + 1e-9:
        rates = ", ".join(f"{b.name} {b.packets_per_s:g}/s" for b in blocks)
        raise LogPlanError(f"log plan: {plan.packets_per_s:g} packets/s exceeds the budget of "
                           f"{budget_packets_per_s:g} packets/s ({rates})")
    return plan


def _absorb(bins: list[tuple[int, list[Packed]]]) -> list[tuple[int, list[Packed]]]:
    """Move whole slower blocks into faster blocks with room: fastest slow block first (it
    saves the most packets), into the fullest block that still fits it."""
    bins = [(p, list(b)) for p, b in bins]
    i = 0
    while i < len(bins):
        period, items = bins[i]
        size = sum(q.size for q in items)
        hosts = [j for j, (pj, bj) in enumerate(bins)
                 if pj < period and sum(q.size for q in bj) + size <= MAX_BLOCK_BYTES]
        if hosts:
            j = min(hosts, key=lambda j: (MAX_BLOCK_BYTES - sum(q.size for q in bins[j][1]), j))
            bins[j][1].extend(items)
            del bins[i]
        else:
            i += 1
    return bins


# -- cflib ----------------------------------------------------------------------------------
def toc_lookup(cf: Any) -> TocLookup:
    """A TOC lookup on a connected cflib ``Crazyflie`` (``cf.log.toc``)."""
    toc = cf.log.toc

    def lookup(name: str) -> str | None:
        group, _, var = name.partition(".")
        element = toc.get_element(group, var) if toc is not None else None
        return None if element is None else element.ctype

    return lookup


def plan_for(cf: Any, needs: Iterable[Need] | None = None, **kw: Any) -> LogPlan:
    """:func:`plan_logs` against a connected Crazyflie's log TOC (default: FLIGHT_NEEDS)."""
    return plan_logs(FLIGHT_NEEDS if needs is None else needs, toc_lookup(cf), **kw)


plan_for_crazyflie = plan_for
"""Alias of :func:`plan_for`."""


# -- what a flight needs ----------------------------------------------------------------------
def _needs(period_ms: int, names: Iterable[str], resolution: float | None = None,
           max_abs: float | None = None, optional: bool = False) -> tuple[Need, ...]:
    return tuple(Need(n, period_ms, resolution, max_abs, optional) for n in names)


FLIGHT_NEEDS: tuple[Need, ...] = (
    # 100 Hz: the control loop's state
    *_needs(10, ("stateEstimate.x", "stateEstimate.y", "stateEstimate.z"), 0.001, 10.0),
    *_needs(10, ("stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz"), 0.001, 10.0),
    # deg, legacy pitch sign (> 0 nose up); the perch stays below the 60° tumble limit
    *_needs(10, ("stateEstimate.roll", "stateEstimate.pitch"), 0.1, 90.0),
    Need("stateEstimate.yaw", 10, 0.2, 180.0),
    *_needs(10, ("gyro.x", "gyro.y", "gyro.z"), 0.5, 1000.0),  # deg/s
    *_needs(10, ("acc.x", "acc.y", "acc.z"), 0.02, 16.0),  # g: ±16 g IMU; contact spike 0.5 g
    # the firmware's rate-PID integrals (mixer units, ±16650 at the default ilimit) and yaw
    # setpoint (deg): the perch's rate-mode stages start their copies of them from these
    *_needs(10, ("pid_rate.roll_outI", "pid_rate.pitch_outI"), 40.0, 33000.0, optional=True),
    Need("controller.yaw", 10, 0.2, 180.0, optional=True),
    # 25 Hz: the flow deck's ranger and flow
    *_needs(40, ("range.zrange", "motion.deltaX", "motion.deltaY", "motion.squal")),
    # 10 Hz: the Multi-ranger (its own rate), supervisor, link, estimator health
    *_needs(100, ("range.front", "range.back", "range.up", "range.left", "range.right")),
    Need("supervisor.info", 100),
    Need("radio.rssi", 100, optional=True),
    *_needs(100, ("kalman.varPX", "kalman.varPY", "kalman.varPZ"), 1e-4, 0.1),  # m²
    # 2 Hz: the battery
    Need("pm.vbat", 500, 0.01, 4.5),
    *_needs(500, ("pm.state", "pm.batteryLevel")),
)
"""The flight's standard telemetry. Resolutions are quantisation steps in the firmware's units
(m, m/s, deg, deg/s, g, m², V); a magnitude beyond max_abs still arrives (FP16 only coarser),
except the compressed int16 position/velocity, which wrap beyond ±32.7 m (m/s)."""
