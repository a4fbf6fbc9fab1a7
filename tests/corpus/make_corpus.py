#!/usr/bin/env python3
"""Regenerates the malformed-input corpus of tests/corpus.rs.

Run from the crate root after `cargo build --release` (the DICOM cases are
made from a valid series written by `precast convert`, then damaged):

    python3 tests/corpus/make_corpus.py

Each case is one file or folder in tests/corpus/cases/ and one line of
EXPECTED.tsv: its name, then the text its error message must contain.
"""
import gzip, os, shutil, struct, subprocess, zlib

HERE = os.path.dirname(os.path.abspath(__file__))
CASES = os.path.join(HERE, "cases")
SUPPORT = os.path.join(HERE, "support")
ROOT = os.path.dirname(os.path.dirname(HERE))
PRECAST = os.path.join(ROOT, "target", "release", "precast")
expected = []


def case(name, data, needle):
    with open(os.path.join(CASES, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())
    expected.append((name, needle))


shutil.rmtree(CASES, ignore_errors=True)
shutil.rmtree(SUPPORT, ignore_errors=True)
os.makedirs(CASES)
os.makedirs(SUPPORT)

# ---------------------------------------------------------------- MetaImage
def mha(lines, data=b"\x07" * 24):
    return ("\n".join(lines) + "\n").encode() + data

GOOD = ["ObjectType = Image", "NDims = 3", "DimSize = 4 3 2",
        "ElementSpacing = 1 1 1", "ElementType = MET_UCHAR"]
LOCAL = "ElementDataFile = LOCAL"
def swap(lines, key, line):
    return [line if l.startswith(key) else l for l in lines]

case("mhd_truncated.mha", mha(GOOD + [LOCAL], b"\x07" * 10), "truncated")
case("mhd_too_long.mha", mha(GOOD + [LOCAL], b"\x07" * 30), "longer than expected")
case("mhd_overflow.mha", mha(swap(GOOD, "DimSize", "DimSize = 100000 100000 100000") + [LOCAL]), "exceed")
case("mhd_zero_spacing.mha", mha(swap(GOOD, "ElementSpacing", "ElementSpacing = 1 0 1") + [LOCAL]), "> 0")
case("mhd_negative_spacing.mha", mha(swap(GOOD, "ElementSpacing", "ElementSpacing = 1 1 -2") + [LOCAL]), "> 0")
case("mhd_unknown_type.mha", mha(swap(GOOD, "ElementType", "ElementType = MET_LONG_LONG") + [LOCAL]), "unsupported element type MET_LONG_LONG")
case("mhd_bad_zlib.mha", mha(GOOD + ["CompressedData = True", LOCAL], b"not a zlib stream at all"), "zlib stream is corrupt")
case("mhd_short_zlib.mha", mha(GOOD + ["CompressedData = True", LOCAL], zlib.compress(b"\x07" * 20)), "zlib data is truncated")
case("mhd_non_utf8.mha", mha(GOOD + ["Comment = caf\xe9".encode("latin-1").decode("latin-1"), LOCAL]).replace("caf\u00e9".encode(), b"caf\xe9"), "not valid UTF-8")
case("mhd_ndims2.mha", mha(swap(GOOD, "NDims", "NDims = 2") + [LOCAL]), "only 3-D")
case("mhd_missing_data.mhd", mha(GOOD + ["ElementDataFile = nothere.raw"], b""), "nothere.raw")
case("mhd_list.mhd", mha(GOOD + ["ElementDataFile = LIST"], b""), "multi-file")
case("mhd_no_datafile.mha", mha(GOOD, b""), "missing ElementDataFile")
case("mhd_sheared.mha", mha(GOOD + ["TransformMatrix = 1 0 0 0.6 0.8 0 0 0 1", LOCAL]), "cosine is 0.600000")
case("mhd_singular.mha", mha(GOOD + ["TransformMatrix = 1 0 0 0 0 0 0 0 1", LOCAL]), "singular")
case("mhd_bad_orientation_code.mha", mha(GOOD + ["AnatomicalOrientation = RAX", LOCAL]), "AnatomicalOrientation")

# --------------------------------------------------------------------- NRRD
def nrrd(fields, data=b"\x07" * 24, magic="NRRD0004"):
    return (magic + "\n" + "\n".join(fields) + "\n\n").encode() + data

NGOOD = ["type: uint8", "dimension: 3", "sizes: 4 3 2", "spacings: 1 1 1", "encoding: raw"]
case("nrrd_truncated.nrrd", nrrd(NGOOD, b"\x07" * 5), "truncated")
case("nrrd_bad_magic.nrrd", nrrd(NGOOD, magic="NRRX0004"), "magic")
case("nrrd_overflow.nrrd", nrrd(swap(NGOOD, "sizes", "sizes: 4000000000 4000000000 4000000000")), "exceed")
case("nrrd_zero_spacing.nrrd", nrrd(swap(NGOOD, "spacings", "spacings: 1 0 1")), "> 0")
case("nrrd_unknown_encoding.nrrd", nrrd(swap(NGOOD, "encoding", "encoding: zstd")), "unknown encoding zstd")
case("nrrd_bad_gzip.nrrd", nrrd(swap(NGOOD, "encoding", "encoding: gzip"), b"\x1f\x8b\x08\x00garbage!"), "gzip stream is corrupt")
case("nrrd_no_endian.nrrd", nrrd(swap(NGOOD, "type", "type: uint16"), b"\x07" * 48), "missing 'endian'")
case("nrrd_non_utf8.nrrd", nrrd(NGOOD + ["content: \xff\xfe"]).replace("\xff\xfe".encode(), b"\xff\xfe"), "UTF-8")
case("nrrd_dimension4.nrrd", nrrd(swap(NGOOD, "dimension", "dimension: 4")), "only 3-D")
case("nrrd_type_int64.nrrd", nrrd(swap(NGOOD, "type", "type: int64")), "unsupported NRRD type int64")
NSPACE = [l for l in NGOOD if not l.startswith("spacings")] + ["space: left-posterior-superior"]
case("nrrd_sheared.nrrd", nrrd(NSPACE + ["space directions: (1,0,0) (0.6,0.8,0) (0,0,1)"]), "cosine is 0.600000")
case("nrrd_unknown_space.nrrd", nrrd(NSPACE[:-1] + ["space: right-left-up", "space directions: (1,0,0) (0,1,0) (0,0,1)"]),
     "right-left-up")

# -------------------------------------------------------------------- NIfTI
def nii(dim=(3, 4, 3, 2, 1, 1, 1, 1), datatype=2, bitpix=8, pixdim=(1, 1, 1, 1, 1, 1, 1, 1),
        vox_offset=352.0, magic=b"n+1\0", sizeof=348, data=b"\x07" * 24, qform=None, sform=None):
    h = bytearray(352)
    if qform is not None:  # qform_code 1 and quatern_b, c, d (nifti1.h offsets)
        struct.pack_into("<h", h, 252, 1)
        struct.pack_into("<3f", h, 256, *qform)
    if sform is not None:  # sform_code 1 and srow_x, y, z
        struct.pack_into("<h", h, 254, 1)
        struct.pack_into("<12f", h, 280, *sform)
    struct.pack_into("<i", h, 0, sizeof)
    struct.pack_into("<8h", h, 40, *dim)
    struct.pack_into("<h", h, 70, datatype)
    struct.pack_into("<h", h, 72, bitpix)
    struct.pack_into("<8f", h, 76, *pixdim)
    struct.pack_into("<f", h, 108, vox_offset)
    h[344:348] = magic
    return bytes(h) + data

case("nifti_short_header.nii", nii()[:100], "shorter than the 348-byte")
case("nifti_bad_sizeof.nii", nii(sizeof=1234), "sizeof_hdr")
case("nifti_bad_magic.nii", nii(magic=b"xyz\0"), "bad magic")
case("nifti_truncated.nii", nii(data=b"\x07" * 3), "truncated")
case("nifti_bad_gzip.nii.gz", b"\x1f\x8b\x08\x00" + b"\x00" * 40, "gzip stream is corrupt")
case("nifti_zero_pixdim.nii", nii(pixdim=(1, 1, 0, 1, 1, 1, 1, 1)), "pixdim[2]")
case("nifti_int64.nii", nii(datatype=1024, bitpix=64), "unsupported NIfTI datatype 1024")
case("nifti_negative_dim.nii", nii(dim=(3, 4, -3, 2, 1, 1, 1, 1)), "dim[2] = -3")
case("nifti_qform_range.nii", nii(qform=(0.9, 0.9, 0.0)), "out of range")
case("nifti_sform_singular.nii", nii(sform=(1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0)), "singular")

# -------------------------------------------------------------------- NumPy
def npy(dict_text, data=b"\x07" * 24, version=1):
    pre = 10 if version == 1 else 12
    d = dict_text
    while (pre + len(d) + 1) % 64:
        d += " "
    d += "\n"
    size = struct.pack("<H", len(d)) if version == 1 else struct.pack("<I", len(d))
    return b"\x93NUMPY" + bytes([version, 0]) + size + d.encode() + data

case("npy_object.npy", npy("{'descr': '|O', 'fortran_order': False, 'shape': (2, 3, 4), }"), "object array")
case("npy_4d.npy", npy("{'descr': '|u1', 'fortran_order': False, 'shape': (1, 2, 3, 4), }"), "4 axes")
case("npy_truncated.npy", npy("{'descr': '<u2', 'fortran_order': False, 'shape': (2, 3, 4), }"), "truncated")
case("npy_bad_header.npy", npy("descr = u1"), "not a dict literal")
case("npy_version9.npy", npy("{}", version=1).replace(b"NUMPY\x01", b"NUMPY\x09"), "version 9.0")

# --------------------------------------------------------------------- TIFF
def tif(pages):
    """A little-endian baseline TIFF of uncompressed pages (w, h, bits, samples per pixel)."""
    out = bytearray(b"II*\0\0\0\0\0")
    link = 4  # where the next IFD's offset goes
    for (w, h, bits, spp) in pages:
        data = bytes(w * h * spp * bits // 8)
        data_at = len(out)
        out += data
        if len(out) % 2:
            out += b"\0"
        entries = [(256, 3, 1, w), (257, 3, 1, h), (258, 3, 1, bits), (259, 3, 1, 1),
                   (262, 3, 1, 1 if spp == 1 else 2), (273, 4, 1, data_at), (277, 3, 1, spp),
                   (278, 3, 1, h), (279, 4, 1, len(data))]
        ifd_at = len(out)
        struct.pack_into("<I", out, link, ifd_at)
        out += struct.pack("<H", len(entries))
        for tag, typ, count, value in entries:
            out += struct.pack("<HHII", tag, typ, count, value) if typ == 4 else struct.pack("<HHIHH", tag, typ, count, value, 0)
        link = len(out)
        out += b"\0\0\0\0"
    return bytes(out)

case("tiff_mixed_sizes.tif", tif([(4, 3, 16, 1), (5, 3, 16, 1)]), "page 1")
case("tiff_rgb.tif", tif([(4, 3, 8, 3)]), "grayscale")
case("tiff_not_tiff.tif", b"II*\0" + b"\xff" * 20, "not a readable TIFF")

# -------------------------------------------------------------------- DICOM
series = os.path.join(SUPPORT, "series5")
small = os.path.join(SUPPORT, "small_i16.nrrd")
with open(small, "wb") as f:
    f.write(nrrd(["type: int16", "dimension: 3", "sizes: 4 3 5", "spacings: 0.5 0.5 2",
                  "endian: little", "encoding: raw"], struct.pack("<60h", *range(-30, 30))))
subprocess.run([PRECAST, "convert", small, series + "/"], check=True, stdout=subprocess.DEVNULL)
slices = sorted(os.listdir(series))

def dicom_case(name, keep, needle, extra=None):
    d = os.path.join(CASES, name)
    os.makedirs(d)
    for s in keep:
        shutil.copy(os.path.join(series, s), d)
    if extra:
        extra(d)
    expected.append((name, needle))

dicom_case("dicom_missing_slice", slices[:2] + slices[3:], "missing slice(s)")
dicom_case("dicom_duplicate_slice", slices,
           "duplicate slice", lambda d: shutil.copy(os.path.join(series, slices[1]), os.path.join(d, "copy.dcm")))
dicom_case("dicom_not_dicom", [], "not a DICOM Part 10 file",
           lambda d: open(os.path.join(d, "readme.txt"), "w").write("not an image\n"))
def truncate(d):
    p = os.path.join(d, slices[1])
    b = open(p, "rb").read()
    open(p, "wb").write(b[: len(b) // 2])
dicom_case("dicom_truncated_slice", slices, slices[1], truncate)
def huge_length(d):
    # Found by the dicom fuzz target: an element claiming ~4 GB in a small
    # file made dicom-parser allocate all of it before failing.
    p = os.path.join(d, slices[0])
    b = bytearray(open(p, "rb").read())
    at = b.find(b"\xe0\x7f\x10\x00OW")  # (7FE0,0010) PixelData, explicit VR LE
    struct.pack_into("<I", b, at + 8, 0xFFFFFFF0)
    open(p, "wb").write(bytes(b))
dicom_case("dicom_huge_length", slices, "claims 4294967280 bytes", huge_length)
def deep(d):
    p = os.path.join(d, slices[0])
    b = bytearray(open(p, "rb").read())
    at = b.find(b"\xe0\x7f\x10\x00OW")
    # 40 nested undefined-length sequences in place of the pixel data.
    nest = b"".join(b"\x08\x00\x15\x11SQ\x00\x00\xff\xff\xff\xff" + b"\xfe\xff\x00\xe0\xff\xff\xff\xff" for _ in range(40))
    open(p, "wb").write(bytes(b[:at]) + nest)
dicom_case("dicom_deep_nesting", slices, "nested deeper than 32", deep)
dicom_case("dicom_empty", [], "no DICOM files",
           lambda d: open(os.path.join(d, ".gitkeep"), "w").close())

# JPEG Extended (precast's own decoder), damaged inside the JPEG stream of
# a file DCMTK encoded (tests/data/jpeg_extended), its length unchanged so
# that the DICOM structure stays valid.
JPX = open(os.path.join(ROOT, "tests", "data", "jpeg_extended", "gray12_37x21.dcm"), "rb").read()
def jpeg_patch(find, offset, replace):
    at = JPX.find(find)
    assert at > 0, find
    return JPX[: at + offset] + replace + JPX[at + offset + len(replace):]
case("dicom_jpeg_progressive.dcm", jpeg_patch(b"\xff\xc1", 0, b"\xff\xc2"), "progressive JPEG is not supported")
# An end-of-image marker 40 bytes into the scan's entropy-coded data.
case("dicom_jpeg_cut_scan.dcm", jpeg_patch(b"\xff\xda", 50, b"\xff\xd9"), "JPEG data ends after")

# ------------------------------------------------------------------- scenes
CAM = """[camera]
projection = "orthographic"
eye = [0.0, 0.0, 100.0]
up = [0.0, 1.0, 0.0]
height = 40.0
"""
ISO = """[[iso]]
value = 100.0
opacity = 1.0
thickness = 1.0
"""
ML = """[volume]
kind = "marschner-lobb"
size = 8
bits = 8
"""
case("scene_wrong_type.toml", ML + CAM + ISO + "[render]\nwidth = \"big\"\n", "invalid type")
case("scene_unknown_key.toml", ML + CAM + ISO + "[render]\nwidht = 64\n", "unknown field `widht`")
case("scene_missing_camera.toml", ML + ISO, "missing field `camera`")
case("scene_nan_eb.toml", ML + CAM + ISO + "[render]\neb = nan\n", "E_b")
case("scene_huge_volume.toml", ML.replace("size = 8", "size = 100000") + CAM + ISO, "exceed")
case("scene_bad_toml.toml", "[volume\nkind = 1\n", "TOML parse error")
case("scene_not_utf8.toml", b"description = \"\xff\"\n", "not UTF-8")
case("scene_missing_file.toml", '[volume]\nkind = "file"\npath = "../support/gone.mhd"\n' + CAM + ISO, "gone.mhd")
case("scene_signed_no_window.toml", '[volume]\nkind = "file"\npath = "../support/small_i16.nrrd"\n' + CAM + ISO,
     "i16 voxels need an explicit value window")
case("scene_raw_length.toml", '[volume]\nkind = "raw"\npath = "../support/small_i16.nrrd"\ndims = [4, 3, 5]\ntype = "u16"\n' + CAM + ISO,
     "longer than expected")
case("scene_bad_window.toml", '[volume]\nkind = "file"\npath = "../support/small_i16.nrrd"\nwindow = [5.0, 1.0]\n' + CAM + ISO,
     "hi > lo")
# Volumes beyond the host memory budget are streamed: the same checks at load,
# and a clear refusal from the CPU reference, which needs the whole volume.
case("scene_bad_host_budget.toml", '[volume]\nkind = "file"\npath = "../support/small_i16.nrrd"\nwindow = [0.0, 10.0]\nhost_memory_budget = "lots"\n' + CAM + ISO,
     "not a byte count")
case("scene_streamed_no_window.toml", '[volume]\nkind = "file"\npath = "../support/small_i16.nrrd"\nhost_memory_budget = 1\n' + CAM + ISO,
     "i16 voxels need an explicit value window")
case("scene_streamed_raw_length.toml", '[volume]\nkind = "raw"\npath = "../support/small_i16.nrrd"\ndims = [4, 3, 5]\ntype = "u16"\nhost_memory_budget = 1\n' + CAM + ISO,
     "longer than expected")
case("scene_streamed_cpu.toml", '[volume]\nkind = "file"\npath = "../support/small_i16.nrrd"\nwindow = [0.0, 10.0]\nhost_memory_budget = 1\n' + CAM + ISO.replace("100.0", "5.0"),
     "needs the whole 4x3x5 volume in host memory")
# Iso values are in the window's units: one beyond it is refused, not an
# invisible surface.
case("scene_iso_outside_window.toml", '[volume]\nkind = "file"\npath = "../support/small_i16.nrrd"\nwindow = [0.0, 10.0]\n' + CAM + ISO,
     "iso[0].value 100 lies outside the volume's values 0..=10")
# Transfer tables: bad points and presets name the field or the file.
with open(os.path.join(SUPPORT, "two_presets.json"), "w") as f:
    f.write('[{"Name": "A", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]}, {"Name": "B", "RGBPoints": [0, 1, 0, 0, 1, 0, 0, 1]}]\n')
with open(os.path.join(SUPPORT, "broken_preset.json"), "w") as f:
    f.write('[{"Name": "A", "RGBPoints": [0, 0, 0\n')
with open(os.path.join(SUPPORT, "broken.vp"), "w") as f:
    f.write("1\n1\n0.9\n0.1\n0.2\n10\n8 -3024 0 -16 zero 641 0.7 3071 0.7\n")
TF = ML + CAM + "[transfer]\n"
case("scene_transfer_unsorted.toml", TF + "opacity = [[10.0, 0.5], [5.0, 0.2]]\n", "increasing order")
case("scene_transfer_opacity_range.toml", TF + "opacity = [[0.0, 1.5]]\n", "outside [0, 1]")
case("scene_transfer_colour_range.toml", TF + "opacity = [[0.0, 0.5]]\ncolour = [[0.0, 0.5, 2.0, 0.0]]\n",
     "colour: colour [0.5, 2.0, 0.0] at 0 has a component outside [0, 1]")
case("scene_transfer_missing_name.toml", TF + 'preset = "../support/two_presets.json"\n', "name one")
case("scene_transfer_wrong_name.toml", TF + 'preset = "../support/two_presets.json"\nname = "C"\n',
     "no preset named 'C'")
case("scene_transfer_broken_preset.toml", TF + 'preset = "../support/broken_preset.json"\n', "broken_preset.json")
case("scene_transfer_broken_slicer.toml", TF + 'slicer = "../support/broken.vp"\n', "broken.vp")
case("scene_transfer_missing_preset.toml", TF + 'preset = "../support/gone.json"\n', "gone.json")
case("scene_transfer_unknown_builtin.toml", TF + 'builtin = "ct-lung"\n', "no built-in preset 'ct-lung'")
case("scene_transfer_and_iso.toml", TF + "opacity = [[0.0, 0.5]]\n" + ISO, "not both")
case("scene_no_classification.toml", ML + CAM, "or a [transfer] table")
case("scene_transfer_bad_space.toml", TF + 'opacity = [[0.0, 0.5]]\ncolour = [[0.0, 1.0, 1.0, 1.0]]\ncolour_space = "CMYK"\n',
     "colour_space: 'CMYK'")
case("scene_zero_size.toml", ML + CAM + ISO + "[render]\nwidth = 0\n", "image size must be 1..=16384")
case("scene_view_and_eye.toml", ML + CAM + 'view = "anterior"\n' + ISO, "leave out camera.eye")
case("scene_view_in_volume_space.toml", ML + '[camera]\nspace = "volume"\nview = "left"\n' + ISO, "patient-space view")
case("scene_unknown_view.toml", ML + '[camera]\nview = "frontal"\n' + ISO, "frontal")
with open(os.path.join(SUPPORT, "oblique.mha"), "wb") as f:
    f.write(mha(GOOD + ["TransformMatrix = 0.8 0.6 0 -0.6 0.8 0 0 0 1", LOCAL]))
case("scene_oblique_clip_box.toml", '[volume]\nkind = "file"\npath = "../support/oblique.mha"\n'
     + CAM.replace("[camera]", '[camera]\nspace = "patient"') + ISO + "[clip]\nmax = [1.0, 1.0, 1.0]\n", "oblique")
with open(os.path.join(SUPPORT, "nan_f32.nii"), "wb") as f:
    f.write(nii(datatype=16, bitpix=32, data=struct.pack("<24f", *([1.0] * 23 + [float("nan")]))))
case("scene_nan_voxels.toml", '[volume]\nkind = "file"\npath = "../support/nan_f32.nii"\nwindow = [0.0, 2.0]\n' + CAM + ISO,
     "voxel 23 is NaN")

with open(os.path.join(HERE, "EXPECTED.tsv"), "w") as f:
    f.write("# case\ttext its error must contain (generated by make_corpus.py)\n")
    for name, needle in expected:
        f.write(f"{name}\t{needle}\n")
print(f"{len(expected)} cases")
