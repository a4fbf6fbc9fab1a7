use precast::gpu::{Context, ContextOptions};
use precast::gpu::pipeline::ComputePipeline;
fn cpu_ms() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
}
fn main() {
    let ctx = Context::new(&ContextOptions::from_env(None)).unwrap();
    for path in std::env::args().skip(1) {
        let code = std::fs::read(&path).unwrap();
        let mut t = vec![];
        for _ in 0..std::env::var("REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(5) {
            let s = cpu_ms();
            let _p = ComputePipeline::new(&ctx, "x", &code, precast::gpu::attributes::BINDINGS, &[(0, 2), (1, 1)]).unwrap();
            t.push(cpu_ms() - s);
        }
        t.sort_by(f64::total_cmp);
        println!("{path}: cpu {:.0} ms (min {:.0})", t[t.len() / 2], t[0]);
    }
}
