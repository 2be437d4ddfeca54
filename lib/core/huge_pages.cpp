#include "core/huge_pages.h"

#include <sys/mman.h>

#include <cstdint>

namespace ve {

void advise_huge_pages(void* p, std::size_t bytes) {
  constexpr std::size_t kHuge = std::size_t{2} << 20;
  if (p == nullptr || bytes < 2 * kHuge) return;
  // madvise wants page-aligned ranges; the kernel then uses huge pages for the 2 MiB-aligned parts.
  const auto begin = (reinterpret_cast<std::uintptr_t>(p) + 4095) & ~std::uintptr_t{4095};
  const auto end = (reinterpret_cast<std::uintptr_t>(p) + bytes) & ~std::uintptr_t{4095};
#ifdef MADV_HUGEPAGE
  if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // a hint: failure is harmless
#else
  (void)begin, (void)end;
#endif
}

}  // namespace ve
