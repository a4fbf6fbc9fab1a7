#!/usr/bin/env python3
"""Reads the test images pydicom and nibabel ship with precast and with
those libraries, and compares the voxel values.

Needs pydicom, nibabel and numpy (`python3 -m venv v && v/bin/pip install
pydicom nibabel numpy`) and a built precast (`cargo build --release`):

    v/bin/python scripts/check_test_data.py [--precast target/release/precast] [--json out.json]

For every DICOM file in pydicom's package data and every NIfTI file in
nibabel's test data, the library decodes the image (pydicom: the pixel
array through the modality LUT; nibabel: the scaled data array); files the
library cannot decode to a 2-D, 3-D or 4-D array of numbers are skipped.
precast converts the same file to a `.npy` (`precast convert FILE
OUT.npy`: physical values, x fastest in memory, a C-order (z, y, x)
array) and the two arrays are compared value for value (a 4-D NIfTI is
compared as its first volume, `--frame 0`). A file precast refuses must fail with exit status 1 and
one `error:` line, which is recorded.

Prints one line per file and a summary: equal, equal_idct (lossy DCT JPEG
within one stored level, as decoders' inverse DCTs round differently),
different (with the largest difference), refused (with the reason), skipped. Exit status 1 if any file
differs or any refusal is not one clear line; refusals themselves are
expected (formats precast does not read yet) and counted.
"""
import argparse, glob, json, os, subprocess, sys, tempfile

import numpy as np


def dicom_files():
    import pydicom.data
    root = os.path.dirname(pydicom.data.__file__)
    for p in sorted(glob.glob(os.path.join(root, "test_files", "**", "*"), recursive=True)):
        if os.path.isfile(p) and not p.endswith((".py", ".pyc", ".json", ".txt", ".gz", ".bz2", ".zip")):
            yield p


def nifti_files():
    import nibabel
    root = os.path.join(os.path.dirname(nibabel.__file__), "tests", "data")
    for p in sorted(glob.glob(os.path.join(root, "*.nii")) + glob.glob(os.path.join(root, "*.nii.gz"))):
        yield p


def decode_dicom(path):
    import pydicom
    from pydicom.pixels import apply_modality_lut
    ds = pydicom.dcmread(path)
    if "PixelData" not in ds or ds.get("SamplesPerPixel", 1) != 1:
        return None, "no grayscale pixel data"
    a = ds.pixel_array
    if a.ndim not in (2, 3) or a.dtype.kind not in "iuf":
        return None, f"array of {a.ndim} axes, dtype {a.dtype}"
    a = np.asarray(apply_modality_lut(a, ds), dtype=np.float64)
    if "DoseGridScaling" in ds and "RescaleSlope" not in ds:
        # RT Dose: stored values times Dose Grid Scaling are Gy (PS3.3
        # C.8.8.3), which the modality LUT leaves out.
        a = a * float(ds.DoseGridScaling)
    # precast: x = column (fastest), y = row, z = frame.
    return (a[np.newaxis] if a.ndim == 2 else a), None


def scaled(path):
    import nibabel
    d = nibabel.load(path).dataobj  # nibabel moves scl_* here at load
    slope, inter = float(getattr(d, "slope", 1.0)), float(getattr(d, "inter", 0.0))
    return (slope, inter) != (1.0, 0.0)


def four_d(path):
    import nibabel
    return len(nibabel.load(path).shape) == 4


def decode_nifti(path):
    import nibabel
    img = nibabel.load(path)
    a = np.asanyarray(img.dataobj)
    if a.ndim not in (2, 3, 4) or a.dtype.kind not in "iuf":
        return None, f"array of {a.ndim} axes, dtype {a.dtype}"
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 4:
        a = a[..., 0]  # precast: --frame 0
    if a.ndim == 2:
        a = a[..., np.newaxis]
    # nibabel indexes (i, j, k); precast's .npy is (k, j, i).
    return a.transpose(2, 1, 0), None


def precast_read(exe, path, tmp, frame=None):
    out = os.path.join(tmp, "v.npy")
    if os.path.exists(out):
        os.remove(out)
    extra = ["--frame", str(frame)] if frame is not None else []
    r = subprocess.run([exe, "-q", "convert", path, out] + extra, capture_output=True, text=True)
    if r.returncode != 0:
        lines = [l for l in r.stderr.splitlines() if l.strip()]
        clear = r.returncode == 1 and len(lines) >= 1 and lines[0].startswith("error: ") and "panicked" not in r.stderr
        return None, (lines[0] if lines else f"exit {r.returncode}"), clear
    return np.asarray(np.load(out), dtype=np.float64), None, True


def dct_jpeg(path):
    """Whether a DICOM file holds lossy DCT JPEG (baseline or extended)."""
    import pydicom
    ts = pydicom.dcmread(path, stop_before_pixels=True).file_meta.TransferSyntaxUID
    return ts in ("1.2.840.10008.1.2.4.50", "1.2.840.10008.1.2.4.51")


def dicom_slope(path):
    import pydicom
    return abs(float(pydicom.dcmread(path, stop_before_pixels=True).get("RescaleSlope", 1) or 1))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--precast", default=os.path.join(os.path.dirname(__file__), "..", "target", "release", "precast"))
    ap.add_argument("--json")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind, files, decode in [("dicom", dicom_files(), decode_dicom), ("nifti", nifti_files(), decode_nifti)]:
            for path in files:
                name = os.path.relpath(path)
                try:
                    want, why = decode(path)
                except Exception as e:  # the library cannot decode it: not a case
                    want, why = None, f"{type(e).__name__}: {str(e)[:80]}"
                if want is None:
                    rows.append({"kind": kind, "file": name, "result": "skipped", "why": why})
                    continue
                frame = 0 if kind == "nifti" and four_d(path) else None
                got, err, clear = precast_read(args.precast, path, tmp, frame)
                if got is None:
                    rows.append({"kind": kind, "file": name, "result": "refused" if clear else "unclear",
                                 "why": err})
                elif got.shape != want.shape:
                    rows.append({"kind": kind, "file": name, "result": "different",
                                 "why": f"shape {got.shape} against {want.shape}"})
                else:
                    same = np.array_equal(got, want, equal_nan=True)
                    diff = float(np.nanmax(np.abs(got - want))) if got.size else 0.0
                    # NIfTI's scl_slope / scl_inter are f32: precast reads
                    # them as their shortest decimal (0.1, not 0.100000001),
                    # nibabel as the f32, so scaled values agree to f32
                    # precision only.
                    close = kind == "nifti" and scaled(path) and np.allclose(got, want, rtol=1e-6, atol=0)
                    # Lossy DCT JPEG: the inverse DCT's rounding is the
                    # decoder's (T.81 A.3.3, IEEE 1180's peak error of one
                    # level), so decoders agree to one stored level, the
                    # rescale slope in physical values.
                    idct = (kind == "dicom" and dct_jpeg(path)
                            and diff <= dicom_slope(path) * (1 + 1e-9))
                    result = ("equal" if same else "equal_f32_rescale" if close
                              else "equal_idct" if idct else "different")
                    if result == "equal_idct":
                        off = int(np.sum(got != want))
                        rows.append({"kind": kind, "file": name, "result": result,
                                     "why": f"{off} of {got.size} samples one level apart"})
                        r = rows[-1]
                        print(f"{r['result']:9} {r['file']}  {r['why']}")
                        continue
                    rows.append({"kind": kind, "file": name, "result": result,
                                 "why": "" if same else f"largest difference {diff:g}"})
                r = rows[-1]
                print(f"{r['result']:9} {r['file']}  {r['why']}")
    summary = {}
    for r in rows:
        key = f"{r['kind']} {r['result']}"
        summary[key] = summary.get(key, 0) + 1
    print(json.dumps(summary, indent=1, sort_keys=True))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"summary": summary, "files": rows}, f, indent=1)
    bad = [r for r in rows if r["result"] in ("different", "unclear")]
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
