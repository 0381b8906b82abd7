//! The register protocol between palletwin's RTDE driver and its control program
//! (`palletwin_control.script`), shared with the twin's virtual controller, which emulates the
//! program natively. Upper-range registers (24-47) are the ones UR sets aside for external
//! RTDE clients, so fieldbus users of 0-23 are not disturbed.

/// The program the driver uploads; its first line names it `palletwin_control`.
pub const CONTROL_SCRIPT: &str = include_str!("palletwin_control.script");
/// The name in the script's `def` line, by which a controller recognises it.
pub const PROGRAM_NAME: &str = "palletwin_control";

/// `input_int_register_24`: the motion mode.
pub const MODE: &str = "input_int_register_24";
/// `input_int_register_25`: a tick counter written with every command; the program's watchdog
/// watches it.
pub const TICK: &str = "input_int_register_25";
/// `input_int_register_26`: zero the F/T sensor when it changes.
pub const ZERO_FT: &str = "input_int_register_26";
/// `input_double_register_24..29`: the joint target (rad) or speeds (rad/s).
pub const TARGET: [&str; 6] = [
    "input_double_register_24",
    "input_double_register_25",
    "input_double_register_26",
    "input_double_register_27",
    "input_double_register_28",
    "input_double_register_29",
];
/// `input_int_register_27`: force mode's compliant axes, bit k = axis k (x, y, z, rx, ry, rz
/// of the task frame).
pub const FORCE_SELECTION: &str = "input_int_register_27";
/// `input_double_register_30..35`: force mode's wrench (N, N m, task frame).
pub const FORCE_WRENCH: [&str; 6] = [
    "input_double_register_30",
    "input_double_register_31",
    "input_double_register_32",
    "input_double_register_33",
    "input_double_register_34",
    "input_double_register_35",
];
/// `input_double_register_36..41`: force mode's speed limits (m/s, rad/s, task frame).
pub const FORCE_LIMITS: [&str; 6] = [
    "input_double_register_36",
    "input_double_register_37",
    "input_double_register_38",
    "input_double_register_39",
    "input_double_register_40",
    "input_double_register_41",
];
/// `output_int_register_24`: 1 while the program runs.
pub const RUNNING: &str = "output_int_register_24";
/// `output_int_register_25`: the last tick applied.
pub const TICK_APPLIED: &str = "output_int_register_25";

/// Register indices of the above.
pub mod index {
    /// Mode.
    pub const MODE: usize = 24;
    /// Tick.
    pub const TICK: usize = 25;
    /// Zero F/T counter.
    pub const ZERO_FT: usize = 26;
    /// Force mode's compliant axes (bits).
    pub const FORCE_SELECTION: usize = 27;
    /// First target double (in force mode: the task frame as a pose vector, x y z rx ry rz).
    pub const TARGET: usize = 24;
    /// First double of force mode's wrench.
    pub const FORCE_WRENCH: usize = 30;
    /// First double of force mode's speed limits.
    pub const FORCE_LIMITS: usize = 36;
    /// Running flag (output).
    pub const RUNNING: usize = 24;
    /// Tick applied (output).
    pub const TICK_APPLIED: usize = 25;
}

/// Mode values.
pub mod mode {
    /// Decelerate to rest and hold (`stopj`).
    pub const STOP: i32 = 0;
    /// Track the joint target (`servoj`).
    pub const SERVO: i32 = 1;
    /// Run at the joint speeds (`speedj`).
    pub const SPEED: i32 = 2;
    /// Force mode (`force_mode` of type 2) in the task frame the target doubles give, the
    /// other axes held (`speedl` of zero).
    pub const FORCE: i32 = 3;
}

/// The program stops if no command arrives for 1 / WATCHDOG_HZ s (`rtde_set_watchdog`).
pub const WATCHDOG_HZ: f64 = 10.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_uses_the_documented_registers() {
        assert!(CONTROL_SCRIPT.starts_with(&format!("def {PROGRAM_NAME}():")));
        assert!(CONTROL_SCRIPT.trim_end().ends_with("\nend"));
        let watchdog = format!("rtde_set_watchdog(\"{TICK}\", {WATCHDOG_HZ}, \"stop\")");
        assert!(CONTROL_SCRIPT.contains(&watchdog.replace("10.0", "10")));
        for (i, name) in [
            (index::MODE, MODE),
            (index::TICK, TICK),
            (index::ZERO_FT, ZERO_FT),
        ] {
            assert!(name.ends_with(&i.to_string()));
            assert!(CONTROL_SCRIPT.contains(&format!("read_input_integer_register({i})")));
        }
        for (k, name) in TARGET.iter().enumerate() {
            assert!(name.ends_with(&(index::TARGET + k).to_string()));
            let read = format!("read_input_float_register({})", index::TARGET + k);
            assert!(CONTROL_SCRIPT.contains(&read));
        }
        assert!(FORCE_SELECTION.ends_with(&index::FORCE_SELECTION.to_string()));
        assert!(CONTROL_SCRIPT.contains(&format!(
            "read_input_integer_register({})",
            index::FORCE_SELECTION
        )));
        for (first, names) in [
            (index::FORCE_WRENCH, FORCE_WRENCH),
            (index::FORCE_LIMITS, FORCE_LIMITS),
        ] {
            for (k, name) in names.iter().enumerate() {
                assert!(name.ends_with(&(first + k).to_string()));
                let read = format!("read_input_float_register({})", first + k);
                assert!(CONTROL_SCRIPT.contains(&read), "{read}");
            }
        }
        for (i, name) in [
            (index::RUNNING, RUNNING),
            (index::TICK_APPLIED, TICK_APPLIED),
        ] {
            assert!(name.ends_with(&i.to_string()));
            assert!(CONTROL_SCRIPT.contains(&format!("write_output_integer_register({i}")));
        }
    }
}
