use toptrack_core::topp::{Gridpoint, RowBounds};
const N: usize = 100;
const R: usize = 6;

fn grid() -> Vec<Gridpoint<R>> {
    // Amplitudes per joint: inertia (a), centripetal/Coriolis (b), gravity (c).
    let a_amp = [6.0, 8.0, 3.0, 0.3, 0.2, 0.05];
    let b_amp = [4.0, 6.0, 3.0, 0.2, 0.15, 0.03];
    let c_amp = [0.0, 40.0, 20.0, 1.0, 0.8, 0.0];
    (0..=N)
        .map(|i| {
            let s = i as f64 / N as f64;
            let mut g = Gridpoint::<R>::new(s);
            for k in 0..R {
                let ph = 0.7 * k as f64;
                let w = core::f64::consts::TAU;
                g.a[k] = a_amp[k] * (w * s + ph).sin();
                g.b[k] = b_amp[k] * (1.5 * w * s + 2.0 * ph).cos();
                g.c[k] = c_amp[k] * (0.5 * w * s + ph).cos();
            }
            g
        })
        .collect()
}

fn bounds() -> RowBounds<R> {
    let tau = [120.0, 280.0, 280.0, 120.0, 80.0, 80.0];
    RowBounds {
        lo: tau.map(|t| -t),
        hi: tau,
    }
}
