//! How far the 168 boxes of `scenarios/bench-high-pallet.toml` sink as they settle: the worst
//! sink per layer (keyed by the layer's initial height in cm), the boxes asleep per layer and the
//! deepest contact, every 0.3 s for 1.5 s. `cargo run --release --example stack_debug`
use robots::{Command, Robot};
fn main() {
    let s =
        world::Scenario::load(std::path::Path::new("scenarios/bench-high-pallet.toml")).unwrap();
    let mut twin = sim::Twin::build(&s).unwrap();
    let before: Vec<_> = twin
        .boxes()
        .iter()
        .map(|b| b.world_from_box.translation.z)
        .collect();
    let q = twin.observe().q;
    for k in 0..750 {
        twin.step(&Command::servo(q, 0)).unwrap();
        if k % 150 == 0 || k == 749 {
            let b = twin.boxes();
            let mut by_layer = std::collections::BTreeMap::new();
            for (i, bx) in b.iter().enumerate() {
                let key = (before[i] * 100.0).round() as i64;
                let e = by_layer.entry(key).or_insert((0.0f64, 0usize));
                e.0 = e.0.max(before[i] - bx.world_from_box.translation.z);
                e.1 += bx.sleeping as usize;
            }
            println!(
                "t={:.2} pen={:.4} {:?}",
                twin.sim_time(),
                twin.max_penetration(),
                by_layer
            );
        }
    }
}
