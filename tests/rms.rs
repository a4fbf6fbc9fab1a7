//! `precast rms` on colour PNGs: the metric per channel (R, G, B, and alpha
//! where both images have it), a gray image standing for equal channels,
//! and the share of pixels within E in every channel; computed here by
//! hand on images whose differences are known.

#[path = "common/cli.rs"]
mod cli_common;
use cli_common::*;

fn rms_of(a: &std::path::Path, b: &std::path::Path, extra: &[&str]) -> String {
    let mut args = vec!["rms".to_string(), s(a), s(b)];
    args.extend(extra.iter().map(|x| x.to_string()));
    let out = precast(&args, false);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn colour_images_compare_per_channel() {
    let dir = temp_dir("rms_colour");
    // 4 pixels; b differs from a by (+4, 0, 0) on one pixel and (0, -2, 0)
    // on another: rms r = sqrt(16 / 4) = 2, g = sqrt(4 / 4) = 1, b = 0.
    let a =
        image::RgbImage::from_raw(2, 2, vec![10, 20, 30, 40, 50, 60, 70, 80, 90, 1, 2, 3]).unwrap();
    let b =
        image::RgbImage::from_raw(2, 2, vec![14, 20, 30, 40, 48, 60, 70, 80, 90, 1, 2, 3]).unwrap();
    let (pa, pb) = (dir.join("a.png"), dir.join("b.png"));
    a.save(&pa).unwrap();
    b.save(&pb).unwrap();
    let out = rms_of(&pa, &pb, &["--within", "3"]);
    assert!(
        out.contains("r 2.000000 (max 4.0000), g 1.000000 (max 2.0000), b 0.000000 (max 0.0000)"),
        "{out}"
    );
    // One pixel of four is off by more than 3 in some channel.
    assert!(out.contains("within 3 in every channel: 75.0000%"), "{out}");

    // A gray image against a colour one: its gray stands for each channel.
    let g = image::GrayImage::from_raw(2, 2, vec![10, 40, 70, 1]).unwrap();
    let pg = dir.join("g.png");
    g.save(&pg).unwrap();
    let out = rms_of(&pg, &pa, &[]);
    // Differences r: (0, 0, 0, 0); g: (10, 10, 10, 1); b: (20, 20, 20, 2).
    let g_rms = ((3.0 * 100.0 + 1.0f64) / 4.0).sqrt();
    let b_rms = ((3.0 * 400.0 + 4.0f64) / 4.0).sqrt();
    assert!(out.contains("r 0.000000"), "{out}");
    assert!(out.contains(&format!("g {g_rms:.6}")), "{out}");
    assert!(out.contains(&format!("b {b_rms:.6}")), "{out}");

    // 16-bit RGBA: on the 1/256 scale of --png16, alpha compared too.
    let c =
        image::ImageBuffer::<image::Rgba<u16>, _>::from_raw(1, 1, vec![256u16, 512, 768, 65535])
            .unwrap();
    let d = image::ImageBuffer::<image::Rgba<u16>, _>::from_raw(
        1,
        1,
        vec![256u16 + 64, 512, 768, 65535 - 512],
    )
    .unwrap();
    let (pc, pd) = (dir.join("c.png"), dir.join("d.png"));
    c.save(&pc).unwrap();
    d.save(&pd).unwrap();
    let out = rms_of(&pc, &pd, &[]);
    assert!(out.contains("r 0.250000"), "{out}");
    assert!(out.contains("alpha 2.000000"), "{out}");

    // Straight against premultiplied at low alpha: e stores red 200 at
    // alpha 10 (intensity 200 x 10 / 255 = 7.843), f red 180 at alpha 10
    // (7.059): 20 levels apart as stored, 0.784 as intensity.
    let e = image::RgbaImage::from_raw(1, 1, vec![200, 0, 0, 10]).unwrap();
    let f = image::RgbaImage::from_raw(1, 1, vec![180, 0, 0, 10]).unwrap();
    let (pe, pf) = (dir.join("e.png"), dir.join("f.png"));
    e.save(&pe).unwrap();
    f.save(&pf).unwrap();
    assert!(rms_of(&pe, &pf, &[]).contains("r 20.000000"));
    let out = rms_of(&pe, &pf, &["--premultiplied", "--within", "1"]);
    let want = 20.0 * 10.0 / 255.0;
    assert!(out.contains(&format!("r {want:.6}")), "{out}");
    assert!(
        out.contains("within 1 in every channel: 100.0000%"),
        "{out}"
    );
}
