// Transparent huge pages for the buffers of a clinical-size scan. A 67 M-voxel scan's volumes and scratch arrays
// are hundreds of MB each: on 4 KiB pages every first touch is a page fault and every random access (a flood's
// neighbours, a z pass) a likely TLB miss; on 2 MiB pages both fall 512-fold. Debian's kernels default to THP
// "madvise", so a buffer gets huge pages only when asked before it is first touched. Measured on this project's
// machine: inflating the 66 M-voxel stand-in took 0.65 s user + 0.45 s sys on small pages, 0.31 s + 0.02 s on huge
// ones (lib/io/README.md).
#pragma once
#include <cstddef>
#include <vector>

namespace ve {

// A hint for [p, p + bytes): huge pages where the kernel has them. Buffers under a few MiB are left alone.
void advise_huge_pages(void* p, std::size_t bytes);

// A fresh vector of n copies of `value`, its storage advised before the fill touches it.
template <class T>
std::vector<T> huge_vector(std::size_t n, const T& value = T{}) {
  std::vector<T> v;
  v.reserve(n);
  advise_huge_pages(v.data(), n * sizeof(T));
  v.resize(n, value);
  return v;
}

}  // namespace ve
