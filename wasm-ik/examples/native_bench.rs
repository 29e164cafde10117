//! Native timing of one limb solve, for profiling the Rust code with perf (the shipped figures
//! come from `npm run bench`, which runs the wasm build). Run:
//! `cargo run --release --example native_bench [inrange]` (inrange: wrist rotations a wrist can take).
use glam::{DQuat, DVec3};
use wasm_ik::body::Body;
use wasm_ik::limb::{Limb, LimbInput};
use wasm_ik::skeleton::limb_spec;
fn main() {
    let body = Body::default_adult();
    let limb = Limb::new(&limb_spec(&body.offsets, 0)).unwrap();
    let mut seed = 1u64;
    let mut r = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / (1u64 << 53) as f64
    };
    let mut inputs = Vec::new();
    for _ in 0..4096 {
        let dir = DVec3::new(r() - 0.5, r() - 0.5, r() - 0.5).normalize();
        let q = DQuat::from_axis_angle(
            DVec3::new(r() - 0.5, r() - 0.5, r() - 0.5).normalize(),
            r() * 6.0 - 3.0,
        );
        inputs.push(LimbInput {
            parent_rotation: DQuat::IDENTITY,
            base_position: DVec3::ZERO,
            target_position: dir * (0.2 + 0.25 * r()),
            target_rotation: q,
            swivel: r() * 6.0 - 3.0,
            aim: DVec3::ZERO,
        });
    }
    if std::env::args().any(|a| a == "inrange") {
        for i in inputs.iter_mut() {
            let p = limb.solve(i, None);
            i.target_rotation = p.base_rotation * p.mid_rotation * p.end_rotation;
            i.swivel = p.swivel;
        }
        let fl: u32 = inputs
            .iter()
            .map(|i| limb.solve(i, None).flags)
            .fold(0, |a, b| a | b);
        println!("flags after in-range pass: {fl}");
    }
    let t = std::time::Instant::now();
    let mut acc = 0.0;
    const REPS: usize = 2000;
    for _ in 0..REPS {
        for i in &inputs {
            acc += limb.solve(i, None).end_position.x;
        }
    }
    let ns = t.elapsed().as_nanos() as f64 / (REPS as f64 * inputs.len() as f64);
    println!("native {ns:.1} ns/solve ({acc})");
}
