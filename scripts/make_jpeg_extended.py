"""Makes tests/data/jpeg_extended: DICOM files in JPEG Extended (Process 2 &
4, 1.2.840.10008.1.2.4.51) encoded by DCMTK's dcmcjpeg, each beside the
pixels DCMTK's own decoder (dcmdjpeg, libijg12/libijg8) gives back, as
.npy. tests/dicom_jpeg.rs reads the DICOM files with precast and compares
them with those pixels: an independent encoder and decoder, so the test
checks precast's decoder, not a round trip through itself.

Lossy JPEG decoders may differ by one level in a sample (the inverse DCT's
rounding is the decoder's). How far two established decoders differ on the
same files is written to libjpeg_off.tsv: the samples in which pydicom's
decoder (pylibjpeg-libjpeg, needed for this) and DCMTK's differ. The test
holds precast to at most that many samples one level off DCMTK's.

Needs pydicom and numpy (any recent version) and DCMTK (Debian: dcmtk).
Run from the repository root: python3 scripts/make_jpeg_extended.py
"""

import pathlib
import subprocess
import tempfile

import numpy as np
import pydicom
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, generate_uid

OUT = pathlib.Path("tests/data/jpeg_extended")


def image(frames: int, rows: int, cols: int, bits: int, seed: int) -> np.ndarray:
    """Smooth ramps, a disc with a hard edge and some noise, over the full
    range of `bits`: flat, smooth and busy blocks, and edge blocks cut by
    the image border."""
    rng = np.random.default_rng(seed)
    f, y, x = np.mgrid[0:frames, 0:rows, 0:cols].astype(np.float64)
    top = (1 << bits) - 1
    v = 0.45 * top * (x / max(cols - 1, 1)) + 0.2 * top * (y / max(rows - 1, 1))
    disc = (x - 0.6 * cols) ** 2 + (y - 0.4 * rows) ** 2 < (0.3 * min(rows, cols)) ** 2
    v = v + 0.3 * top * disc + 0.04 * top * f + rng.normal(0, 0.01 * top, v.shape)
    return np.clip(np.round(v), 0, top).astype(np.uint16 if bits > 8 else np.uint8)


def write(path: pathlib.Path, pixels: np.ndarray, bits: int) -> None:
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.7"
    meta.MediaStorageSOPInstanceUID = generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.StudyInstanceUID, ds.SeriesInstanceUID = generate_uid(), generate_uid()
    ds.Modality = "OT"
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    frames, ds.Rows, ds.Columns = pixels.shape
    if frames > 1:
        ds.NumberOfFrames = frames
    ds.BitsAllocated = 16 if bits > 8 else 8
    ds.BitsStored = bits
    ds.HighBit = bits - 1
    ds.PixelRepresentation = 0
    ds.PixelSpacing = [0.5, 0.75]
    ds.ImagePositionPatient = [0, 0, 0]
    ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
    if frames > 1:
        # Each frame's place (PS3.3 C.7.6.16.2.3), 1 mm apart.
        def frame(f: int) -> Dataset:
            pos = Dataset()
            pos.ImagePositionPatient = [0, 0, f]
            item = Dataset()
            item.PlanePositionSequence = [pos]
            return item

        ds.PerFrameFunctionalGroupsSequence = [frame(f) for f in range(frames)]
    ds.PixelData = pixels.tobytes()
    ds.save_as(path, enforce_file_format=True)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    cases = [
        # name, frames, rows, cols, bits, dcmcjpeg options
        ("gray12_37x21", 1, 21, 37, 12, ["+q", "90"]),
        ("gray12_q50_frames", 3, 24, 20, 12, ["+q", "50", "+fs", "1"]),
        ("gray8_extended", 1, 16, 29, 8, ["+q", "75"]),
    ]
    import pylibjpeg  # noqa: F401  (pydicom's JPEG plug-in, for libjpeg_off.tsv)

    off = ["# case\tsamples in which pydicom (pylibjpeg-libjpeg) and DCMTK differ (by one level)"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for name, frames, rows, cols, bits, opts in cases:
            px = image(frames, rows, cols, bits, seed=len(name))
            plain, dcm, back = tmp / f"{name}.raw.dcm", OUT / f"{name}.dcm", tmp / f"{name}.back.dcm"
            write(plain, px, bits)
            subprocess.run(["dcmcjpeg", "+ee", *opts, str(plain), str(dcm)], check=True)
            assert pydicom.dcmread(dcm).file_meta.TransferSyntaxUID == "1.2.840.10008.1.2.4.51"
            subprocess.run(["dcmdjpeg", str(dcm), str(back)], check=True)
            ref = pydicom.dcmread(back).pixel_array.reshape(frames, rows, cols)
            np.save(OUT / f"{name}.dcmtk.npy", ref.astype(np.uint16))
            other = pydicom.dcmread(dcm).pixel_array.reshape(frames, rows, cols).astype(int)
            d = np.abs(other - ref.astype(int))
            assert d.max() <= 1, f"{name}: pydicom and DCMTK differ by {d.max()}"
            off.append(f"{name}\t{int((d > 0).sum())}")
            err = np.abs(ref.astype(int) - px.astype(int))
            print(f"{name}: {frames}x{rows}x{cols} {bits}-bit, {dcm.stat().st_size} bytes, "
                  f"lossy error max {err.max()}, mean {err.mean():.2f}")
    (OUT / "libjpeg_off.tsv").write_text("\n".join(off) + "\n")


if __name__ == "__main__":
    main()
