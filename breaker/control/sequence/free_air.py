"""The free-air references of the force estimate, taken while nothing touches the tool.

The tare (the settle's free-air mean, subtracted from the estimate) and its spread (which sizes
the contact threshold), the gravity check at standby (the model's gravity against the pressures,
logged beyond a bound), and the overlap adaptation's log turned into sequence events.
"""

from __future__ import annotations

from breaker.control.evidence import contact_threshold
from breaker.control.sequence.context import SequenceContext, log


def check_gravity(ctx: SequenceContext, t: float) -> None:
    """Still at standby (after a short dwell for the entry transient), the untared estimate is
    the model's gravity error at the pose: logged once per visit when it is beyond the bound."""
    cfg, gravity, work = ctx.config, ctx.parts.gravity, ctx.work
    if work.gravity_checked or t - ctx.phase_t0 < cfg.gravity_check_s:
        return
    gravity.add(ctx.parts.estimator.raw)
    if gravity.samples < (gravity.window or 1):
        return
    work.gravity_checked = True
    error = gravity.fix()
    limit = cfg.gravity_warn_fraction * ctx.site.feed_force_n
    if abs(float(error[2])) > limit:
        text = (f"gravity check at standby: the pressures hold {error[2]:+.0f} N more than the model's gravity "
                f"(beyond {limit:.0f} N): masses or pressure sensors differ from the URDF")
        ctx.event(text)
        log.warning(text)


def fix_tare(ctx: SequenceContext) -> None:
    """Make the settle's free-air mean the estimate's baseline; warn when it is implausible."""
    tare = ctx.parts.tare
    before = tare.offset.copy()
    offset = tare.fix()
    ctx.parts.detection.shift(float(offset[2] - before[2]))
    ctx.force = ctx.force - (offset - before)
    ctx.detection_force = ctx.parts.detection.output
    ctx.parts.baseline.reset()
    size_threshold(ctx)
    limit = ctx.config.tare_warn_fraction * ctx.site.feed_force_n
    if abs(float(offset[2])) > limit:
        text = (f"free-air force estimate {offset[2]:.0f} N exceeds {limit:.0f} N: the model's masses "
                "or the pressure sensors are off (tared)")
        ctx.event(text)
        log.warning(text)


def size_threshold(ctx: SequenceContext) -> None:
    """The contact detector's thresholds from the free-air spread of the estimate it sees."""
    cfg, noise = ctx.config, ctx.parts.noise
    noise.fix()
    spread = float(noise.spread[0])
    floor = cfg.contact_on_fraction * ctx.site.feed_force_n
    on = contact_threshold(floor, spread, cfg.contact_spread_factor)
    ctx.parts.detector.set_thresholds(on, cfg.contact_release_ratio * on)
    if on > floor:
        ctx.event(f"free-air force spread {spread:.0f} N: contact threshold {on:.0f} N (floor {floor:.0f} N)")


def log_adaptation(ctx: SequenceContext) -> None:
    """The valve adaptation's new log entries (overlaps, flow gains) as sequence events."""
    ad = ctx.parts.actuator.adaptation
    if ad is None:
        return
    while ctx.work.adaptation_logged < len(ad.events):  # nothing built on the cycles without news
        _, k, side, old, new = ad.events[ctx.work.adaptation_logged]
        ctx.work.adaptation_logged += 1
        name = ctx.boom.actuators[k].name
        ctx.event(f"valve overlap of {name} ({'extend' if side > 0 else 'retract'}) adapted {old:.3f} -> {new:.3f}")
    while ctx.work.gain_adaptation_logged < len(ad.gain_events):
        _, k, side, old, new = ad.gain_events[ctx.work.gain_adaptation_logged]
        ctx.work.gain_adaptation_logged += 1
        name = ctx.boom.actuators[k].name
        ctx.event(f"valve flow gain of {name} ({'extend' if side > 0 else 'retract'}) adapted {old:.3f} -> {new:.3f}")
