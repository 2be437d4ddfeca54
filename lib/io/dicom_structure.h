// A walk over a DICOM file's data elements that checks every length against the file before GDCM reads it.
// Debian's GDCM is built with assertions on: a file cut inside its header aborts the process from inside
// gdcm::FileMetaInformation or ExplicitDataElement instead of failing the read. This walk refuses such a file
// with an InputError first.
#pragma once

#include <string>

namespace ve::io {

// Walks the meta group and the data set (explicit or implicit VR, little or big endian; sequences and
// encapsulated pixel data of undefined length, nested to a bounded depth). Deflated data sets are checked up to
// their start.
// - A Part 10 file (128-byte preamble and "DICM") whose element header or value runs past the end of the file, or
//   of its item, throws InputError(file, ...).
// - A file without the magic (an old ACR-NEMA style file, or not DICOM at all) is walked as a bare data set from
//   its first byte: the result says whether it walked cleanly, and a file that does not is no DICOM to pass on.
bool check_dicom_structure(const std::string& file);

}  // namespace ve::io
