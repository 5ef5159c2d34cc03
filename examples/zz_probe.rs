use amb_hw::DepthCamera;
use amb_sim::Sim;
use std::time::Instant;
fn main() {
    let mut sim = Sim::default_rig().unwrap();
    let t = Instant::now();
    for _ in 0..100 { sim.grab().unwrap(); }
    println!("grab: {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / 100.0);
}
