"""The sequence's method settings: every tuning number named, with its unit.

Numbers that describe a boom or a site (poses, heights, speeds, the feed force) are not here:
they come from the URDF and the site file.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from breaker.control.adaptation import AdaptationSettings
from breaker.control.filtered_p import FilteredPGains
from breaker.control.impedance_design import ImpedanceRules
from breaker.errors import InvalidParameter, require_count
from breaker.errors import require_number as _check

#: The motion adaptation's learning, for ``SequenceConfig.motion_adaptation`` (off by default):
#: flow gains per valve and direction, a fast start (the URDF weighs 5 windows), a stand-still
#: beyond the estimate weighing at least 0.5 while the reference moves, windows only 0.5 s after
#: the spool took its side (a reversal's stand-still, gear play or static friction, reads as
#: overlap with the slow learning's 0.1 s: the thesis plant's slew then learnt 0.03 too wide and
#: limit-cycled through its move). Campaign seed 0 against main (x88_540r runs 0-19 /
#: mc_compact runs 0-29): p95 max error 0.109 -> 0.095 / 0.083 -> 0.060 m, tilt 2.91 -> 1.61 /
#: 2.55 -> 1.46 deg, completed 17 -> 18 / 28 -> 29, no false outcome; but static error 0.0076 ->
#: 0.0114 m and feed-force overshoot 0.17 -> 0.33 on x88_540r (the thesis plant's slew relays in
#: the settle after the hand-over of the
#: compensation: the slow one's overlap of the side the last move ends on is 0.02 narrower or
#: 0.01 wider than the plant's, a dead zone the integral winds through and kicks past, or a relay
#: it reverses only once unwound; ``settle_park_fraction`` mends it) and the nominal demo's
#: x88_540r cell 31 lunge 0.0287 -> 0.0300 m. With
#: ``significance`` 0.02 and ``gain_significance`` 0.1 the nominal demo stays as without it
#: (x88_540r, mc_compact, pc_pedestal rows identical but for 0.0001 m) but most of the gain is
#: lost (x88 runs 0-9: tilt 2.09 deg, static 0.023 m, overshoot 0.026 m).
MOTION_LEARNING = AdaptationSettings(hold_s=0.5, prior_windows=5.0, gain_min_opening=0.08, still_step=0.5)


@dataclass(frozen=True)
class SequenceConfig:
    """Method settings of the sequence (boom and site numbers come from the URDF and site file).

    Attributes:
        dt: Control period (s).
        gains: Actuator filtered-P gains (1/s, s); None reads them from the boom's URDF
            (``<breaker:position_control gain tau/>`` in an actuator, as ``breaker tune
            --write`` puts there) and designs them from the URDF where absent.
        gain_scale: Factor on the gains read from the URDF or designed from it (with ``gains``
            None; 1 keeps them).
        feedforward: Velocity feedforward weight (1).
        impedance_stiffness: k_d along Z (N/m).
        impedance_frequency: Natural frequency of the coupled Z impedance (rad/s).
        impedance_damping_ratio: Its damping ratio (1).
        environment_stiffness: Expected rock stiffness (N/m); in series with the oil columns'
            compliance at the tool it sets the design's k_e, and it is the stability check's
            environment.
        environment_damping: Expected environment damping (N s/m).
        impedance_design: Design the Z impedance's natural frequency and damping ratio (and with
            ``raise_stiffness`` k_d) for well-damped coupled poles over the rock's stiffness range
            (:func:`breaker.control.impedance_design.design_impedance`); None keeps
            ``impedance_frequency`` and ``impedance_damping_ratio``.
        force_cutoff_hz: Low-pass corner of the force estimate (Hz).
        force_notch_width: With a value, the force estimate also passes a notch at the boom's
            blow frequency (``<breaker:hammer blow_frequency>``), this its damping ratio
            (:func:`~breaker.control.force_estimator.blow_notch`); None for none (1). Off by
            default: at 0.5 (20 runs, seed 0) the p95 force-estimate error is 0.094 -> 0.102 on
            x88_540r and 0.119 -> 0.130 on mc_compact, the force overshoot 0.19 -> 0.22 / 0.34
            -> 0.36: the estimate's error under load is its bias (seal friction, the model's
            masses), not the blows' ripple, and the notch's phase slows the force loop.
        detection_cutoff_hz: Low-pass corner of the estimate the contact detector sees (Hz),
            faster than the regulation's to keep the detection delay short.
        contact_on_fraction: Contact is declared above this fraction of the feed force (1), or
            above ``contact_spread_factor`` times the free-air spread of the estimate when that
            is larger.
        contact_spread_factor: The contact threshold is at least this multiple of the standard
            deviation of the (tared, detection-filtered) estimate over the settle's tare window
            (1): a boom whose estimate swings in free air (hunting across a valve overlap, a
            noisy sensor) needs a larger rise to count as contact.
        contact_release_ratio: The contact detector releases below this fraction of its
            declaring threshold (1).
        contact_on_samples: Consecutive samples above the threshold that declare contact.
        contact_off_samples: Consecutive samples below the release threshold that release it.
        contact_off_fraction: Once the feed force is established, the rock counts as broken
            when the force falls below this fraction of the feed force (1).
        feed_established_fraction: The feed force counts as established (and the break
            threshold switches from the detector's release to ``contact_off_fraction``) once the
            estimate reaches this fraction of the feed force (1).
        tare_window_s: The free-air baseline of the force estimate (the tare) is the mean of the
            raw estimate over this last part of the settle dwell above the cell (s), at most
            ``settle_s``; it is subtracted from the estimate until the next target's settle.
        tare_warn_fraction: A free-air baseline larger than this fraction of the feed force is
            implausible for a sound model and sensors (wrong hammer mass, a pressure sensor
            offset): the sequence logs a warning event (1).
        speed_cutoff_hz: Low-pass corner of the measured vertical tool speed (Hz).
        contact_stop_ratio: Contact needs the tool held as well as the force rise: its measured
            vertical speed, up or down, below this fraction of the commanded descent (1) (a tool
            going up is turning round in free air, not stopped by a rock under it).
        contact_moving_s: ... and the tool must have been following the descent (measured speed
            at least ``contact_stop_ratio`` of the commanded) within this long before (s): the
            rise and the stop come together at a rock. A tool that stopped first and whose
            estimate then drifts up is a stuck boom in free air (friction, an overlap wider than
            compensated): logged, left to the integral action and the overlap adaptation (more
            spool), not a contact ...
        baseline_time_constant_s: While the tool follows the descent freely, a slow follower
            of the estimate with this time constant is its free-air drift since the tare (a
            model whose masses differ from the plant's is off by a posture-dependent amount):
            the detector sees the estimate less it, and at a contact it joins the tare (s) ...
        baseline_significance: ... once it exceeds this fraction of the contact threshold
            (below, the drift is within what the threshold allows for and the estimate is used
            as tared) (1).
        contact_force_fraction: ... unless the estimate exceeds this fraction of the feed force
            with the tool held: then it is contact however the tool got there (1).
        break_drop_m: A break needs the tool going down as well as the force drop: more than this
            below where it met the rock (m), or ...
        break_speed_m_s: ... descending faster than this (m/s), once the feed force was
            established (before, a fast descent is the tool coming back from a bounce).
        break_force_fraction: Early break evidence, force side: once the feed was established,
            the unfiltered force estimate below this fraction of the feed force ... (1)
        break_rate_per_s: ... and falling faster than this many feed forces per second (1/s)
            (:class:`~breaker.control.sequence.catch.ReleaseWatch`); with the motion evidence
            (``break_drop_m``, ``break_speed_m_s``) it is a break, 30-40 ms before the filtered
            estimate falls below ``contact_off_fraction``.
        catch_speed_fraction: After a break the stop feeds forward an upward tool speed of this
            fraction of what the valves give at full opening (1), 0 for none ...
        catch_travel_ratio: ... until the cylinders have moved up by this multiple of the
            oil-column compression ``F C_zz`` that held the feed (1) ...
        catch_max_s: ... and at most this long (s).
        hammer_on_fraction: After contact the hammer stays off while the force reference ramps;
            it starts once the estimate reaches this fraction of the feed force with the tool
            held (1): a hammer run at a lower feed bounces off the rock (blank firing).
        hammer_on_hold_s: ... and has stayed above it this long (s): an impact peak does not
            start the hammer.
        hammer_on_percussion_ratio: ... and above this multiple of the hammer's percussive force
            amplitude (URDF ``<breaker:hammer percussive_force>``) (1): a feed the blows outweigh
            lets each blow lift the tool off (blank firing).
        hammer_pause_fraction: While hammering, a fast force estimate below this fraction of the
            feed force with the tool not going through the rock is a lift-off: the hammer pauses
            until the force is held again (1).
        feed_timeout_s: A feed force that has not reached ``hammer_on_fraction`` this long after
            contact ends the target (``"no_feed"``) with the hammer never on (s).
        reapproach_drop_m: Before the hammer runs, a tool more than this below its contact point
            met no rock (a stiff rock gives far less under the feed force): the contact is
            withdrawn and the descent resumes (m).
        max_reapproaches: Withdrawn contacts allowed per target after the rock had held the
            hammer-on force; one more ends it as ``"no_hold"``. A contact withdrawn before the
            force ever reached that level is an air contact (the estimate rose in free air) and
            does not count here ...
        max_air_contacts: ... but against this bound, one more ending the target as
            ``"no_hold"`` (each air contact resumes the descent lower, so the descent ends at the
            floor in any case).
        gravity_check_s: At standby, still, the mean of the untared estimate over this long is
            the model's gravity error at the standby pose (s) ...
        gravity_warn_fraction: ... logged as an event when its vertical part exceeds this
            fraction of the feed force (1).
        integral_gain: Integral gain of the actuator loop on the stroke error (1/s^2), against
            the static error of a valve overlap larger than the compensation assumes; 0 for
            none. It integrates while settling above the cell and descending, holds its value in
            the others (the hammering included) and is never reset between phases (a bumpless
            hand-over: a reset at the approach start once disturbed the pressures the tare was
            taken from); the safe hold clears it.
        integral_limit_fraction: Largest magnitude of that integral term as a fraction of the
            actuator's full-opening speed (the slower direction's) (1): it must reach past the
            overlap uncertainty (an overlap 0.05 of travel wider needs about 0.05 / (1 -
            overlap) of the full opening).
        precontact_margin_m: The descent slows to the site's approach speed this far above the
            expected rock top (m), so rocks up to this much taller are met at approach speed.
        precontact_band_m: Above the pre-contact height by more than this, the descent may go
            faster than the approach speed (m).
        ik_floor_offset_m: The default QP IK's floor sits this far below the site's floor
            height (m), so the approach's lowest reference stays feasible.
        pose_tolerance_rad: At the first cycle, the boom counts as at rest (or at standby)
            when every joint is within this of the pose (rad).
        joint_limit_margin_rad: An IK solution may exceed the joint limits by this much (rad)
            before the reference counts as unreachable.
        retract_limit_margin_rad: The goals of the moves planned after a contact (the retract,
            the move over a re-approach point: :mod:`breaker.control.sequence.retract`) are kept
            this far inside the joint limits (rad): not on the boundary, where the position
            loop's overshoot would reach the end stop.
        travel_time_s: Fixed time of flight of the moves between standby and above a cell (s),
            like the thesis' 15 s and 20 s; None computes it from the distance, the site's
            travel speed, the acceleration limit, the joint velocity limits and the valves'
            speed (the thesis left this open).
        settle_s: Shortest dwell above the cell before the approach (s); static error is taken at
            its end.
        settle_tolerance_m: The dwell goes on past ``settle_s`` while the measured tool error is
            larger than this (m) ...
        settle_max_s: ... up to this long in all (s), at least ``settle_s``.
        settle_park_fraction: In the settle, park each stroke that comes within its share of this
            fraction of ``settle_tolerance_m`` (valve shut, integral held;
            :mod:`breaker.control.sequence.settle`): a learnt overlap a little off either way
            cannot limit-cycle the stroke about the travel point. 0 for never (the default) (1).
            Off by default: campaign seed 0, runs 0-19, 0.5 with :data:`MOTION_LEARNING` against
            main without it (x88_540r / mc_compact p95): static error 0.0082 -> 0.0041 /
            0.0058 -> 0.0041 m, max error 0.108 -> 0.095 / 0.086 -> 0.054 m, tilt 2.91 -> 1.61 /
            2.44 -> 1.47 deg, approach overshoot 0.020 -> 0.014 / 0.013 -> 0.007 m, feed-force
            error 0.43 -> 0.33 / 0.40 -> 0.33, 20/20 and no false outcome in all; but feed-force
            overshoot 0.19 -> 0.27 (x88_540r, past its 0.25) and break lunge 0.026 -> 0.030 m
            (mc_compact), and the nominal demo's static error 0.0003-0.0021 -> 0.0012-0.0045 m
            (the band is a floor) and rs_sidetilt 11's feed-force error 0.101 -> 0.111. Without
            the motion learning it halves the static error too (0.0039 / 0.0038 m) with the same
            costs in the hammer phase.
        settle_park_release: A parked stroke drives again once its error leaves this many park
            bands (> 1) (1).
        settle_sweep_rate: In the settle, a stroke standing outside its park band has its spool
            pushed towards its error at this rate (fraction of travel per s) instead of the
            integral's growth: it crosses a dead zone the compensation leaves of ``d`` within
            ``d / rate`` whatever the error (:mod:`breaker.control.deadband_park`).
        settle_sweep_limit: The largest push (fraction of travel): the overlap uncertainty
            the sweep covers.
        settle_move_window_s: A stroke counts as coming closer when its error shrank by half a
            band within this time (s).
        force_ramp_s: Ramp time of the force reference to the feed force (s).
        feed_integral_ratio: Integral action on the feed-force error while the hammer phase
            regulates it, ``w_i`` over the Z impedance's ``b_d / m_d`` (below 1: stable against
            any rock stiffness, :func:`~breaker.control.impedance.integral_coupled_poles`);
            0 for none (1).
        feed_feedforward_fraction: While the feed force ramps, this fraction of the flow that
            compresses the oil columns at the ramp's rate (the rate times the URDF's compliance at
            the tool, :func:`~breaker.control.stability.tool_compliance`) is fed forward as a
            downward reference velocity (1; below 1 for oil stiffer than the URDF's).
        feed_ramp_feedback: Through the ramp the force error (reference minus estimate) is fed
            back into that flow at this gain over ``force_ramp_s`` (1/s per unit ratio, 1).
            Off by default (all three 0: main's hammer phase) until the position loop's overlap
            compensation holds the spools still under load: measured on (0.25 / 0.75 / 2.0) the
            nominal demo's feed error falls (ql_twin cell 35 0.110 -> 0.013), on perturbed plants
            the force collapses at the ramp's end on some draws (``feed_overlap_fade`` holds it).
        feed_overlap_fade: While the hammer phase regulates the feed force, valve openings below
            this fraction of the full opening get the overlap compensation in proportion on the
            side of each valve that would relieve the feed (the side whose stroke lifts the tool,
            :func:`~breaker.control.sequence.hammer.relief_sides`;
            :meth:`~breaker.control.deadband.DeadbandCompensation.set_fade`): a demand that turns
            that way under load (the ramp's end, a blow) leaves the spool inside the overlap
            instead of at the URDF's edge, an opening that lets the feed go where the real
            overlap is narrower. The pressing side keeps the whole overlap; the relieving side
            gets it back while the force estimate is above ``1 + feed_relief_band`` times the
            feed, until it is below the feed again; 0 (the default) for the whole overlap from
            any demand (1). Off by default: measured with the three settings above at 0.25 /
            0.75 / 2.0 and a fade of 0.05 (40-run campaigns, seed 0): p95 feed-force error x88
            0.58 -> 0.31, mc_compact 0.73 -> 0.39, completed 33 -> 37 / 36 -> 38 of 40, hammer
            drift p95 0.20 -> 0.12 / 0.10 -> 0.02 m, the demo's force misses gone (ql_twin 35
            0.110 -> 0.012, rs_sidetilt 11 0.101 -> 0.032); but a false break on x88 run 38 (a
            flank rock the tool slides off after two slips; main ends it ``no_contact``),
            first-contact force p95 0.92 -> 1.17 / 0.94 -> 1.27 x feed, lunge p95 0.050 ->
            0.059 / 0.031 -> 0.034 m (the full feed stores more oil compression: ql_twin 35's
            lunge 0.0274 -> 0.0302 m), and on the thesis plant actuators that hold the pitch
            against the pressing direction keep the force low (x88 run 31 error 0.40).
        feed_relief_band: That band, over the feed force (1).
        feed_integral_limit_fraction: Bound of that integrator, over the feed force (1): its
            reference shift is at most this fraction of the feed over ``k_d``.
        feed_integral_band: That integrator runs (after the ramp) while the force estimate is
            within this fraction of the feed force of the reference (1); None for the feed band
            ``1 - feed_established_fraction``. A wider band also takes a force held short by
            a valve overlap wider than the URDF's (the spools at the URDF's edges, no flow: x88
            campaign row 24 holds 22 of 35 kN with the reference 14 mm below the tool); the
            narrow band freezes the integrator where it left the band (wound down, it holds the
            force above the band: row 16 with the feed variant, 46 kN). Off by default: measured
            (20 x88 runs, seed 0) the wide band (0.75, ratio 0.25) leaves the p95 force error at
            0.43 and raises the overshoot 0.19 -> 0.59; on the feed variant 0.23 -> 0.19 but
            overshoot 0.31 -> 0.40: once a spool gets through its real overlap the force
            overshoots by what the reference wound past it.
        feed_integral_rise_s: ... and only while the force estimate would not reach the
            reference by itself within this long at its rate over the last blow period
            (:class:`~breaker.control.feed.FeedGate`: anti-windup, the spool already through the
            real overlap) (s); None for no such condition.
        stop_s: Dwell after the break before retracting (s).
        joint_speed_fraction: Fraction of the joint velocity limits used by planned motions (1).
        cartesian_accel_m_s2: Acceleration limit of Cartesian moves (m/s^2).
        min_move_s: Shortest planned move (s).
        path_check_samples: Points along a planned move at which the joint and actuator speeds
            are checked.
        plan_check_samples: Points along the straight line from standby to above a cell at
            which a target's reachability is checked.
        max_tracking_error_m: Larger tool tracking error is a fault (m).
        fold_after: Fold to rest once the last target is done.
        check_stability: Refuse an impedance unstable against the expected environment.
        slip_lateral_m: While hammering, the tool moving this far sideways from where contact
            was declared, with the rock pushing back at the feed force, is a slip (m)
            (:mod:`breaker.control.slip`).
        slip_lost_s: The force dropped this long without the tool going down is a slip (the
            tool beside the rock) (s).
        slip_tilt_ratio: An estimated force above the contact threshold tilted more than this
            (horizontal over vertical: the tangent of the face's slope) is a slip (1).
        slip_tilt_s: ... for this long (s).
        slip_recent_m: A force drop with the tool going down is a slide off the rock, not a
            break, when the tool moved more than this sideways (m) ... (5 mm: a tool skating off
            a rock's edge moves that far in 0.3 s, a held one does not; a true break taken for a
            slide-off costs a re-approach, which finds no rock and reports the break)
        slip_window_s: ... over this last stretch with the rock pushing back (s).
        slip_retries: Re-approaches after a slip before the target ends ``"slipped"``.
        slip_shift_m: Each re-approach moves the travel point this far against the slide (m),
            at most half a cell pitch from the cell centre in all.
        pressure_feedback: Damp the oil-column modes actively: high-passed actuator force fed
            back into the velocity demand, designed per boom from its URDF
            (:mod:`breaker.control.pressure_feedback`). It acts on the release of the stored
            feed: while hammering once the feed force is established and the unfiltered force
            estimate falls below ``damping_release_fraction`` of the feed force (the blows swing
            it by less), and through the stop after the break; elsewhere it is muted (the lead
            would turn pressure noise into spool chatter across the overlap).
        adaptation: Learn the valves' overlaps online from how the strokes answer the spools in
            free motion and compensate with the estimates (:mod:`breaker.control.adaptation`);
            None keeps the URDF's overlaps.
        motion_adaptation: A second, fast learning of the valves' overlaps and flow gains that
            learns and compensates only in the large moves (``motion.LARGE_MOVES``: unfold, move
            above, retract, return, fold) with a compensation of its own; the settle, the descent
            and the contact keep ``adaptation``'s. None for none (the default);
            :data:`MOTION_LEARNING` learns the move's wrist lag within the first move (its
            measurements are there).
        damping_release_fraction: The stored feed counts as released (a break) when the
            unfiltered force estimate falls below this fraction of the feed force, once the feed
            was established: it starts the damper (1).
        air_check_s: After the force ramp, a contact whose force estimate has not stayed above
            the contact threshold for this long (s) is withdrawn as an air contact at once, not at
            the feed timeout: a rock pushes back as the reference ramps onto it, free air does not.
        air_threshold_growth: Each air contact multiplies the contact threshold of the descent by
            this factor (> 1), at most up to ``contact_force_fraction`` of the feed: a boom whose
            estimate rises in free air (friction stick-slip, a wrong model) then needs a rise
            larger than the ones free air gave (1).

    Raises:
        InvalidParameter: A setting is out of range (its ``name`` is the field).
    """

    dt: float = 0.01
    gains: FilteredPGains | None = None
    gain_scale: float = 1.0
    feedforward: float = 1.0
    impedance_stiffness: float = 1.0e6
    impedance_frequency: float = 4.0
    impedance_damping_ratio: float = 1.0
    environment_stiffness: float = 3.0e7
    environment_damping: float = 0.0
    force_cutoff_hz: float = 5.0
    force_notch_width: float | None = None
    detection_cutoff_hz: float = 12.0
    contact_on_fraction: float = 0.15
    contact_spread_factor: float = 4.0
    contact_release_ratio: float = 0.5
    contact_on_samples: int = 2
    contact_off_samples: int = 3
    contact_off_fraction: float = 0.4
    feed_established_fraction: float = 0.8
    tare_window_s: float = 1.0
    tare_warn_fraction: float = 0.3
    speed_cutoff_hz: float = 12.0
    contact_stop_ratio: float = 0.5
    contact_moving_s: float = 0.5
    contact_force_fraction: float = 0.5
    baseline_time_constant_s: float = 0.5
    baseline_significance: float = 0.5
    break_drop_m: float = 0.003
    break_speed_m_s: float = 0.05
    break_force_fraction: float = 0.8
    break_rate_per_s: float = 6.0
    catch_speed_fraction: float = 1.0
    catch_travel_ratio: float = 1.0
    catch_max_s: float = 0.3
    hammer_on_fraction: float = 0.5
    hammer_on_hold_s: float = 0.2
    hammer_pause_fraction: float = 0.25
    feed_timeout_s: float = 4.0
    reapproach_drop_m: float = 0.01
    max_reapproaches: int = 8
    max_air_contacts: int = 40
    gravity_check_s: float = 0.5
    gravity_warn_fraction: float = 0.3
    integral_gain: float = 1.0
    integral_limit_fraction: float = 0.1
    precontact_margin_m: float = 0.25
    precontact_band_m: float = 0.02
    ik_floor_offset_m: float = 0.01
    pose_tolerance_rad: float = 0.02
    joint_limit_margin_rad: float = 1e-6
    travel_time_s: float | None = None
    settle_s: float = 2.0
    settle_tolerance_m: float = 0.004
    settle_max_s: float = 6.0
    settle_park_fraction: float = 0.0
    settle_park_release: float = 2.0
    settle_sweep_rate: float = 0.03
    settle_sweep_limit: float = 0.08
    settle_move_window_s: float = 0.1
    force_ramp_s: float = 0.6
    feed_integral_ratio: float = 0.0
    feed_integral_limit_fraction: float = 1.0
    feed_integral_band: float | None = None
    feed_integral_rise_s: float | None = None
    feed_overlap_fade: float = 0.0
    feed_relief_band: float = 0.1
    feed_feedforward_fraction: float = 0.0
    feed_ramp_feedback: float = 0.0
    stop_s: float = 0.5
    joint_speed_fraction: float = 0.5
    cartesian_accel_m_s2: float = 0.1
    min_move_s: float = 1.0
    path_check_samples: int = 25
    plan_check_samples: int = 9
    max_tracking_error_m: float = 0.5
    fold_after: bool = False
    check_stability: bool = True
    slip_lateral_m: float = 0.04
    slip_lost_s: float = 0.2
    slip_tilt_ratio: float = 0.35
    slip_tilt_s: float = 0.1
    slip_recent_m: float = 0.005
    slip_window_s: float = 0.3
    slip_retries: int = 2
    slip_shift_m: float = 0.1
    pressure_feedback: bool = False
    damping_release_fraction: float = 0.5
    hammer_on_percussion_ratio: float = 1.0
    adaptation: AdaptationSettings | None = field(default_factory=AdaptationSettings)
    motion_adaptation: AdaptationSettings | None = None
    air_check_s: float = 1.0
    air_threshold_growth: float = 1.25
    impedance_design: ImpedanceRules | None = None
    retract_limit_margin_rad: float = 0.01

    def __post_init__(self) -> None:
        positive = (
            "dt", "gain_scale", "impedance_stiffness", "impedance_frequency", "impedance_damping_ratio",
            "environment_stiffness", "force_cutoff_hz", "detection_cutoff_hz", "settle_s", "force_ramp_s",
            "stop_s", "cartesian_accel_m_s2", "min_move_s", "max_tracking_error_m", "pose_tolerance_rad",
            "tare_window_s", "tare_warn_fraction", "break_drop_m", "break_speed_m_s", "feed_timeout_s",
            "reapproach_drop_m", "hammer_on_hold_s", "settle_tolerance_m", "gravity_check_s", "gravity_warn_fraction",
            "contact_moving_s", "baseline_time_constant_s", "break_rate_per_s", "catch_max_s", "catch_travel_ratio",
        )
        for name in positive:
            _check(name, getattr(self, name), lambda v: v > 0.0, "finite and positive")
        for name in ("feedforward", "environment_damping", "integral_gain", "precontact_margin_m", "precontact_band_m",
                     "ik_floor_offset_m", "joint_limit_margin_rad", "hammer_on_percussion_ratio", "contact_spread_factor",
                     "retract_limit_margin_rad"):
            _check(name, getattr(self, name), lambda v: v >= 0.0, "finite and non-negative")
        for name in ("baseline_significance", "contact_force_fraction", "contact_on_fraction", "contact_release_ratio", "contact_off_fraction", "feed_established_fraction",
                     "hammer_on_fraction", "hammer_pause_fraction", "damping_release_fraction", "break_force_fraction"):
            _check(name, getattr(self, name), lambda v: 0.0 < v < 1.0, "in (0, 1)")
        _check("feed_integral_ratio", self.feed_integral_ratio, lambda v: 0.0 <= v < 1.0, "in [0, 1)")
        _check("feed_feedforward_fraction", self.feed_feedforward_fraction, lambda v: 0.0 <= v <= 1.0, "in [0, 1]")
        _check("feed_ramp_feedback", self.feed_ramp_feedback, lambda v: v >= 0.0, "finite and non-negative")
        _check("feed_overlap_fade", self.feed_overlap_fade, lambda v: 0.0 <= v < 1.0, "in [0, 1) (fraction of the full opening)")
        _check("feed_relief_band", self.feed_relief_band, lambda v: v >= 0.0, "finite and non-negative")
        if self.feed_integral_band is not None:
            _check("feed_integral_band", self.feed_integral_band, lambda v: 0.0 < v <= 1.0, "None or in (0, 1] (of the feed)")
        if self.force_notch_width is not None:
            _check("force_notch_width", self.force_notch_width, lambda v: v > 0.0, "None or finite and positive (1)")
        if self.feed_integral_rise_s is not None:
            _check("feed_integral_rise_s", self.feed_integral_rise_s, lambda v: v > 0.0, "None or finite and positive (s)")
        _check("feed_integral_limit_fraction", self.feed_integral_limit_fraction, lambda v: v > 0.0, "finite and positive")
        _check("integral_limit_fraction", self.integral_limit_fraction, lambda v: 0.0 <= v <= 1.0, "in [0, 1]")
        _check("catch_speed_fraction", self.catch_speed_fraction, lambda v: 0.0 <= v <= 4.0, "in [0, 4]")
        _check("contact_stop_ratio", self.contact_stop_ratio, lambda v: 0.0 < v < 1.0, "in (0, 1)")
        _check("speed_cutoff_hz", self.speed_cutoff_hz, lambda v: 0.0 < v < 0.5 / self.dt, "positive, below Nyquist (Hz)")
        if self.tare_window_s > self.settle_s:
            raise InvalidParameter("tare_window_s", self.tare_window_s, f"at most settle_s = {self.settle_s:g} s")
        _check("settle_park_fraction", self.settle_park_fraction, lambda v: 0.0 <= v < 1.0, "in [0, 1)")
        _check("settle_park_release", self.settle_park_release, lambda v: v > 1.0, "above 1")
        _check("settle_sweep_rate", self.settle_sweep_rate, lambda v: v >= 0.0, "finite and non-negative (per s)")
        _check("settle_sweep_limit", self.settle_sweep_limit, lambda v: 0.0 <= v < 1.0, "in [0, 1) (fraction of travel)")
        _check("settle_move_window_s", self.settle_move_window_s, lambda v: v >= self.dt, f"at least dt = {self.dt:g} s")
        _check("joint_speed_fraction", self.joint_speed_fraction, lambda v: 0.0 < v <= 1.0, "in (0, 1]")
        if not (isinstance(self.settle_max_s, int | float) and self.settle_max_s >= self.settle_s):
            raise InvalidParameter("settle_max_s", self.settle_max_s, f"at least settle_s = {self.settle_s:g} s")
        if self.hammer_pause_fraction >= self.hammer_on_fraction:
            raise InvalidParameter(
                "hammer_pause_fraction", self.hammer_pause_fraction, f"below hammer_on_fraction = {self.hammer_on_fraction:g}"
            )
        for name in ("max_reapproaches", "max_air_contacts", "slip_retries"):
            require_count(name, getattr(self, name), minimum=0)
        for name in ("contact_on_samples", "contact_off_samples", "path_check_samples", "plan_check_samples"):
            require_count(name, getattr(self, name))
        if self.travel_time_s is not None:
            _check("travel_time_s", self.travel_time_s, lambda v: v > 0.0, "None or finite and positive (s)")
        for name in ("slip_lateral_m", "slip_lost_s", "slip_tilt_ratio", "slip_tilt_s", "slip_recent_m", "slip_window_s"):
            _check(name, getattr(self, name), lambda v: v > 0.0, "finite and positive")
        _check("air_check_s", self.air_check_s, lambda v: v > 0.0, "finite and positive (s)")
        _check("air_threshold_growth", self.air_threshold_growth, lambda v: v >= 1.0, "at least 1")
        _check("slip_shift_m", self.slip_shift_m, lambda v: v >= 0.0, "finite and non-negative (m)")
