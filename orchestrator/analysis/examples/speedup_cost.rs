//! The cost of the convergence speed-up's interval at the study's size: 40 configurations of
//! 3000 epochs, one seed each, against one B1, 1000 bootstrap replicates each (the report's
//! default). Prints the seconds it took on this machine (compare within one machine and load).
//!
//! `cargo run --release -p tactile-analysis --example speedup_cost`

use tactile_analysis::claims::{SpeedOptions, speedup};

/// A learning curve that rises towards `level` with time constant `tau` epochs.
fn rise(n: usize, level: f64, tau: f64) -> Vec<f64> {
    (1..=n).map(|e| level * (1.0 - (-(e as f64) / tau).exp())).collect()
}

fn main() {
    let b1 = rise(3000, 10.0, 600.0);
    let t0 = std::time::Instant::now();
    let mut with_interval = 0;
    for i in 0..40 {
        let c = rise(3000, 10.0, 200.0 + f64::from(i));
        with_interval += usize::from(speedup(&[&b1], &[&c], &SpeedOptions::default()).and_then(|s| s.ci).is_some());
    }
    println!(
        "speed-up with its interval for 40 configurations x 3000 epochs, one seed, 1000 replicates: {:.2} s ({with_interval} of 40 with an interval)",
        t0.elapsed().as_secs_f64()
    );
}
