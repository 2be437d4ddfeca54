#!/usr/bin/env python3
"""A second opinion on a volume file, written without our C++ readers, for their cross-check tests.

    independent_read.py --out-dir DIR [--nifti2 IN OUT]... VOLUME...
        first rewrites each NIfTI file IN as NIfTI-2 file OUT with nibabel; then for the n-th VOLUME (a file,
        or a DICOM series folder) prints one line of JSON with its geometry in LPS millimetres and writes every
        voxel as little-endian float64, i fastest, to DIR/n.raw

One process reads them all: importing numpy and nibabel costs more than reading a volume.

NIfTI goes through nibabel, DICOM through pydicom (its GDCM handler decodes JPEG 2000), NRRD through a parse
of the format written here with numpy, checked against teem's `unu` where it is installed.
Exit code 77 means a needed Python module is missing (the test then skips).
"""
import gzip
import json
import os
import shutil
import subprocess
import sys
import tempfile

try:
    import numpy as np
except ImportError:
    print("missing python module numpy", file=sys.stderr)
    sys.exit(77)


def need(module):
    try:
        return __import__(module)
    except ImportError:
        print("missing python module " + module, file=sys.stderr)
        sys.exit(77)


def geometry_from_affine(lps, shape):
    """Spacing, unit directions and origin of a 4x4 index-to-LPS affine."""
    cols = lps[:3, :3]
    spacing = np.linalg.norm(cols, axis=0)
    direction = cols / spacing
    return {
        "size": [int(s) for s in shape],
        "spacing": spacing.tolist(),
        "origin": lps[:3, 3].tolist(),
        "direction": direction.reshape(-1).tolist(),  # row-major
    }


def read_nifti(path):
    nib = need("nibabel")
    img = nib.load(path)
    data = np.asanyarray(img.dataobj)  # applies scl_slope / scl_inter
    while data.ndim > 3 and data.shape[-1] == 1:
        data = data[..., 0]
    if data.ndim != 3:
        raise SystemExit("not a 3-D image: shape %s" % (data.shape,))
    ras_to_lps = np.diag([-1.0, -1.0, 1.0, 1.0])
    geo = geometry_from_affine(ras_to_lps @ img.affine, data.shape)
    geo["format"] = "nifti%d" % (2 if isinstance(img, nib.Nifti2Image) else 1)
    return geo, data


NRRD_TYPES = {
    "int8": "i1", "int8_t": "i1", "signed char": "i1",
    "uint8": "u1", "uint8_t": "u1", "uchar": "u1", "unsigned char": "u1",
    "int16": "i2", "int16_t": "i2", "short": "i2", "short int": "i2", "signed short": "i2", "signed short int": "i2",
    "uint16": "u2", "uint16_t": "u2", "ushort": "u2", "unsigned short": "u2", "unsigned short int": "u2",
    "int32": "i4", "int32_t": "i4", "int": "i4", "signed int": "i4",
    "uint32": "u4", "uint32_t": "u4", "uint": "u4", "unsigned int": "u4",
    "float": "f4", "double": "f8",
}


def parse_vector(text):
    text = text.strip()
    if text == "none":
        return None
    assert text[0] == "(" and text[-1] == ")", text
    return [float(x) for x in text[1:-1].split(",")]


def read_nrrd(path):
    with open(path, "rb") as f:
        raw = f.read()
    lines = []
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            line, pos = raw[pos:], len(raw)
        else:
            line, pos = raw[pos:end], end + 1
        line = line.decode("latin-1").rstrip("\r")
        if not line:
            break
        lines.append(line)
        if end < 0:
            break
    assert lines[0].startswith("NRRD"), "not NRRD"
    fields = {}
    for line in lines[1:]:
        if line.startswith("#") or ":=" in line:
            continue
        key, value = line.split(":", 1)
        fields[key.strip()] = value.strip()
    dim = int(fields["dimension"])
    sizes = [int(s) for s in fields["sizes"].split()]
    dtype = np.dtype(NRRD_TYPES[fields["type"]])
    if dtype.itemsize > 1:
        dtype = dtype.newbyteorder(">" if fields.get("endian") == "big" else "<")
    count = int(np.prod(sizes))
    if "data file" in fields or "datafile" in fields:
        name = fields.get("data file", fields.get("datafile"))
        with open(os.path.join(os.path.dirname(path), name), "rb") as f:
            payload = f.read()
    else:
        payload = raw[pos:]
    encoding = fields["encoding"]
    if encoding in ("gzip", "gz"):
        payload = gzip.decompress(payload)
    elif encoding != "raw":
        raise SystemExit("encoding " + encoding)
    payload = payload[int(fields.get("byte skip", "0")):]
    assert len(payload) == count * dtype.itemsize, "data size"
    data = np.frombuffer(payload, dtype=dtype).reshape(sizes, order="F")

    space = fields.get("space", "left-posterior-superior").lower()
    flips = {"left-posterior-superior": [1, 1, 1], "lps": [1, 1, 1],
             "right-anterior-superior": [-1, -1, 1], "ras": [-1, -1, 1],
             "left-anterior-superior": [1, -1, 1], "las": [1, -1, 1]}[space]
    affine = np.eye(4)
    if "space directions" in fields:
        vectors = [parse_vector(v) for v in fields["space directions"].replace(") (", ")|(").replace("none ", "none|")
                   .split("|")]
        spatial = [i for i, v in enumerate(vectors) if v is not None]
        for c, axis in enumerate(spatial):
            affine[:3, c] = np.array(vectors[axis]) * flips
    else:
        spacings = [float(s) for s in fields.get("spacings", " ".join(["1"] * dim)).split()]
        spatial = list(range(3))
        for c in range(3):
            affine[c, c] = spacings[c] * flips[c]
    if "space origin" in fields:
        affine[:3, 3] = np.array(parse_vector(fields["space origin"])) * flips
    data = data.reshape([sizes[a] for a in spatial], order="F")
    geo = geometry_from_affine(affine, data.shape)
    geo["format"] = "nrrd"

    unu = shutil.which("teem-unu") or shutil.which("unu")
    if unu:
        # teem decodes the same file; its raw voxels must be ours, byte for byte.
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "x.nhdr")
            subprocess.run([unu, "save", "-f", "nrrd", "-e", "raw", "-en", "little", "-i", path, "-o", out],
                           check=True)
            with open(os.path.join(tmp, "x.raw"), "rb") as f:
                theirs = np.frombuffer(f.read(), dtype=dtype.newbyteorder("<"))
            if not np.array_equal(theirs, data.reshape(-1, order="F")):
                raise SystemExit("teem's unu decodes different voxels")
        geo["unu"] = True
    return geo, data


def read_dicom(folder):
    pydicom = need("pydicom")
    need("gdcm")  # pydicom's handler for JPEG 2000
    slices = []
    for name in sorted(os.listdir(folder)):
        p = os.path.join(folder, name)
        if os.path.isfile(p):
            try:
                slices.append(pydicom.dcmread(p))
            except pydicom.errors.InvalidDicomError:
                pass
    iop = np.array(slices[0].ImageOrientationPatient, dtype=float)
    row, col = iop[:3], iop[3:]
    normal = np.cross(row, col)
    slices.sort(key=lambda s: float(np.dot(np.array(s.ImagePositionPatient, dtype=float), normal)))
    planes = []
    for s in slices:
        values = s.pixel_array.astype(np.float64) * float(getattr(s, "RescaleSlope", 1)) + \
            float(getattr(s, "RescaleIntercept", 0))
        planes.append(values.T)  # pixel_array is (rows, columns); index i runs along a row
    data = np.stack(planes, axis=2)
    first = np.array(slices[0].ImagePositionPatient, dtype=float)
    last = np.array(slices[-1].ImagePositionPatient, dtype=float)
    ps = [float(x) for x in slices[0].PixelSpacing]
    affine = np.eye(4)
    affine[:3, 0] = row * ps[1]
    affine[:3, 1] = col * ps[0]
    affine[:3, 2] = (last - first) / (len(slices) - 1)
    affine[:3, 3] = first
    geo = geometry_from_affine(affine, data.shape)
    geo["format"] = "dicom"
    return geo, data


def main(argv):
    if len(argv) < 4 or argv[1] != "--out-dir":
        print(__doc__, file=sys.stderr)
        return 2
    out_dir = argv[2]
    args = argv[3:]
    while len(args) >= 3 and args[0] == "--nifti2":
        nib = need("nibabel")
        img = nib.load(args[1])
        out = nib.Nifti2Image(np.asanyarray(img.dataobj), img.affine, None)
        out.header.set_qform(img.affine, code=1)
        out.header.set_sform(img.affine, code=1)
        nib.save(out, args[2])
        args = args[3:]
    for n, path in enumerate(args):
        lower = path.lower()
        if os.path.isdir(path):
            geo, data = read_dicom(path)
        elif lower.endswith((".nii", ".nii.gz")):
            geo, data = read_nifti(path)
        elif lower.endswith((".nrrd", ".nhdr")):
            geo, data = read_nrrd(path)
        else:
            print("unknown format: " + path, file=sys.stderr)
            return 2
        np.asarray(data, dtype="<f8").reshape(-1, order="F").tofile(os.path.join(out_dir, "%d.raw" % n))
        geo["path"] = path
        print(json.dumps(geo), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
