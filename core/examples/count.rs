include!("../benches/robust_grid.rs");
fn main() {
    use toptrack_core::robust::*;
    use toptrack_core::topp::*;
    let grid = grid();
    let bounds = bounds();
    for scheme in [Scheme::Collocation, Scheme::Interpolation] {
        let inst = Instance {
            grid: &grid,
            bounds: &bounds,
            scheme,
        };
        let mut k = [Interval::ZERO; N + 1];
        GAP_EVALS.store(0, core::sync::atomic::Ordering::Relaxed);
        robust_controllable_sets(
            &inst,
            &Perturbation::uniform(0.5),
            Interval::new(0.0, 1e-8),
            &mut k,
        )
        .unwrap();
        println!(
            "{scheme:?}: {} evals; K0 {:?} K50 {:?}",
            GAP_EVALS.load(core::sync::atomic::Ordering::Relaxed),
            k[0],
            k[50]
        );
    }
}
