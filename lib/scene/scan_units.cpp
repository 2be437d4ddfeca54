#include "scene/scan_units.h"

#include "segment/airway.h"

namespace ve {

double ScanUnits::level(double hu, double windowed_fraction) const {
  return hounsfield ? hu + hounsfield_offset : lo + windowed_fraction * (hi - lo);
}

nlohmann::json ScanUnits::json() const {
  return {{"hounsfield", hounsfield}, {"hounsfield_offset", hounsfield_offset}, {"value_range", {lo, hi}}};
}

ScanUnits scan_units(const Volume& ct) {
  ScanUnits u;
  const auto [lo, hi] = ct.value_range();
  u.lo = lo;
  u.hi = hi;
  u.hounsfield_offset = lo <= -500 ? 0.0 : stored_hounsfield_offset(ct, lo, hi);
  u.hounsfield = lo <= -500 || u.hounsfield_offset != 0;
  return u;
}

}  // namespace ve
