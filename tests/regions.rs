//! Reading a sub-box of a volume file: every format gives exactly the crop
//! of the whole volume, uncompressed raw, MetaImage and NRRD data are read
//! box row by box row so a file larger than any volume precast can hold
//! still yields its boxes, and a box outside the file is a clear error.

mod common;
use common::files::{assert_format, pattern, temp_dir};

use std::io::{Seek, SeekFrom, Write};

use precast::formats::raw::RawSpec;
use precast::formats::{self, Endian, FileVolume, Region, ScalarType};

const BOXES: [Region; 4] = [
    Region {
        start: [0, 0, 0],
        size: [9, 7, 5],
    },
    Region {
        start: [3, 2, 1],
        size: [4, 3, 2],
    },
    // The far corner, one voxel.
    Region {
        start: [8, 6, 4],
        size: [1, 1, 1],
    },
    // One row, one column.
    Region {
        start: [0, 5, 3],
        size: [9, 1, 1],
    },
];

/// Guards: a box read from a file equals the box cropped from the whole
/// volume, in every format and both element sizes (an off-by-one in the
/// row offsets, the byte order or the strides shows on the pattern, whose
/// bytes all differ).
#[test]
fn every_format_reads_the_crop_of_the_whole() {
    let dir = temp_dir("regions_formats");
    for bits in [8u8, 16] {
        let vol = pattern([9, 7, 5], bits, [0.5, 1.0, 2.0]);
        let fv = FileVolume::from_volume(&dir.join("x"), &vol);
        for (name, compress) in [
            ("a.mhd", false),
            ("b.mha", true),
            ("c.nrrd", false),
            ("d.nhdr", true),
            ("e.nii", false),
            ("f.nii.gz", false),
        ] {
            let p = dir.join(format!("{bits}-{name}"));
            formats::write_path(&p, &fv, compress).unwrap();
            let whole = formats::load_path(&p).unwrap();
            for r in &BOXES {
                let part = formats::load_path_region(&p, r).unwrap();
                assert_eq!(part, whole.crop(r).unwrap(), "{name} {bits} bits {r:?}");
                assert_eq!(part.dims, r.size);
            }
        }
        // Headerless raw, with a header to skip, big-endian.
        let p = dir.join(format!("{bits}.raw"));
        let mut bytes = vec![0xAAu8; 13];
        for &v in &vol.data {
            if bits == 8 {
                bytes.push(v as u8);
            } else {
                bytes.extend_from_slice(&v.to_be_bytes());
            }
        }
        std::fs::write(&p, bytes).unwrap();
        let spec = RawSpec {
            dims: vol.dims,
            scalar: if bits == 8 {
                ScalarType::U8
            } else {
                ScalarType::U16
            },
            endian: Endian::Big,
            spacing: vol.spacing,
            header_bytes: 13,
        };
        let whole = formats::raw::load(&p, &spec).unwrap();
        for r in &BOXES {
            let part = formats::raw::load_region(&p, &spec, Some(r)).unwrap();
            assert_eq!(part, whole.crop(r).unwrap(), "raw {bits} bits {r:?}");
        }
    }
}

/// A 4 GiB sparse file of 2048 x 2048 x 1024 voxels, more than precast
/// holds (`Volume::MAX_VOXELS`): reading it whole is refused, while a box
/// reads its own bytes only. The bytes written into the box's rows come
/// back; the rest of the box is the file's zeros.
#[test]
fn boxes_of_a_file_larger_than_any_volume() {
    let dir = temp_dir("regions_huge");
    let dims = [2048u32, 2048, 1024];
    let p = dir.join("huge.raw");
    let mut f = std::fs::File::create(&p).unwrap();
    let len = dims.iter().map(|&d| u64::from(d)).product::<u64>();
    f.set_len(len).unwrap();
    let r = Region {
        start: [1000, 1500, 700],
        size: [8, 4, 3],
    };
    // Row (y, z) of the box holds 10 z + y + 1 in its first voxel.
    for z in 0..r.size[2] {
        for y in 0..r.size[1] {
            let at = u64::from(r.start[0])
                + u64::from(dims[0])
                    * (u64::from(r.start[1] + y) + u64::from(dims[1]) * u64::from(r.start[2] + z));
            f.seek(SeekFrom::Start(at)).unwrap();
            f.write_all(&[(10 * z + y + 1) as u8]).unwrap();
        }
    }
    drop(f);
    let spec = RawSpec {
        dims,
        scalar: ScalarType::U8,
        endian: Endian::Little,
        spacing: [1.0; 3],
        header_bytes: 0,
    };
    let whole = formats::raw::load(&p, &spec).unwrap_err();
    assert!(whole.to_string().contains("exceed the limit"), "{whole}");
    let part = formats::raw::load_region(&p, &spec, Some(&r)).unwrap();
    let v = part.to_volume(None, None).unwrap();
    for z in 0..3u32 {
        for y in 0..4u32 {
            for x in 0..8u32 {
                let want = if x == 0 { 10 * z + y + 1 } else { 0 };
                assert_eq!(u32::from(v.data[v.index(x, y, z)]), want, "{x} {y} {z}");
            }
        }
    }
    // The same through a MetaImage header naming the raw file.
    let mhd = dir.join("huge.mhd");
    std::fs::write(
        &mhd,
        "ObjectType = Image\nNDims = 3\nDimSize = 2048 2048 1024\nElementType = MET_UCHAR\n\
         ElementSpacing = 1 1 1\nElementDataFile = huge.raw\n",
    )
    .unwrap();
    // (A MetaImage without a matrix is ITK's LPS: the same voxels, another
    // orientation than the raw file's.)
    let via_header = formats::load_path_region(&mhd, &r).unwrap();
    assert_eq!(
        (via_header.dims, via_header.samples),
        (part.dims, part.samples)
    );
    assert!(formats::load_path(&mhd).is_err());
}

#[test]
fn boxes_outside_the_file_are_clear_errors() {
    let dir = temp_dir("regions_bad");
    let vol = pattern([9, 7, 5], 8, [1.0; 3]);
    let p = dir.join("v.mhd");
    formats::write_path(&p, &FileVolume::from_volume(&p, &vol), false).unwrap();
    for (r, needle) in [
        (
            Region {
                start: [5, 0, 0],
                size: [5, 1, 1],
            },
            "crop 5..10 along axis 0",
        ),
        (
            Region {
                start: [0, 0, 0],
                size: [1, 0, 1],
            },
            "along axis 1 is empty",
        ),
        (
            Region {
                start: [0, 0, u32::MAX],
                size: [1, 1, 2],
            },
            "outside the file's 0..5",
        ),
    ] {
        let e = formats::load_path_region(&p, &r).unwrap_err();
        assert_format(e, "v.mhd", &[needle]);
    }
}
