#!/usr/bin/env python3
"""Writes a NIfTI scan as a DICOM series (one uncompressed CT slice a file), for the tests that read the same scan
through another format and expect the same result in world coordinates.

    write_dicom_series.py SCAN.nii[.gz] OUT_DIR

Slices are the NIfTI's third axis; ImageOrientationPatient, ImagePositionPatient and PixelSpacing come from its
affine turned from RAS into LPS, so any orientation (oblique too) survives. Values are written as int16 with
RescaleSlope 1 and RescaleIntercept 0. Exit code 77 means a needed Python module is missing (the test then skips).
"""
import os
import sys

try:
    import numpy as np
    import nibabel as nib
    import pydicom
    from pydicom.dataset import Dataset, FileDataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
except ImportError as e:
    print("missing python module: %s" % e, file=sys.stderr)
    sys.exit(77)


def main():
    src, out = sys.argv[1], sys.argv[2]
    img = nib.load(src)
    data = np.asarray(img.dataobj).astype(np.int16)
    affine = np.diag([-1.0, -1.0, 1.0, 1.0]) @ img.affine  # RAS -> LPS
    lin = affine[:3, :3]
    spacing = np.linalg.norm(lin, axis=0)
    dirs = lin / spacing
    os.makedirs(out, exist_ok=True)
    series, study, frame = generate_uid(), generate_uid(), generate_uid()
    for k in range(data.shape[2]):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = FileDataset(None, {}, file_meta=meta, preamble=b"\0" * 128)
        ds.SOPClassUID = meta.MediaStorageSOPClassUID
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.Modality = "CT"
        ds.StudyInstanceUID, ds.SeriesInstanceUID, ds.FrameOfReferenceUID = study, series, frame
        ds.InstanceNumber = k + 1
        # Rows run along the second axis (j), columns along the first (i).
        ds.Rows, ds.Columns = data.shape[1], data.shape[0]
        ds.PixelSpacing = [float(spacing[1]), float(spacing[0])]
        ds.SliceThickness = float(spacing[2])
        ds.ImageOrientationPatient = [float(x) for x in list(dirs[:, 0]) + list(dirs[:, 1])]
        ds.ImagePositionPatient = [float(x) for x in affine[:3, :3] @ [0, 0, k] + affine[:3, 3]]
        ds.SamplesPerPixel = 1
        ds.PhotometricInterpretation = "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
        ds.RescaleIntercept, ds.RescaleSlope = 0, 1
        ds.PixelData = np.ascontiguousarray(data[:, :, k].T).tobytes()
        ds.is_little_endian, ds.is_implicit_VR = True, False
        ds.save_as(os.path.join(out, "slice%04d.dcm" % k), write_like_original=False)


if __name__ == "__main__":
    main()
