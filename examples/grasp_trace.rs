//! Traces a grasp run at 2 Hz: phase, the commanded points' errors on the true body, the object's position, and
//! the controller's largest point error on its sensed estimate with the constraints that bind, and the heights
//! (world z) of the true body's section ends.
//!
//! `cargo run --release --example grasp_trace -- SCENARIO [INSTANCE]` (a family's instance, 0 if not given)

use wholearm::run::{Cancel, run_with};
use wholearm::scenario::instances;

fn main() {
    let path = std::env::args().nth(1).expect("a scenario");
    let k: usize = std::env::args().nth(2).map_or(0, |k| k.parse().expect("an instance number"));
    let mut all = instances(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(k < all.len(), "{path} has {} instances", all.len());
    let s = all.swap_remove(k);
    let mut next = 0.0;
    run_with(&s, &Cancel::new(), |v| {
        if v.t + 1e-9 < next {
            return;
        }
        next += 0.5;
        let mut worst = 0.0_f64;
        for p in &v.command.points {
            // Both in the base frame.
            worst = worst.max((v.body.point(p.at.section, p.at.fraction) - p.position).norm());
        }
        let ends: Vec<String> = (0..v.state.chain().sections())
            .map(|i| format!("{:.3}", (s.base * nalgebra::Point3::from(v.body.point(i, 1.0))).z))
            .collect();
        let o = v.objects.first().map(|o| o.translation.vector).unwrap_or_default();
        println!(
            "t {:5.1} {:8} points {:2} worst true error {:.3} m, object [{:.3} {:.3} {:.3}], object force {:.2} N, \
             sensed point error {:.3} m, active {:?}, section ends' heights [{}] m",
            v.t,
            v.phase,
            v.command.points.len(),
            worst,
            o.x,
            o.y,
            o.z,
            v.contact.objects.iter().sum::<f64>(),
            v.output.diagnostics.errors.point,
            v.output.diagnostics.active,
            ends.join(" "),
        );
    })
    .unwrap_or_else(|e| panic!("{e}"));
}
