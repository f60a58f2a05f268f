//! A component's windows, latch and settling loop, step by step.
use super::*;
use crate::params::{SettleParams, ThermalParams};

const DT: f64 = 0.1;

fn new_state(plp: &PlpParams) -> ComponentState {
    ComponentState::new(plp, ThermalParams::default().stator_time_constant_s())
}

/// A step of this loss at this estimated temperature, the estimate certain.
fn step(plp: &PlpParams, temperature_c: f64, loss_w: f64) -> ComponentStep {
    ComponentStep {
        temperature_c,
        loss_w,
        activation_c: plp.activation_c,
        critical_c: plp.critical_c,
        uncertainty_k: 0.0,
        hold_start_share: 0.0,
        settles: true,
        pending_rise_k: 0.0,
    }
}

/// Bursts for `steps` steps: 5 s at 5 kW, 5 s at 500 W.
fn record_bursts(state: &mut ComponentState, plp: &PlpParams, temperature_c: f64, steps: usize) {
    for i in 0..steps {
        state.record(&step(plp, temperature_c, if (i / 50) % 2 == 0 { 5000.0 } else { 500.0 }), plp, DT);
    }
}

/// Settling aims the estimate's peak lower by the estimate's uncertainty: the same
/// estimated temperature, between the two targets, lowers the table only where the estimate
/// is uncertain.
#[test]
fn settling_keeps_the_estimates_uncertainty_below_its_target() {
    let plp = PlpParams::default();
    let target_c = plp.settling_target_c();
    let factor_after = |uncertainty_k: f64| {
        let mut state = new_state(&plp);
        let step = ComponentStep { uncertainty_k, ..step(&plp, target_c - 0.5, 1000.0) };
        state.latched = true;
        for _ in 0..100 {
            state.record(&step, &plp, DT);
        }
        state.settle_factor
    };
    assert_eq!(factor_after(0.0), 1.0);
    let uncertain = factor_after(1.0);
    // 0.5 K above the lowered target for 10 s at `rate_down` per K and s.
    let expected = 1.0 - plp.settle.rate_down * 0.5 * 10.0;
    assert!((uncertain - expected).abs() < 1e-9, "{uncertain} against {expected}");
}

/// Settling raises the table above its generated value (up to `max_factor`) only once
/// the latch has lasted a settling window, whose peak is then the latch's own; a factor
/// so raised stays through a release and the next latch's first window.
#[test]
fn settling_raises_the_table_above_one_only_after_a_settling_window_latched() {
    // The load never falls here, so the held load's bound would apply: without it.
    let run = |max_factor: f64| {
        let plp =
            PlpParams { settle: SettleParams { max_factor, load_held_share: 0.0, ..SettleParams::default() }, ..PlpParams::default() };
        let mut state = new_state(&plp);
        // Latched and 1.5 K below the settling target: the peak asks for a higher table.
        let warm = step(&plp, plp.settling_target_c() - 1.5, 1000.0);
        assert!(warm.reaches_activation());
        let record = |state: &mut ComponentState, step: &ComponentStep, seconds: f64| {
            for _ in 0..(seconds / DT).round() as usize {
                state.record(step, &plp, DT);
            }
            state.settle_factor
        };
        let first_window = record(&mut state, &warm, plp.settle.window_s - 1.0);
        let later = record(&mut state, &warm, 1000.0);
        // Cooled for longer than a settling window: released; then latched again.
        let cool = step(&plp, step(&plp, 0.0, 0.0).release_c(&plp) - 5.0, 100.0);
        record(&mut state, &cool, plp.settle.window_s + 10.0);
        assert!(!state.latched);
        let relatched = record(&mut state, &warm, 10.0);
        assert!(state.latched);
        (first_window, later, relatched)
    };
    let max_factor = PlpParams::default().settle.max_factor;
    assert!(max_factor > 1.0);
    assert_eq!(run(max_factor), (1.0, max_factor, max_factor));
    assert_eq!(run(1.0), (1.0, 1.0, 1.0));
}

/// While the load stays what it was at the latch and settling has not cut since, settling
/// raises the table further and faster (`load_held_max_factor`, `load_held_raise_span_k`);
/// once the load falls, a factor so raised is held where it is: neither cut nor raised beyond.
#[test]
fn settling_raises_further_and_faster_while_the_load_is_held() {
    let below_k = 6.0;
    let settled = |load_held_share: f64| {
        let plp = PlpParams { settle: SettleParams { load_held_share, ..SettleParams::default() }, ..PlpParams::default() };
        let mut state = new_state(&plp);
        // Latched at the activation temperature, then 6 K below the target for a window.
        state.record(&step(&plp, plp.activation_c, 1000.0), &plp, DT);
        let mut record = |loss_w: f64, seconds: f64| {
            let at = step(&plp, plp.settling_target_c() - below_k, loss_w);
            for _ in 0..(seconds / DT).round() as usize {
                state.record(&at, &plp, DT);
            }
            state.settle_factor
        };
        let first_window = record(1000.0, plp.settle.window_s - 1.0);
        let raised = record(1000.0, 101.0);
        let load_fallen = record(100.0, 200.0);
        let later = record(100.0, 600.0);
        let long_held = record(1000.0, 2000.0);
        (plp.settle, first_window, raised, load_fallen, later, long_held)
    };
    let (settle, first_window, raised, load_fallen, later, _) = settled(SettleParams::default().load_held_share);
    assert_eq!(first_window, 1.0);
    assert!(settle.load_held_raise_span_k > below_k && settle.raise_span_k < below_k);
    // 100 s at `rate_up` x the whole 6 K, where `raise_span_k` would count 2 K (give or take
    // the second in which the latch's own step leaves the window).
    let expected = 1.0 + settle.rate_up * below_k * 100.0;
    assert!((raised - expected).abs() < settle.rate_up * below_k, "{raised} against {expected}");
    assert!(raised > settle.max_factor);
    assert!(load_fallen >= raised && load_fallen < settle.load_held_max_factor);
    assert_eq!(later, load_fallen, "held once the load has fallen");
    let (_, _, _, _, _, long_held) = settled(SettleParams::default().load_held_share);
    assert_eq!(long_held, settle.load_held_max_factor);
    // A phase in which settling has cut raises as without the held load: at most to
    // `max_factor`, the load held or not.
    let plp = PlpParams::default();
    let mut state = new_state(&plp);
    state.record(&step(&plp, plp.activation_c, 1000.0), &plp, DT);
    state.record(&step(&plp, plp.settling_target_c() + 0.1, 1000.0), &plp, DT);
    assert!(state.settle_factor < 1.0);
    for _ in 0..((settle.window_s + 1000.0) / DT).round() as usize {
        state.record(&step(&plp, plp.settling_target_c() - below_k, 1000.0), &plp, DT);
    }
    assert_eq!(state.settle_factor, settle.max_factor);
    // Never held: the plain raise, up to `max_factor`.
    let (settle, _, raised, _, later, long_held) = settled(0.0);
    assert!((raised - (1.0 + settle.rate_up * settle.raise_span_k * 100.0)).abs() < settle.rate_up * below_k);
    assert!(later <= settle.max_factor && long_held == settle.max_factor);
}

/// Settling raises the table in proportion to how far the window's peak lies below its
/// target, counting at most `raise_span_k` of it: a peak 10 K below raises as one 2 K
/// below with a span of 2 K, five times slower than without a limit.
#[test]
fn settlings_raise_counts_at_most_its_span_below_the_target() {
    let raise_over = |raise_span_k: f64, below_k: f64| {
        let settle = SettleParams { raise_span_k, max_factor: 2.0, ..SettleParams::default() };
        let plp = PlpParams { settle, ..PlpParams::default() };
        let mut state = new_state(&plp);
        state.latched = true;
        state.settle_factor = 0.8;
        let cool = step(&plp, plp.settling_target_c() - below_k, 1000.0);
        for _ in 0..100 {
            state.record(&cool, &plp, DT);
        }
        state.settle_factor - 0.8
    };
    let rate_up = SettleParams::default().rate_up;
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    // 10 s at `rate_up` per K and s.
    assert!(close(raise_over(1000.0, 10.0), rate_up * 10.0 * 10.0));
    assert!(close(raise_over(2.0, 10.0), rate_up * 2.0 * 10.0));
    assert!(close(raise_over(2.0, 1.0), rate_up * 1.0 * 10.0), "within the span as before");
    assert_eq!(raise_over(0.0, 10.0), 0.0, "a span of 0 never raises");
}

/// A raise that leads into another cut slows the later raises by `raise_slowdown`; a cut
/// with no raise before it leaves the rate, and a cool moment restores it.
#[test]
fn a_raise_that_led_into_a_cut_slows_the_next_raises_until_a_cool_moment() {
    let plp = PlpParams::default();
    let settle = &plp.settle;
    assert!(settle.raise_slowdown < 1.0);
    let target_c = plp.settling_target_c();
    let mut state = new_state(&plp);
    (state.latched, state.latched_s, state.settle_factor) = (true, settle.window_s, 0.9);
    // The factor's change over `seconds` at this estimate, which the window's peak follows
    // (a peak settling's span below the target raises at `rate_up` x span).
    let mut change = |temperature_c: f64, seconds: f64| {
        let before = state.settle_factor;
        for _ in 0..(seconds / DT).round() as usize {
            state.record(&step(&plp, temperature_c, 1000.0), &plp, DT);
        }
        (state.settle_factor - before, state.raise_share)
    };
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    let (cut, share) = change(target_c + 1.0, 1.0);
    assert!(close(cut, -settle.rate_down) && share == 1.0, "a first cut, no raise before it: {share}");
    // A cool stretch long enough for the window's peak to leave the hot moment behind.
    let (raised, share) = change(target_c - 5.0, settle.window_s + 100.0);
    assert!(raised > 0.0 && share == 1.0);
    change(target_c + 1.0, 1.0);
    let (_, share) = change(target_c - 5.0, settle.window_s);
    assert_eq!(share, settle.raise_slowdown, "the raise led into this cut");
    let (raised_slower, _) = change(target_c - 5.0, 100.0);
    assert!(close(raised_slower, settle.rate_up * settle.raise_slowdown * settle.raise_span_k * 100.0), "{raised_slower}");
    // The cut after that raise slows it again; the next, with nothing raised between them
    // (the window's peak above the target), does not.
    change(target_c + 1.0, 1.0);
    change(target_c - 0.5, 1.0);
    let (_, share) = change(target_c + 1.0, 1.0);
    assert_eq!(share, settle.raise_slowdown * settle.raise_slowdown, "slowed by the first of the two cuts alone");
    let (_, share) = change(target_c - settle.raise_restore_cool_k - 1.0, 1.0);
    assert_eq!(share, 1.0, "a cool moment restores the rate");
    let mut refused = new_state(&plp);
    for share in [f64::NAN, -0.5, 1.5] {
        refused.raise_share = share;
        assert!(refused.validate(&plp).is_err(), "share {share}");
    }
}

/// Settling raises on the margin the slow nodes' warming leaves under the target: a pending
/// rise slows the raise and one as large as the margin holds the table; a cooling stator does
/// not hasten it, and within a settling window of a cool moment the pending rise is not
/// counted (the table's recovery after a cool phase).
#[test]
fn a_raise_counts_the_rise_the_slow_nodes_still_bring_but_not_after_a_cool_moment() {
    let plp = PlpParams::default();
    let settle = &plp.settle;
    let target_c = plp.settling_target_c();
    // Latched for two windows, `warm_s` since a cool moment, the estimate 1 K below the
    // target for 100 s with this pending rise: the factor's change.
    let raise = |pending_rise_k: f64, warm_s: f64, cool_first: bool| {
        let mut state = new_state(&plp);
        (state.latched, state.latched_s, state.settle_factor, state.warm_s) = (true, 2.0 * settle.window_s, 0.9, warm_s);
        if cool_first {
            state.record(&step(&plp, target_c - settle.raise_restore_cool_k - 1.0, 1000.0), &plp, DT);
        }
        let before = state.settle_factor;
        let warm = ComponentStep { pending_rise_k, ..step(&plp, target_c - 1.0, 1000.0) };
        for _ in 0..1000 {
            state.record(&warm, &plp, DT);
        }
        state.settle_factor - before
    };
    let full = settle.rate_up * 1.0 * 100.0;
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    let warm_s = settle.window_s;
    assert!(close(raise(0.0, warm_s, false), full));
    assert!(close(raise(0.6, warm_s, false), 0.4 * full), "{}", raise(0.6, warm_s, false));
    assert_eq!(raise(1.5, warm_s, false), 0.0);
    assert!(close(raise(-3.0, warm_s, false), full), "a cooling stator");
    assert!(close(raise(1.5, warm_s, true), full), "a cool moment just before");
    assert!(close(raise(1.5, 0.0, false), full), "a latch just begun");
    let mut refused = new_state(&plp);
    refused.warm_s = f64::NAN;
    assert!(refused.validate(&plp).is_err());
}

/// The step that latches starts the held load ratio at the lowest the windows' ratio
/// read over the settling window before it, at most its `hold_start_share` of the band
/// below the ratio of the instant; after it the hold goes on as before.
#[test]
fn the_latch_starts_the_held_load_ratio_at_the_windows_lowest_within_its_share_of_the_band() {
    // Bursts, then `low_s` at 150 W and 30 s of bursts again, below the activation
    // temperature; then the latching step with this share: (the held ratio, the windows'
    // ratio before the latch, their lowest), and the held ratio 10 s later.
    let run = |plp: &PlpParams, low_s: f64, share: f64| {
        let mut state = new_state(plp);
        let mut lowest = f64::INFINITY;
        let mut record = |state: &mut ComponentState, loss_w: Option<f64>, steps: usize| {
            for i in 0..steps {
                let loss = loss_w.unwrap_or(if (i / 50) % 2 == 0 { 5000.0 } else { 500.0 });
                state.record(&step(plp, plp.activation_c - 1.0, loss), plp, DT);
                lowest = lowest.min(state.load_ratio_of_windows(plp));
            }
        };
        record(&mut state, None, 1200);
        record(&mut state, Some(150.0), (low_s / DT) as usize);
        record(&mut state, None, 300);
        assert!(!state.latched);
        let before_latch = state.load_ratio_of_windows(plp);
        state.record(&ComponentStep { hold_start_share: share, ..step(plp, plp.activation_c, 5000.0) }, plp, DT);
        assert!(state.latched);
        let at_latch = (state.load_ratio(), before_latch, lowest);
        record_bursts(&mut state, plp, plp.activation_c, 100);
        (at_latch, state.load_ratio())
    };
    let plp = PlpParams::default();
    let bottom = (-plp.hold_band).exp();
    // Bursts alone: the ratio swings less than the band, so its lowest is the start.
    let ((start, windows, _), later) = run(&plp, 0.0, 0.0);
    assert_eq!(start, windows, "share 0: at the windows' ratio");
    assert_eq!(later, start);
    let ((start, windows, lowest), later) = run(&plp, 0.0, 1.0);
    assert!(windows * bottom < lowest && lowest < windows, "{lowest} against {windows}");
    assert_eq!(start, lowest, "share 1: the lowest of the window");
    assert_eq!(later, start);
    // A low phase in the window (the paper's ratio, which dips there): the band bounds it.
    let paper = PlpParams { slow_mean_share: 0.0, ..plp.clone() };
    let ((start, windows, lowest), _) = run(&paper, 60.0, 1.0);
    assert!(lowest < windows * bottom, "{lowest} against {windows}");
    assert!((start - windows * bottom).abs() < 1e-12, "share 1: the band's bottom, {start} against {windows}");
    let ((start, windows, _), _) = run(&paper, 60.0, 0.5);
    assert!((start - windows * (-0.5 * plp.hold_band).exp()).abs() < 1e-12);
}

/// A low phase longer than the long window, after bursts: the windows' ratio dips there
/// (the short window's maximum carries the last burst while the mean falls), a hold lowered
/// at every step (`hold_reads_at_load = false`, session 13's) keeps the dip, and read at
/// load (the default) the held ratio stays where the bursts left it.
#[test]
fn a_long_low_phase_lowers_the_held_load_ratio_unless_it_is_read_at_load() {
    let run = |reads_at_load: bool| {
        // The paper's ratio, whose dip this is (the slow mean keeps most of it away, below).
        let plp = PlpParams { hold_reads_at_load: reads_at_load, slow_mean_share: 0.0, ..PlpParams::default() };
        let mut state = new_state(&plp);
        // At the activation temperature the latch stays set. 120 s of bursts, then 60 s
        // at 150 W.
        record_bursts(&mut state, &plp, plp.activation_c, 1200);
        let after_bursts = state.load_ratio();
        let mut lowest_windows_ratio = f64::INFINITY;
        for _ in 0..600 {
            state.record(&step(&plp, plp.activation_c, 150.0), &plp, DT);
            lowest_windows_ratio = lowest_windows_ratio.min(state.windows.load_ratio());
        }
        (after_bursts, state.load_ratio(), lowest_windows_ratio)
    };
    let band = (-PlpParams::default().hold_band).exp();
    let (bursts, held, lowest) = run(false);
    assert!(lowest < 0.5 * bursts, "the windows' ratio dips: {lowest} against {bursts}");
    assert!((held - lowest / band).abs() < 1e-9, "a hold lowered at every step keeps the dip: {held}, {lowest}");
    let (bursts, held, _) = run(true);
    assert_eq!(held, bursts, "read at load, the held ratio stays");
}

/// Bursts after a cool phase longer than the long window: the paper's ratio reads the
/// bursts alone, the blended one remembers, through the stator's time constant, the cool
/// phase the stator has seen (a lower ratio, a larger amplitude). And after the bursts,
/// through a long low phase, the paper's ratio dips to the artefact of the stale maximum
/// while the blended one stays above it.
#[test]
fn the_load_ratio_remembers_a_cool_phase_through_the_stators_time_constant() {
    let stator_s = ThermalParams::default().stator_time_constant_s();
    assert!((stator_s - 131.6).abs() < 0.1, "{stator_s}");
    let plp = PlpParams::default();
    assert!(plp.slow_mean_share > 0.0);
    let mut state = new_state(&plp);
    let cool = step(&plp, 100.0, 150.0);
    for _ in 0..1200 {
        state.record(&cool, &plp, DT);
    }
    record_bursts(&mut state, &plp, 100.0, 900);
    let (paper, blended) = (state.windows.load_ratio(), state.load_ratio_of_windows(&plp));
    assert!(blended < 0.9 * paper, "after a cool phase: blended {blended}, paper's {paper}");
    let (mut lowest_paper, mut lowest_blended) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..700 {
        state.record(&cool, &plp, DT);
        lowest_paper = lowest_paper.min(state.windows.load_ratio());
        lowest_blended = lowest_blended.min(state.load_ratio_of_windows(&plp));
    }
    assert!(lowest_blended > 1.5 * lowest_paper, "through a low phase: blended {lowest_blended}, paper's {lowest_paper}");
    let paper_only = PlpParams { slow_mean_share: 0.0, ..plp.clone() };
    assert_eq!(state.load_ratio_of_windows(&paper_only), state.windows.load_ratio());
}
