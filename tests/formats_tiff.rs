//! TIFF stacks: a multi-page file and a folder of single-page files read
//! as the volume their pages were written from (the `tiff` crate's
//! encoder writes them, uncompressed and LZW); pages of another size or
//! type, colour pages and a multi-page file inside a folder stack are
//! refused naming the file and the page.

mod common;

use std::fs::File;

use common::files::{assert_format, temp_dir};
use precast::formats::{load_path, Samples};
use tiff::encoder::{colortype, compression, TiffEncoder};

const W: u32 = 5;
const H: u32 = 3;

fn page(k: u16) -> Vec<u16> {
    (0..(W * H) as u16).map(|p| 1000 * k + p * 7).collect()
}

#[test]
fn a_multi_page_file_is_its_pages() {
    let dir = temp_dir("multi");
    for lzw in [false, true] {
        let p = dir.join(format!("stack-{lzw}.tif"));
        let mut enc = TiffEncoder::new(File::create(&p).unwrap()).unwrap();
        for k in 0..4 {
            if lzw {
                enc.write_image_with_compression::<colortype::Gray16, _>(
                    W,
                    H,
                    compression::Lzw,
                    &page(k),
                )
                .unwrap();
            } else {
                enc.write_image::<colortype::Gray16>(W, H, &page(k))
                    .unwrap();
            }
        }
        drop(enc);
        let v = load_path(&p).unwrap();
        assert_eq!(v.dims, [W, H, 4]);
        let want: Vec<u16> = (0..4).flat_map(page).collect();
        assert_eq!(v.samples, Samples::U16(want), "lzw {lzw}");
        assert_eq!(v.spacing, [1.0; 3]);
    }
}

#[test]
fn a_folder_of_pages_is_a_stack_in_name_order() {
    let dir = temp_dir("folder");
    let stack = dir.join("stack");
    std::fs::create_dir_all(&stack).unwrap();
    let values = |k: usize| -> Vec<f32> {
        (0..(W * H) as usize)
            .map(|p| k as f32 * 0.5 - p as f32)
            .collect()
    };
    // Written out of order; read by name.
    for k in [2usize, 0, 1] {
        let f = File::create(stack.join(format!("z{k:03}.tiff"))).unwrap();
        TiffEncoder::new(f)
            .unwrap()
            .write_image::<colortype::Gray32Float>(W, H, &values(k))
            .unwrap();
    }
    let v = load_path(&stack).unwrap();
    assert_eq!(v.dims, [W, H, 3]);
    assert_eq!(v.samples, Samples::F32((0..3).flat_map(values).collect()));
}

#[test]
fn stacks_that_do_not_stack_are_refused() {
    let dir = temp_dir("bad");
    let sizes = dir.join("sizes.tif");
    let mut enc = TiffEncoder::new(File::create(&sizes).unwrap()).unwrap();
    enc.write_image::<colortype::Gray16>(W, H, &page(0))
        .unwrap();
    enc.write_image::<colortype::Gray16>(W + 1, H, &vec![0; ((W + 1) * H) as usize])
        .unwrap();
    drop(enc);
    assert_format(
        load_path(&sizes).unwrap_err(),
        "sizes.tif",
        &["page 1", "6x3 u16", "5x3 u16"],
    );

    let types = dir.join("types.tif");
    let mut enc = TiffEncoder::new(File::create(&types).unwrap()).unwrap();
    enc.write_image::<colortype::Gray16>(W, H, &page(0))
        .unwrap();
    enc.write_image::<colortype::Gray8>(W, H, &vec![0u8; (W * H) as usize])
        .unwrap();
    drop(enc);
    assert_format(
        load_path(&types).unwrap_err(),
        "types.tif",
        &["page 1", "u8", "u16"],
    );

    let rgb = dir.join("rgb.tif");
    TiffEncoder::new(File::create(&rgb).unwrap())
        .unwrap()
        .write_image::<colortype::RGB8>(W, H, &vec![0u8; (3 * W * H) as usize])
        .unwrap();
    assert_format(
        load_path(&rgb).unwrap_err(),
        "rgb.tif",
        &["page 0", "RGB", "grayscale"],
    );

    let folder = dir.join("folder");
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::copy(&types, folder.join("a.tif")).unwrap();
    assert_format(load_path(&folder).unwrap_err(), "a.tif", &["several pages"]);

    let junk = dir.join("junk.tif");
    std::fs::write(&junk, b"II*\0 not really").unwrap();
    assert_format(load_path(&junk).unwrap_err(), "junk.tif", &["TIFF"]);
}

/// A TIFF (or `.npy`) stores no voxel size: the scene's `spacing` gives
/// it, streamed or read whole, and a bad one is refused.
#[test]
fn the_scene_gives_a_stack_its_spacing() {
    let dir = temp_dir("spacing");
    let p = dir.join("stack.tif");
    let mut enc = TiffEncoder::new(File::create(&p).unwrap()).unwrap();
    for k in 0..2 {
        enc.write_image::<colortype::Gray16>(W, H, &page(k))
            .unwrap();
    }
    drop(enc);
    let scene = |spacing: &str| {
        let text = format!(
            "[volume]\nkind = \"file\"\npath = \"{}\"\n{spacing}\n[camera]\neye = [0.0, 0.0, 50.0]\n\
             up = [0.0, 1.0, 0.0]\nheight = 10.0\n\n[[iso]]\nvalue = 1500.5\nopacity = 1.0\nthickness = 1.0\n",
            p.display()
        );
        precast::scene::Scene::parse(
            &text,
            std::path::Path::new("s.toml"),
            std::path::Path::new("."),
        )
    };
    assert_eq!(scene("").unwrap().volume.spacing(), [1.0; 3]);
    let s = scene("spacing = [0.2, 0.2, 0.5]").unwrap();
    assert_eq!(s.volume.spacing(), [0.2, 0.2, 0.5]);
    let e = scene("spacing = [0.2, 0.0, 0.5]").unwrap_err().to_string();
    assert!(e.contains("stack.tif") && e.contains("> 0"), "{e}");
}
