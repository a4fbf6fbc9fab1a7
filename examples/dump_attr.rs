use precast::gpu::{Context, ContextOptions, GpuRenderer};
use precast::params::{Method, TexFormat};
use precast::scene::Scene;
fn h(b: &[u8]) -> u64 { b.iter().fold(0xcbf29ce484222325u64, |h, &x| (h ^ x as u64).wrapping_mul(0x100000001b3)) }
fn main() {
    let ctx = Context::new(&ContextOptions::from_env(None)).unwrap();
    for s in ["scenes/jaw.toml", "scenes/head_ct.toml", "scenes/marschner.toml"] {
        let sc = Scene::load(s.as_ref()).unwrap();
        let mut g = GpuRenderer::new(&ctx, &sc.volume).unwrap();
        for f in [TexFormat::R8, TexFormat::R16, TexFormat::R32f] {
            for (eb, bits) in [(0.0, 3), (1.0, 3), (10.0, 1), (0.5, 7)] {
                let mut o = sc.render.clone();
                o.method = Method::Adaptive; o.tau_sigma_format = f; o.eb = eb; o.bits = bits;
                let a = g.read_attributes(&sc.camera, &sc.transfer, &o).unwrap();
                println!("{s} {f:?} eb{eb} b{bits}: attr {:016x} d {:016x} tau {:016x} sigma {:016x}", h(&a.attr), h(bytemuck::cast_slice(&a.d)), h(bytemuck::cast_slice(&a.tau)), h(bytemuck::cast_slice(&a.sigma)));
            }
        }
    }
}
