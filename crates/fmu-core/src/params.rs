//! Every parameter of the method in one serde-loadable tree.
//!
//! Each parameter is declared once, in `parameter_groups!` below: its field, its default
//! (the one place the paper's values live), its unit, range and description (the
//! parameter table, `PARAMETER_INFO`, that validation and the FMUs' variables come from). A
//! user file (TOML or JSON) overrides any subset of the defaults. Units are SI unless a
//! field name says otherwise (`_rpm`, `_c` for degC, `_kmh`).

use serde::{Deserialize, Serialize};

/// Unit and meaning of every leaf of [`Params`], by its dotted path: what a user interface
/// (an FMU's variable table, a file's documentation) shows.
#[derive(Debug, Clone, Copy)]
pub struct ParamInfo {
    pub path: &'static str,
    /// "1" for dimensionless; "degC", "rpm" and "km/h" where the field name says so ("K"
    /// for a temperature difference, also one named `_c`: it takes no offset).
    pub unit: &'static str,
    /// The physical range, in `unit` (the FMUs declare it as min and max): a value outside
    /// it is refused naming the field. It also bounds the work a value can size.
    pub min: f64,
    pub max: f64,
    pub description: &'static str,
}

/// Declares the parameter structs, each field once: `pub name: type = default => (unit,
/// min, max, description);` for a leaf, `pub name: type = default;` for a struct of
/// parameters; each struct names its dotted path (`at "plp.settle"`). Generates the struct
/// (serde: every field optional, unknown fields refused), its `Default` and its fields'
/// entries of the parameter table. The table is a constant (no heap: a library its importer
/// unloads leaves nothing behind).
macro_rules! parameter_groups {
    ($(
        $(#[$meta:meta])*
        pub struct $name:ident at $prefix:literal {
            $(
                $(#[$field_meta:meta])*
                pub $field:ident : $ty:ty = $default:expr $(=> ($unit:literal, $min:literal, $max:literal, $description:literal))?;
            )*
        }
    )*) => {
        $(
            $(#[$meta])*
            #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
            #[serde(default, deny_unknown_fields)]
            pub struct $name {
                $($(#[$field_meta])* pub $field: $ty,)*
            }

            impl Default for $name {
                fn default() -> Self {
                    Self { $($field: $default,)* }
                }
            }

            impl $name {
                /// This struct's fields in the parameter table, in their order.
                const ENTRIES: &'static [Entry] =
                    &[$(parameter_groups!(@entry $prefix, $field, $ty $(, ($unit, $min, $max, $description))?)),*];
            }
        )*
    };
    (@entry $prefix:literal, $field:ident, $ty:ty, ($unit:literal, $min:literal, $max:literal, $description:literal)) => {
        Entry::Leaf(ParamInfo {
            path: concat!($prefix, ".", stringify!($field)),
            unit: $unit,
            min: $min,
            max: $max,
            description: $description,
        })
    };
    (@entry $prefix:literal, $field:ident, $ty:ty) => {
        Entry::Group(<$ty>::ENTRIES)
    };
}

/// A field of a parameter struct: a leaf, or a struct of parameters.
enum Entry {
    Leaf(ParamInfo),
    Group(&'static [Entry]),
}

parameter_groups! {
    /// Vehicle and driving-resistance parameters (paper 2.1/2.2).
    pub struct VehicleParams at "vehicle" {
        /// Vehicle mass \[kg\].
        pub mass: f64 = 1250.0 => ("kg", 1.0, 100000.0, "Vehicle mass");
        /// Rotating-mass factor \[-\]: m_eff = factor * mass.
        pub rotating_mass_factor: f64 = 1.05 => ("1", 1.0, 3.0, "Rotating-mass factor (m_eff = factor * mass)");
        /// Drag coefficient times frontal area \[m^2\].
        pub cd_a: f64 = 0.62 => ("m2", 0.0, 20.0, "Drag coefficient times frontal area");
        /// Air density \[kg/m^3\].
        pub air_density: f64 = 1.2 => ("kg/m3", 0.0, 10.0, "Air density");
        /// Rolling-resistance coefficient \[-\].
        pub rolling_resistance: f64 = 0.012 => ("1", 0.0, 1.0, "Rolling-resistance coefficient");
        /// Wheel radius \[m\].
        pub wheel_radius: f64 = 0.33 => ("m", 0.05, 5.0, "Wheel radius");
        /// Top speed \[km/h\]: the single gear maps the motor's maximum speed to it.
        pub top_speed_kmh: f64 = 200.0 => ("km/h", 1.0, 1000.0, "Top speed; the single gear maps the motor's maximum speed to it");
        /// Gearbox efficiency \[-\] (divides when motoring, multiplies when regenerating).
        pub gearbox_efficiency: f64 = 0.96 => ("1", 0.01, 1.0, "Gearbox efficiency (divides when motoring, multiplies when regenerating)");
        /// Gravitational acceleration \[m/s^2\].
        pub gravity: f64 = 9.81 => ("m/s2", 0.1, 100.0, "Gravitational acceleration");
    }

    /// The quasi-steady-state lap of a far more powerful car that gives v_des(s) (paper 2.2).
    pub struct ProfileParams at "profile" {
        /// Grid spacing of the profile \[m\] (adjusted so the lap holds a whole number of cells).
        pub grid_m: f64 = 0.5 => ("m", 0.01, 100.0, "Grid spacing of the desired-speed profile");
        /// Tyre friction coefficient \[-\] for the cornering limit sqrt(mu*g/|kappa|).
        pub friction: f64 = 1.3 => ("1", 0.01, 10.0, "Tyre friction coefficient of the profile car");
        /// Speed cap \[km/h\].
        pub max_speed_kmh: f64 = 200.0 => ("km/h", 1.0, 1000.0, "Speed cap of the profile car");
        /// Acceleration cap \[m/s^2\].
        pub max_acceleration: f64 = 8.0 => ("m/s2", 0.01, 100.0, "Acceleration cap of the profile car");
        /// Power of the profile car \[W\]: a <= power / (m_eff * v).
        pub power: f64 = 600e3 => ("W", 1.0, 100000000.0, "Power of the profile car");
        /// Braking deceleration \[m/s^2\].
        pub max_deceleration: f64 = 12.0 => ("m/s2", 0.01, 100.0, "Braking deceleration of the profile car");
    }

    /// Electric motor: torque envelope and loss model.
    pub struct MotorParams at "motor" {
        /// Maximum power \[W\].
        pub max_power: f64 = 206e3 => ("W", 1.0, 100000000.0, "Maximum motor power");
        /// Maximum torque \[N*m\].
        pub max_torque: f64 = 250.0 => ("N.m", 0.01, 100000.0, "Maximum motor torque");
        /// Maximum speed \[rpm\].
        pub max_speed_rpm: f64 = 15_000.0 => ("rpm", 10.0, 1000000.0, "Maximum motor speed");
        /// Torque constant \[N*m/A\] (q-axis rms current).
        pub torque_constant: f64 = 0.625 => ("N.m/A", 0.0001, 100.0, "Torque constant (q-axis rms current)");
        /// Phase resistance at 20 degC \[Ohm\].
        pub resistance_20c: f64 = 16.5e-3 => ("Ohm", 1e-07, 100.0, "Phase resistance at 20 degC");
        /// Temperature coefficient of copper \[1/K\].
        pub copper_temp_coefficient: f64 = 0.00393 => ("1/K", 0.0, 0.01, "Temperature coefficient of the copper resistance");
        /// Field-weakening d-current at maximum speed \[A rms\].
        pub field_weakening_current: f64 = 160.0 => ("A", 0.0, 100000.0, "Field-weakening d-current at maximum speed (rms)");
        /// Share of the copper loss in the end windings \[-\]; the rest is slot copper.
        pub end_winding_share: f64 = 0.4 => ("1", 0.01, 1.0, "Share of the copper loss in the end windings (some, or the end-winding limit means nothing)");
        /// Iron loss coefficient, linear in x = n/n_max \[W\].
        pub iron_loss_linear: f64 = 1200.0 => ("W", 0.0, 10000000.0, "Iron loss coefficient, linear in n/n_max");
        /// Iron loss coefficient, quadratic in x \[W\].
        pub iron_loss_quadratic: f64 = 2300.0 => ("W", 0.0, 10000000.0, "Iron loss coefficient, quadratic in n/n_max");
        /// Share of the iron loss in the stator \[-\] (the paper's f_fe); the rest is rotor.
        pub iron_stator_share: f64 = 0.85 => ("1", 0.0, 1.0, "Share of the iron loss in the stator (f_fe)");
        /// Magnet loss at maximum speed and full torque \[W\].
        pub magnet_loss: f64 = 200.0 => ("W", 0.0, 10000000.0, "Magnet loss at maximum speed and full torque");
    }

    /// The 4-node lumped-parameter thermal network (paper 2.3, Fig. 3).
    pub struct ThermalParams at "thermal" {
        /// End-winding heat capacity C2 \[J/K\].
        pub c2: f64 = 1633.0 => ("J/K", 0.001, 1000000000.0, "Heat capacity of the end windings (C2)");
        /// Stator iron + slot copper heat capacity C3 \[J/K\].
        pub c3: f64 = 11978.0 => ("J/K", 0.001, 1000000000.0, "Heat capacity of stator iron and slot copper (C3)");
        /// Rotor + magnets heat capacity C4 \[J/K\].
        pub c4: f64 = 7623.0 => ("J/K", 0.001, 1000000000.0, "Heat capacity of rotor and magnets (C4)");
        /// End windings to coolant \[K/W\].
        pub r12: f64 = 0.08 => ("K/W", 1e-06, 1000.0, "Thermal resistance end windings to coolant");
        /// Stator to coolant \[K/W\].
        pub r13: f64 = 0.012 => ("K/W", 1e-06, 1000.0, "Thermal resistance stator to coolant");
        /// End windings to stator \[K/W\].
        pub r23: f64 = 0.05 => ("K/W", 1e-06, 1000.0, "Thermal resistance end windings to stator");
        /// Air gap (stator to rotor) at 0 rpm \[K/W\].
        pub r34_low: f64 = 0.08 => ("K/W", 1e-06, 1000.0, "Air-gap resistance at 0 rpm");
        /// Air gap at maximum speed \[K/W\].
        pub r34_high: f64 = 0.03 => ("K/W", 1e-06, 1000.0, "Air-gap resistance at maximum speed");
    }

    /// Basic linear temperature derating (paper 3.1, Fig. 5); also the PLP's last resort.
    pub struct BasicParams at "basic" {
        /// End-winding temperature where the torque starts to fall \[degC\].
        pub start_c: f64 = 176.0 => ("degC", -50.0, 1000.0, "Basic derating: end-winding temperature where the torque starts to fall");
        /// End-winding temperature where the torque reaches zero \[degC\].
        pub end_c: f64 = 180.0 => ("degC", -50.0, 1000.0, "Basic derating: end-winding temperature where the torque reaches zero");
    }

    /// Power-loss-prediction derating (paper 3.3).
    pub struct PlpParams at "plp" {
        /// Critical end-winding temperature the table is made for \[degC\].
        pub critical_c: f64 = 180.0 => ("degC", 0.0, 1000.0, "Critical end-winding temperature the endurable-loss table is made for");
        /// PLP becomes active (latched) when the end windings reach this \[degC\].
        pub activation_c: f64 = 176.0 => ("degC", -50.0, 1000.0, "PLP becomes active (latched) at this end-winding temperature");
        /// Long floating window dt_fl \[s\].
        pub window_long_s: f64 = 60.0 => ("s", 0.01, 100000.0, "Long floating window (dt_fl)");
        /// Short floating window dt_fl,s for the floating maximum \[s\].
        pub window_short_s: f64 = 10.0 => ("s", 0.01, 100000.0, "Short floating window of the floating maximum (dt_fl,s)");
        /// Negative power factor f_pv,gen \[-\].
        pub negative_power_factor: f64 = 0.3 => ("1", 0.0, 1.0, "Negative power factor f_pv,gen");
        /// The closed-loop last resort: a basic curve over these temperatures.
        pub last_resort: LastResortParams = LastResortParams::default();
        /// Speed grid of the endurable-loss table \[rpm\].
        pub table_speed_step_rpm: f64 = 250.0 => ("rpm", 1.0, 100000.0, "Speed grid of the endurable-loss table");
        /// Inlet-temperature grid of the table \[degC\]: first, last, step.
        pub table_inlet_min_c: f64 = 40.0 => ("degC", -50.0, 200.0, "Lowest inlet temperature of the table");
        pub table_inlet_max_c: f64 = 90.0 => ("degC", -50.0, 200.0, "Highest inlet temperature of the table");
        pub table_inlet_step_c: f64 = 5.0 => ("K", 0.1, 250.0, "Inlet-temperature grid spacing of the table (a difference)");
        /// A component's latch releases once its estimate has stayed this far below its
        /// activation temperature for a whole settling window (`settle.window_s`), so a cooled
        /// motor derates no more, and a lap's cool stretch does not drop the curve \[K\].
        pub release_hysteresis_k: f64 = 30.0 => ("K", 0.0, 1000.0, "A latch releases once the estimate has stayed this far below its activation temperature for a settling window");
        /// Once PLP derates, the load ratio and the heat mismatch it derates by are held: the
        /// mismatch moves only where its window's value leaves this relative band around it (a
        /// play), the load ratio only down, once its windows' value falls this far below it
        /// (PLP's own derating raises it), so a statistic that wobbles as bursts enter and
        /// leave its window does not move the torque curve (0: follow at once) \[-\].
        pub hold_band: f64 = 0.1 => ("1", 0.0, 1.0, "While latched: the heat mismatch held within this relative band, the load ratio held and only lowered once it falls this far below (0: both follow at once)");
        /// While latched, the held load ratio is lowered only at moments of load, a loss at
        /// least the mean the held ratio stands for (held ratio x the windows' mean of the
        /// maxima): through a phase of low loss longer than the long window
        /// the short window's maximum still carries the last burst, so the ratio reads far below
        /// the circuit's, and the hold would keep that for good (docs/controller.md, "A lap of
        /// long hot and cool phases"). On by default since session 14, measured on every
        /// grid; off is session 13's controller \[-\].
        pub hold_reads_at_load: bool = true => ("1", 0.0, 1.0, "While latched: lower the held load ratio only at moments of load, a loss of at least the held ratio times the mean of the maxima (off: at every step)");
        /// At the latch the held load ratio starts at the lowest the windows' ratio read over
        /// the settling window before it, but at most the share of `hold_band` the table's heat
        /// mismatch leaves unused below the ratio of the instant (all of the band for a plant
        /// as the model, none once the mismatch fills it): the latch comes at a lap's most
        /// loaded moment, near the top of the ratio's swing, and only on a plant the model
        /// knows does settling not have to undo a lower start (docs/controller.md, "Where the
        /// held load ratio starts"); off: at the windows' ratio (session 17's controller) \[-\].
        pub hold_start_lowered: bool = true => ("1", 0.0, 1.0, "At the latch, start the held load ratio at the windows' lowest over the settling window, at most the share of hold_band the table's heat mismatch leaves unused below the windows' ratio (off: at the windows' ratio)");
        /// Share of the loss's mean over the stator's time constant in the mean of the load
        /// ratio (eq. 5), the rest the long window's: the end windings follow the loss of the
        /// last minute, but a part of their rise comes through the stator, which has seen the
        /// circuit's longer run, a lap's cool phase too (docs/controller.md, "Why the load
        /// ratio remembers the cool phase"; 0: the paper's ratio) \[-\].
        pub slow_mean_share: f64 = 0.5 => ("1", 0.0, 1.0, "Share of the loss's mean over the stator's time constant in the load ratio's mean (0: the long window's alone, as in the paper)");
        /// Beside the table's steady state, PLP lets the end windings endure the loss that,
        /// held over this horizon from the estimated temperatures, brings them to the settling
        /// target: while the stator and the rotor are still cooler than at steady state (the
        /// first derating laps) that is more than the table, and it falls to the table as they
        /// warm \[s\] (0: the table alone, as in the paper).
        pub headroom_horizon_s: f64 = 90.0 => ("s", 0.0, 100000.0, "Horizon of the transient headroom over the table's endurable loss (0: the table alone)");
        /// Within the first settling window of a derating phase (`settle.window_s`), a moment
        /// at which the end windings' estimate lies `release_hysteresis_k` below the activation
        /// temperature restarts the held headroom from its prediction there: the latch's first
        /// prediction is made at the activation temperature, where the headroom is smallest,
        /// and a phase whose first cool-down goes as deep as a release would need holds no
        /// lesson from that moment (docs/controller.md, "A derating phase's first cool-down");
        /// off: held from the latch on (session 15's controller) \[-\].
        pub headroom_restarts_when_cooled: bool = true => ("1", 0.0, 1.0, "Within a derating phase's first settling window, restart the held headroom from its prediction while the end windings' estimate lies release_hysteresis_k below the activation temperature (off: held from the latch on)");
        /// The settling loop on the peak temperatures (beyond the paper).
        pub settle: SettleParams = SettleParams::default();
        /// The predictive guard (beyond the paper).
        pub guard: GuardParams = GuardParams::default();
        /// The rotor (magnets) as the second critical component (paper 3.3.1).
        pub rotor: RotorLimitParams = RotorLimitParams::default();
    }

    /// PLP's closed-loop last resort: a linear curve like basic's, over its own temperatures.
    pub struct LastResortParams at "plp.last_resort" {
        /// End-winding temperature where the torque starts to fall \[degC\].
        pub start_c: f64 = 179.0 => ("degC", -50.0, 1000.0, "Last resort: temperature where its closed-loop curve starts to fall");
        /// End-winding temperature where the torque reaches zero \[degC\].
        pub end_c: f64 = 180.0 => ("degC", -50.0, 1000.0, "Last resort: temperature where it reaches zero torque");
    }

    /// The settling loop: a slow factor on each endurable-loss table that moves the peak
    /// temperature of the long window toward a target below the critical one, so that the
    /// torque curve settles at a level the circuit and the stint can sustain.
    pub struct SettleParams at "plp.settle" {
        pub enabled: bool = true => ("1", 0.0, 1.0, "Settling loop on the peak temperatures on");
        /// The target peak lies this far below the critical temperature \[K\]; the estimated
        /// peak is aimed two standard deviations of the estimate lower still.
        pub margin_k: f64 = 2.0 => ("K", 0.0, 100.0, "Settling: the target peak lies this far below the critical temperature (the estimate's, two of its sigmas lower still)");
        /// Window of the peak temperature \[s\]: a lap or more, so the peak does not dip between
        /// a lap's hot sections.
        pub window_s: f64 = 200.0 => ("s", 0.01, 100000.0, "Settling: window of the peak temperature");
        /// Factor decrease per kelvin above the target and second [1/(K*s)].
        pub rate_down: f64 = 1e-2 => ("1/(K.s)", 0.0, 1.0, "Settling: factor decrease per kelvin above the target and second");
        /// Factor increase per kelvin below the target and second [1/(K*s)]: slower than the
        /// decrease, so the factor settles at a level the stint sustains instead of cycling.
        pub rate_up: f64 = 1e-4 => ("1/(K.s)", 0.0, 1.0, "Settling: factor increase per kelvin below the target and second");
        /// The raise counts the window's peak at most this far below its target \[K\]: after a
        /// deep cut the laps run cool because of the cut, and a raise in proportion to that
        /// overshot into the next cut, a cycle of laps (Silverstone at 90 degC on R12 x2 over
        /// 30 laps, 100 ms: laps of 165.8, 167.8 and 169.2 s over and over; session 23).
        /// 1000 limits nothing.
        pub raise_span_k: f64 = 2.0 => ("K", 0.0, 1000.0, "Settling: the raise counts the window's peak at most this far below its target (1000: no limit)");
        /// Each raise that led into another cut slows settling's later raises by this factor
        /// \[-\]: on a circuit that loads the motor alike lap after lap a raise only leads into
        /// the next cut, and every cut and raise moves the curve (Spielberg at 90 degC, R12 x2,
        /// 10 laps, 100 ms: a raise from 0.727 to 0.802 over 450 s and a cut back to 0.751
        /// gave a fifth of PLP's fluctuation number; session 31). 1: never slowed.
        pub raise_slowdown: f64 = 0.5 => ("1", 0.0, 1.0, "Settling: each raise that led into another cut slows the later raises by this factor (1: never slowed)");
        /// The raise is back at its full rate once the estimate lies this far below the target
        /// \[K\]: a cool phase (the stress circuit's sweeper cools the end windings some 40 K a
        /// lap) after which the table must come back, where Spielberg's laps stay within 20 K.
        pub raise_restore_cool_k: f64 = 25.0 => ("K", 0.0, 1000.0, "Settling: the raise is back at its full rate once the estimate lies this far below the target");
        /// The raise counts the window's peak higher by what the slow nodes' warming still
        /// brings the end windings: the stator estimate's rate of rise (over the settling
        /// window) times this horizon, times the share of a stator rise the end windings
        /// follow in the model, R12 / (R12 + R23) \[s\]. A table raised on margin that the
        /// stator's warming takes away only leads into the next cut (Spielberg at 90 degC, R12
        /// x2, 10 laps, 100 ms: raised 0.727 -> 0.802 while the rotor warmed 79 -> 145 degC,
        /// then cut back; session 32). Not counted within a settling window of a cool moment
        /// (`raise_restore_cool_k`), where the raise is the table's recovery. 0: not counted.
        pub drift_horizon_s: f64 = 300.0 => ("s", 0.0, 100000.0, "Settling: the raise counts the peak higher by the stator's rate of rise times this horizon, times the end windings' share of it (0: not counted)");
        /// Lower bound of the factor \[-\].
        pub min_factor: f64 = 0.5 => ("1", 0.01, 1.0, "Settling: lower bound of the factor");
        /// Upper bound of the factor \[-\]: above 1 settling may raise the table where the
        /// plant endures more than the model's steady state credits it with (paper 3.3.5: the
        /// learning factor alters the tables "slightly", either way).
        pub max_factor: f64 = 1.02 => ("1", 1.0, 2.0, "Settling: upper bound of the factor (1: never above the table as generated)");
        /// The load counts as held while the loss's slow mean (over the stator's time
        /// constant) stays at least this share of its value at the latch and settling has not
        /// cut since the latch \[-\]: a plant that stays cool under a load that has not fallen,
        /// on a table never found too optimistic, says the table is pessimistic, not that the
        /// circuit has turned cool, and there settling raises further and faster
        /// (`load_held_max_factor`, `load_held_raise_span_k`). Once the load is no longer held,
        /// a factor so raised is held, not cut. (random-2027 at 84 degC, R12 x1.2, C2 x0.78,
        /// 30 laps: the latched table kept the end windings 12 K below settling's target at
        /// 1.02 and 8 K at 1.2, and PLP lost 97 ms a lap to basic; session 34.) 0: never held.
        pub load_held_share: f64 = 0.75 => ("1", 0.0, 1.0, "Settling: the load counts as held while the loss's slow mean stays at least this share of its value at the latch and settling has not cut since (0: never)");
        /// While the load is held, the raise counts the window's peak at most this far below
        /// its target \[K\] (`raise_span_k` otherwise).
        pub load_held_raise_span_k: f64 = 10.0 => ("K", 0.0, 1000.0, "Settling: while the load is held, the raise counts the window's peak at most this far below its target");
        /// While the load is held, the upper bound of the factor \[-\] (`max_factor` otherwise).
        pub load_held_max_factor: f64 = 1.2 => ("1", 1.0, 2.0, "Settling: while the load is held, the upper bound of the factor");
    }

    /// The predictive guard: the controller's own thermal model, started from the estimated
    /// temperatures with the estimated heat mismatch, is run forward over a short horizon at
    /// constant torque; the torque is capped so that the prediction stays below the critical
    /// temperature by a margin.
    pub struct GuardParams at "plp.guard" {
        pub enabled: bool = true => ("1", 0.0, 1.0, "Predictive guard on");
        /// Prediction horizon for the end windings \[s\].
        pub horizon_s: f64 = 2.0 => ("s", 0.001, 3600.0, "Guard: prediction horizon for the end windings");
        /// Prediction horizon for the rotor, a slower node \[s\].
        pub rotor_horizon_s: f64 = 60.0 => ("s", 0.001, 3600.0, "Guard: prediction horizon for the rotor");
        /// A component's guard runs once it is this close to its critical temperature \[K\]
        /// (farther away its predictions are not worth their cost).
        pub band_k: f64 = 15.0 => ("K", 0.0, 1000.0, "Guard: a component's guard runs this close to its critical temperature");
        /// The prediction stays this far below the critical temperature \[K\].
        pub margin_k: f64 = 0.5 => ("K", 0.0, 100.0, "Guard: the prediction stays this far below the critical temperature");
        /// While the rotor is near its limit, its cap, held as a share of the envelope,
        /// follows the guard's prediction down at once and up at most this fast [1/s] (0: the
        /// prediction of the moment; docs/controller.md, "A held rotor cap").
        pub rotor_rise_per_s: f64 = 3e-4 => ("1/s", 0.0, 1.0, "Guard: near the rotor's limit its cap, a share of the envelope, rises at most this fast (0: not held)");
        /// The rotor's cap is held only while the rotor's estimate stays within this of the
        /// guard's limit \[K\]: near it the rotor hardly moves and a steady cap is what it
        /// takes; cooler, the prediction of the moment is what the car may use. Wider is calmer
        /// where the rotor decides a stint at a moderate limit and slower where it binds hard
        /// (5 K: 1.9x instead of 1.1x calmer than basic on the full-load oval at a 140 degC
        /// limit, 2.7 s a lap slower on the handling circuit at 120 degC; docs/controller.md).
        pub rotor_hold_band_k: f64 = 2.0 => ("K", 0.0, 100.0, "Guard: the rotor's cap is held while its estimate is within this of the guard's limit");
    }

    /// The rotor's critical temperature and when PLP starts to derate for it.
    pub struct RotorLimitParams at "plp.rotor" {
        /// Critical rotor (magnet) temperature \[degC\].
        pub critical_c: f64 = 160.0 => ("degC", 0.0, 1000.0, "Critical rotor (magnet) temperature");
        /// PLP derates for the rotor (latched) from this rotor temperature \[degC\].
        pub activation_c: f64 = 156.0 => ("degC", -50.0, 1000.0, "PLP derates for the rotor from this rotor temperature");
        /// From its activation on, PLP derates for the rotor as for the end windings: floating
        /// windows of the rotor's heating, a load ratio, the endurable rise (off: the guard and
        /// the last resort alone hold the rotor; docs/controller.md, "The rotor's part").
        pub derates_by_load: bool = true => ("1", 0.0, 1.0, "From the rotor's activation temperature, PLP derates for it by floating windows of its heating and a load ratio (off: its guard and last resort alone)");
        /// The rotor has no sensor: its limits (PLP's guard, part and last resort, basic's
        /// curve) keep this many standard deviations of its estimate in reserve below the
        /// critical temperature (docs/controller.md, "Why both limits are hard").
        pub estimate_sigmas: f64 = 2.0 => ("1", 0.0, 10.0, "The rotor's limits keep this many standard deviations of its estimate (it has no sensor) in reserve");
    }

    /// The end-winding temperature sensor: what the plant reports (MotorThermal) and what the
    /// controller knows of its sensor (its lag and noise, to weigh the readings). The defaults
    /// are the paper's idealisation: the model's end-winding temperature is the sensor.
    pub struct SensorParams at "sensor" {
        /// Time constant of the sensor's first-order lag \[s\] (0: no lag).
        pub time_constant_s: f64 = 0.0 => ("s", 0.0, 3600.0, "End-winding sensor: time constant of its first-order lag (0: none)");
        /// Standard deviation of the Gaussian noise on each reading \[K\] (0: none).
        pub noise_k: f64 = 0.0 => ("K", 0.0, 100.0, "End-winding sensor: standard deviation of its Gaussian noise (0: none)");
        /// Seed of the noise: the same seed gives the same readings run to run.
        pub seed: u32 = 1 => ("1", 0.0, 2147483647.0, "End-winding sensor: seed of its noise (same seed, same readings)");
    }

    /// The controller's state estimator: its own thermal model run on its own loss model
    /// (torque, speed, estimated copper temperatures), corrected by the end-winding sensor
    /// through a Kalman filter whose state also holds the sensor's lag and the heat the plant
    /// has beyond the model (the one estimate of the plant-model mismatch).
    pub struct EstimatorParams at "estimator" {
        /// Learn the heat mismatch (the paper's learning factor, 3.3.5, as a heat flow).
        pub learn_mismatch: bool = true => ("1", 0.0, 1.0, "Estimator: learn the heat the plant has beyond the model (paper 3.3.5's learning)");
        /// Random-walk intensity of the heat mismatch \[W^2/s\]: how fast it may drift.
        pub mismatch_drift: f64 = 2000.0 => ("W2/s", 0.0, 1e12, "Estimator: random-walk intensity of the heat mismatch");
        /// Learn the end windings' heat capacity error (a plant warming faster or slower than
        /// the model at the same heat), so that the heat mismatch is heat only.
        pub learn_capacity: bool = true => ("1", 0.0, 1.0, "Estimator: learn the error of the end windings' heat capacity");
        /// Prior standard deviation of the relative capacity error \[-\].
        pub capacity_sigma: f64 = 0.3 => ("1", 0.0, 10.0, "Estimator: prior standard deviation of the relative end-winding capacity error");
        /// Random-walk intensity of the relative capacity error \[1/s\].
        pub capacity_drift: f64 = 1e-6 => ("1/s", 0.0, 1.0, "Estimator: random-walk intensity of the relative end-winding capacity error");
        /// Random-walk intensity of each node temperature: the model's own error \[K^2/s\].
        pub model_drift: f64 = 1e-4 => ("K2/s", 1e-12, 1e6, "Estimator: random-walk intensity of each node temperature (model error)");
        /// The motor has a rotor temperature sensor: the `rotor_temperature` input corrects the
        /// estimate (off: the rotor is estimated only, as in production cars).
        pub measured_rotor: bool = false => ("1", 0.0, 1.0, "Estimator: the rotor_temperature input is a real sensor and corrects the estimate");
        /// The motor's end-winding and rotor losses are measured: the `end_winding_loss` and
        /// `rotor_loss` inputs replace the loss model's (off: the loss model's).
        pub measured_losses: bool = false => ("1", 0.0, 1.0, "Estimator: the end_winding_loss and rotor_loss inputs are measured and replace the loss model");
    }

    /// Simulation set-up.
    pub struct SimParams at "sim" {
        /// Time step \[s\].
        pub dt: f64 = 0.01 => ("s", 0.0001, 10.0, "Time step");
        /// Laps to drive.
        pub laps: u32 = 5 => ("1", 1.0, 1000.0, "Laps to drive");
        /// Coolant inlet temperature \[degC\].
        pub coolant_inlet_c: f64 = 65.0 => ("degC", -50.0, 200.0, "Coolant inlet temperature");
        /// Initial temperature of every node \[degC\].
        pub initial_temp_c: f64 = 65.0 => ("degC", -50.0, 300.0, "Initial temperature of every node");
        /// Speed bin width of the fluctuation number \[rpm\].
        pub fluctuation_bin_rpm: f64 = 50.0 => ("rpm", 0.1, 100000.0, "Speed bin width of the fluctuation number");
    }

    /// The whole parameter tree.
    pub struct Params at "" {
        pub vehicle: VehicleParams = VehicleParams::default();
        pub profile: ProfileParams = ProfileParams::default();
        pub motor: MotorParams = MotorParams::default();
        pub thermal: ThermalParams = ThermalParams::default();
        pub basic: BasicParams = BasicParams::default();
        pub plp: PlpParams = PlpParams::default();
        pub sensor: SensorParams = SensorParams::default();
        pub estimator: EstimatorParams = EstimatorParams::default();
        pub sim: SimParams = SimParams::default();
    }
}

impl PlpParams {
    /// Where settling puts the end windings' peak (the estimate's goes lower by its
    /// uncertainty, `derating::component`), and the transient headroom their mean \[degC\].
    pub fn settling_target_c(&self) -> f64 {
        self.critical_c - self.settle.margin_k
    }
}

impl SettleParams {
    /// The highest factor settling may reach \[-\]: `max_factor`, or `load_held_max_factor`
    /// where the load may count as held.
    pub fn upper_factor(&self) -> f64 {
        let held = if self.load_held_share > 0.0 { self.load_held_max_factor } else { 1.0 };
        self.max_factor.max(held).max(1.0)
    }
}

impl ThermalParams {
    /// The stator's time constant to the coolant, C3 (R13 || (R12 + R23)) \[s\]: how long a
    /// phase of loss takes to warm the stator (132 s on the default motor).
    pub fn stator_time_constant_s(&self) -> f64 {
        let to_coolant = 1.0 / (1.0 / self.r13 + 1.0 / (self.r12 + self.r23));
        self.c3 * to_coolant
    }

    /// An aged motor's network: R12 (end windings to coolant) and C2 (the end windings' heat
    /// capacity) times these factors, the rest as it is.
    pub fn aged(&self, r12_factor: f64, c2_factor: f64) -> Self {
        Self { r12: self.r12 * r12_factor, c2: self.c2 * c2_factor, ..self.clone() }
    }
}

impl EstimatorParams {
    /// Switches the learning of how the plant differs from the model (the heat mismatch and
    /// the capacity error: paper 3.3.5's learning factor) on or off.
    pub fn set_learning(&mut self, on: bool) {
        self.learn_mismatch = on;
        self.learn_capacity = on;
    }
}

impl LastResortParams {
    /// The last resort as a linear curve (the basic strategy's kind).
    pub fn curve(&self) -> BasicParams {
        BasicParams { start_c: self.start_c, end_c: self.end_c }
    }
}

impl VehicleParams {
    /// Effective (translational + rotating) mass \[kg\].
    pub fn effective_mass(&self) -> f64 {
        self.mass * self.rotating_mass_factor
    }
}

impl Params {
    /// Gear ratio motor/wheel that maps the motor's maximum speed to the vehicle's top speed.
    pub fn gear_ratio(&self) -> f64 {
        let motor_omega = rpm_to_rad_s(self.motor.max_speed_rpm);
        let wheel_omega = self.vehicle.top_speed_kmh / 3.6 / self.vehicle.wheel_radius;
        motor_omega / wheel_omega
    }

    /// Checks physical sanity so that a bad file fails with the field's name, not a NaN later.
    pub fn validate(&self) -> Result<(), crate::Error> {
        // Every leaf within its range (PARAMETER_INFO): no NaN, no infinity, nothing that
        // sizes work or memory beyond reason.
        let tree =
            serde_json::to_value(self).map_err(|e| crate::Error::InvalidParameter { name: "parameters".into(), reason: e.to_string() })?;
        for (path, value) in leaves(&tree) {
            let Some(info) = PARAMETER_INFO.iter().find(|i| i.path == path) else { continue };
            let number = match &value {
                serde_json::Value::Number(n) => n.as_f64(),
                serde_json::Value::Bool(_) => continue,
                // serde_json writes a NaN or an infinity as null
                _ => None,
            };
            match number {
                Some(v) if v >= info.min && v <= info.max => {}
                Some(v) => {
                    return Err(crate::Error::InvalidParameter {
                        name: path,
                        reason: format!(
                            "must lie in [{}, {}]{}, got {v}",
                            info.min,
                            info.max,
                            if info.unit == "1" { String::new() } else { format!(" {}", info.unit) }
                        ),
                    })
                }
                None => return Err(crate::Error::InvalidParameter { name: path, reason: "must be a finite number".into() }),
            }
        }
        // The PLP tables hold one steady state per grid point: their size is bounded too.
        let speeds = self.motor.max_speed_rpm / self.plp.table_speed_step_rpm;
        let inlets = (self.plp.table_inlet_max_c - self.plp.table_inlet_min_c) / self.plp.table_inlet_step_c;
        if (speeds + 2.0) * (inlets + 2.0) > MAX_TABLE_POINTS {
            return Err(crate::Error::InvalidParameter {
                name: "plp.table_speed_step_rpm".into(),
                reason: format!("with the inlet grid this makes a table of more than {MAX_TABLE_POINTS} points"),
            });
        }
        for (name, curve) in [("basic", self.basic.clone()), ("plp.last_resort", self.plp.last_resort.curve())] {
            if !(curve.start_c.is_finite() && curve.end_c > curve.start_c) {
                return Err(crate::Error::InvalidParameter { name: format!("{name}.end_c"), reason: "must be above start_c".into() });
            }
        }
        if self.plp.last_resort.end_c > self.plp.critical_c {
            return Err(crate::Error::InvalidParameter {
                name: "plp.last_resort.end_c".into(),
                reason: format!(
                    "must not lie above plp.critical_c ({} degC): the last resort ends at or below the critical temperature",
                    self.plp.critical_c
                ),
            });
        }
        if !(self.plp.rotor.activation_c.is_finite() && self.plp.rotor.activation_c <= self.plp.rotor.critical_c) {
            return Err(crate::Error::InvalidParameter {
                name: "plp.rotor.activation_c".into(),
                reason: "must be a number not above plp.rotor.critical_c".into(),
            });
        }
        if self.plp.table_inlet_max_c < self.plp.table_inlet_min_c {
            return Err(crate::Error::InvalidParameter {
                name: "plp.table_inlet_max_c".into(),
                reason: "must not be below table_inlet_min_c".into(),
            });
        }
        Ok(())
    }
}

pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::PI / 30.0
}

pub fn rad_s_to_rpm(omega: f64) -> f64 {
    omega * 30.0 / std::f64::consts::PI
}

/// The most points an endurable-loss table may have (the default has 671).
pub const MAX_TABLE_POINTS: f64 = 100_000.0;

/// The parameter table: every leaf of [`Params`] in field order, nested structs in place
/// (a test keeps it complete).
pub const PARAMETER_INFO: &[ParamInfo] = &flattened::<{ leaf_count(Params::ENTRIES) }>(Params::ENTRIES);

const fn leaf_count(entries: &[Entry]) -> usize {
    let (mut count, mut i) = (0, 0);
    while i < entries.len() {
        count += match &entries[i] {
            Entry::Leaf(_) => 1,
            Entry::Group(inner) => leaf_count(inner),
        };
        i += 1;
    }
    count
}

const fn flattened<const N: usize>(entries: &[Entry]) -> [ParamInfo; N] {
    let mut rows = [ParamInfo { path: "", unit: "", min: 0.0, max: 0.0, description: "" }; N];
    let end = flatten_into(entries, &mut rows, 0);
    assert!(end == N);
    rows
}

/// Writes the leaves of `entries` into `rows` from `at`; returns where it stopped.
const fn flatten_into<const N: usize>(entries: &[Entry], rows: &mut [ParamInfo; N], mut at: usize) -> usize {
    let mut i = 0;
    while i < entries.len() {
        match &entries[i] {
            Entry::Leaf(row) => {
                rows[at] = *row;
                at += 1;
            }
            Entry::Group(inner) => at = flatten_into(inner, rows, at),
        }
        i += 1;
    }
    at
}

/// Unit suffixes of parameter paths (`critical_c`, `max_speed_rpm`): the unit in the name.
const UNIT_SUFFIXES: [&str; 3] = ["_c", "_rpm", "_kmh"];

/// A parameter path without its unit suffix: the name under which an interface that declares
/// units (the FMUs) offers the quantity. The one naming rule both sides of it follow.
pub fn quantity_name(path: &str) -> &str {
    UNIT_SUFFIXES.iter().find_map(|suffix| path.strip_suffix(suffix)).unwrap_or(path)
}

/// The entry of the parameter table for `path`.
pub fn parameter_info(path: &str) -> Option<&'static ParamInfo> {
    PARAMETER_INFO.iter().find(|info| info.path == path)
}

/// Every leaf of a serialised parameter tree as (dotted path, value).
pub fn leaves(value: &serde_json::Value) -> Vec<(String, serde_json::Value)> {
    fn walk(prefix: &str, value: &serde_json::Value, out: &mut Vec<(String, serde_json::Value)>) {
        match value {
            serde_json::Value::Object(map) => {
                for (key, v) in map {
                    let path = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
                    walk(&path, v, out);
                }
            }
            leaf => out.push((prefix.to_string(), leaf.clone())),
        }
    }
    let mut out = Vec::new();
    walk("", value, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_info_covers_every_leaf_once() {
        let tree = serde_json::to_value(Params::default()).unwrap();
        let paths: Vec<String> = leaves(&tree).into_iter().map(|(p, _)| p).collect();
        for p in &paths {
            assert_eq!(PARAMETER_INFO.iter().filter(|i| i.path == *p).count(), 1, "{p}");
        }
        assert_eq!(paths.len(), PARAMETER_INFO.len());
        for info in PARAMETER_INFO.iter() {
            let suffix_unit = [("_c", "degC"), ("_rpm", "rpm"), ("_kmh", "km/h")].iter().find(|(s, _)| info.path.ends_with(s));
            if let Some((_, unit)) = suffix_unit {
                let difference = *unit == "degC" && info.unit == "K";
                assert!(info.unit == *unit || difference, "{}: {}", info.path, info.unit);
            }
        }
    }

    #[test]
    fn defaults_validate_and_partial_files_keep_defaults() {
        Params::default().validate().unwrap();
        let p: Params = serde_json::from_str(r#"{"thermal": {"r12": 0.1}}"#).unwrap();
        assert_eq!(p.thermal.r12, 0.1);
        assert_eq!(p.thermal.r13, ThermalParams::default().r13);
    }
}
