//! Every check that is about avoidance must fail when avoidance does
//! nothing. Each shipped scenario is run three ways: as shipped (every check
//! passes), with avoidance disabled (the run with avoidance replaced by the
//! one without: no perturbation, no guard), and with the gains near zero
//! (k_p = k_i = 10⁻⁶, the guard off, so that neither the guard nor any other
//! shaping can stand in for the paper's loop). A check with `role =
//! "avoidance"` on the run with avoidance must fail both ways; a check that
//! cannot is labelled `role = "tracking"` in its file (what avoidance must
//! leave intact), and this test prints which those are.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::scenario::metrics::{self, Check, Summary};
use bridge::scenario::spec::Role;
use bridge::scenario::{self, Loaded};

/// (as shipped, avoidance disabled, gains near zero).
fn three_ways(s: &Loaded) -> (Summary, Summary, Summary) {
    let (shipped, off, _) = scenario::evaluate(s).unwrap();
    let disabled = metrics::summarise(&s.spec, &off, &off).unwrap();
    let mut weak = s.clone();
    weak.spec.gains.kp = 1e-6;
    weak.spec.gains.ki = 1e-6;
    weak.spec.avoidance.guard = Some(false);
    let (near_zero, _, _) = scenario::evaluate(&weak).unwrap();
    (shipped, disabled, near_zero)
}

fn line(name: &str, c: &Check, d: &Check, z: &Check) -> String {
    format!(
        "{name:5} {:9} {:?} {:>9.4} | disabled {:>9.4} {} | gains≈0 {:>9.4} {} | {}",
        format!("{:?}", c.role),
        c.metric,
        c.value,
        d.value,
        if d.pass { "pass" } else { "FAIL" },
        z.value,
        if z.pass { "pass" } else { "FAIL" },
        c.figure
    )
}

#[test]
fn every_avoidance_check_fails_when_avoidance_does_nothing() {
    let mut unflipped = Vec::new();
    let (mut flipped, mut tracking) = (0, 0);
    for (name, _) in scenario::BUILTIN {
        let s = scenario::builtin(name).unwrap();
        let (shipped, disabled, near_zero) = three_ways(&s);
        assert!(shipped.pass, "{name} as shipped: {:#?}", shipped.checks);
        for ((c, d), z) in shipped.checks.iter().zip(&disabled.checks).zip(&near_zero.checks) {
            if !c.avoidance {
                // A check of the run without avoidance (the premise).
                continue;
            }
            println!("{}", line(name, c, d, z));
            match c.role {
                Role::Avoidance if d.pass || z.pass => unflipped.push(line(name, c, d, z)),
                Role::Avoidance => flipped += 1,
                Role::Tracking => tracking += 1,
            }
        }
    }
    println!("{flipped} avoidance checks flip both ways; {tracking} tracking checks");
    assert!(unflipped.is_empty(), "avoidance checks that pass without avoidance:\n{}", unflipped.join("\n"));
    assert!(flipped >= 14, "only {flipped} avoidance checks");
}
