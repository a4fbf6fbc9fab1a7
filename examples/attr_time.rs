use precast::gpu::{Context, ContextOptions, GpuRenderer};
use precast::params::Method;
use precast::scene::Scene;
fn main() {
    let ctx = Context::new(&ContextOptions::from_env(None)).unwrap();
    for s in ["scenes/jaw.toml", "scenes/head_ct.toml", "scenes/marschner.toml"] {
        let sc = Scene::load(s.as_ref()).unwrap();
        let mut g = GpuRenderer::new(&ctx, &sc.volume).unwrap();
        let mut o = sc.render.clone();
        o.method = Method::Adaptive;
        let t = std::time::Instant::now();
        let r = g.render(&sc.camera, &sc.transfer, &o).unwrap();
        let first = t.elapsed().as_secs_f64() * 1e3;
        let parts = g.time_attribute_parts(&sc.camera, &sc.transfer, &o, 5).unwrap();
        println!("{s}: first render wall {first:.0} ms (attr {:?} raycast {:?}); steady attr parts {:?} total {:?}", r.stats.attribute_ms, r.stats.raycast_ms, parts, parts.total_ms());
    }
}
