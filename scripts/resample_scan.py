#!/usr/bin/env python3
"""A clinical-size stand-in from a bundled scan: resampled trilinearly to a finer isotropic spacing, with Gaussian
noise added, written as NIfTI (gzip). For the scale benchmarks (a 0.5 mm chest CT has 60 to 200 M voxels).

    resample_scan.py IN.nii[.gz] OUT.nii.gz (--spacing-mm 0.5 | --shape 512,512,600) [--noise-hu 20] [--seed 1]

--shape: that many voxels on each axis over the same extent (the voxel centres of the first and last voxels kept),
e.g. 512,512,600 for the size class of a clinical chest CT whatever the input's aspect; spacings then differ by axis.

Exit code 77 means numpy or nibabel is missing.
"""
import argparse
import sys

try:
    import numpy as np
    import nibabel as nib
except ImportError as e:
    print("missing python module: %s" % e, file=sys.stderr)
    sys.exit(77)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("input")
    ap.add_argument("output")
    size = ap.add_mutually_exclusive_group(required=True)
    size.add_argument("--spacing-mm", type=float)
    size.add_argument("--shape", help="NX,NY,NZ")
    ap.add_argument("--noise-hu", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    img = nib.load(a.input)
    data = np.asarray(img.dataobj).astype(np.float32)
    old = np.linalg.norm(img.affine[:3, :3], axis=0)
    if a.shape:
        shape = [int(v) for v in a.shape.split(",")]
        if len(shape) != 3 or min(shape) < 2:
            sys.exit("--shape %s: expected three sizes of at least 2, e.g. 512,512,600" % a.shape)
        factor = np.array([(m - 1) / (n - 1) for m, n in zip(shape, data.shape)])
    else:
        factor = old / a.spacing_mm
        shape = [int(round(n * f - (f - 1))) for n, f in zip(data.shape, factor)]  # voxel centres kept on the old extent
    coords = [np.arange(n) / f for n, f in zip(shape, factor)]
    out = np.empty(shape, dtype=np.int16)
    rng = np.random.default_rng(a.seed)
    i0 = np.minimum(np.floor(coords[0]).astype(int), data.shape[0] - 2)
    fx = (coords[0] - i0).astype(np.float32)[:, None]
    j0 = np.minimum(np.floor(coords[1]).astype(int), data.shape[1] - 2)
    fy = (coords[1] - j0).astype(np.float32)[None, :]
    for k, z in enumerate(coords[2]):  # one output slice at a time keeps memory at a few slices
        k0 = min(int(np.floor(z)), data.shape[2] - 2)
        fz = np.float32(z - k0)
        plane = data[:, :, k0] * (1 - fz) + data[:, :, k0 + 1] * fz
        rows = plane[i0, :] * (1 - fx) + plane[i0 + 1, :] * fx
        s = rows[:, j0] * (1 - fy) + rows[:, j0 + 1] * fy
        if a.noise_hu > 0:
            s = s + rng.normal(0, a.noise_hu, s.shape).astype(np.float32)
        out[:, :, k] = np.clip(np.rint(s), -32768, 32767)
    affine = img.affine.copy()
    affine[:3, :3] = img.affine[:3, :3] / factor
    nib.save(nib.Nifti1Image(out, affine), a.output)
    spacing = old / factor
    print("%s: %d x %d x %d voxels of %.3f x %.3f x %.3f mm (%.1f M)" % (a.output, shape[0], shape[1], shape[2],
                                                                       *spacing, np.prod(shape) / 1e6))


if __name__ == "__main__":
    main()
