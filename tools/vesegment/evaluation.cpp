// vesegment synth, sweep and dice: evaluation subcommands (synthetic lesions and noise, iso-surface sweeps of a
// field, Dice overlap), used by the tests and the stability scripts.
#include "vesegment/common.h"

namespace vesegment {

namespace {

// --- synth: a synthetic lesion and noise, for tests and the stability study -----------------------------------

struct SynthArgs {
  std::string input, output, truth, sphere, report;
  bool world = false;
  double radius_mm = 8, hu = 60, sphere_noise = 0, noise = 0;
  uint64_t seed = 1;
};

void run_synth(const SynthArgs& a) {
  ve::RunClock clock;
  check_outputs({a.output, a.truth, a.report}, {a.input});
  if (a.sphere.empty() && !a.truth.empty()) throw ve::UsageError("--truth needs --sphere");
  if (a.radius_mm <= 0 || a.sphere_noise < 0 || a.noise < 0)
    throw ve::UsageError("--radius-mm must be positive and noise levels not negative");
  const ve::Volume ct = ve::read_volume(a.input);
  const ve::Grid& g = ct.grid();
  ve::Volume out(g, ve::is_float(ct.type()) ? ct.type() : ve::ScalarType::Float32);
  const int64_t n = g.voxel_count();
  for (int64_t i = 0; i < n; ++i) out.set_value(i, ct.value(i));
  std::mt19937_64 rng(a.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  ve::Volume truth(g, ve::ScalarType::UInt8);
  json rep = {{"command", "synth"}, {"input", a.input}, {"output", a.output}};
  if (!a.sphere.empty()) {
    const auto p = parse_triple(a.sphere, "--sphere");
    const ve::Vec3 c = a.world ? g.world_to_index({p[0], p[1], p[2]}) : ve::Vec3{p[0], p[1], p[2]};
    if (!g.contains_index(c)) throw ve::UsageError("--sphere centre lies outside the volume");
    const ve::Mat3 m = g.index_to_world_linear();
    auto dist = [&](double di, double dj, double dk) {
      double s = 0;
      for (int r = 0; r < 3; ++r) {
        const double w = m[r * 3] * di + m[r * 3 + 1] * dj + m[r * 3 + 2] * dk;
        s += w * w;
      }
      return std::sqrt(s);
    };
    int64_t lo[3], hi[3];
    for (int ax = 0; ax < 3; ++ax) {
      const double reach = a.radius_mm / g.spacing[ax] + 2;
      lo[ax] = std::max<int64_t>(0, static_cast<int64_t>(std::floor(c[ax] - reach)));
      hi[ax] = std::min<int64_t>(g.size[ax] - 1, static_cast<int64_t>(std::ceil(c[ax] + reach)));
    }
    // Partial volume from 4x4x4 sub-samples, so the sphere has a realistic blurred edge; the truth is the set of
    // voxels at least half covered.
    int64_t voxels = 0;
    for (int64_t k = lo[2]; k <= hi[2]; ++k)
      for (int64_t j = lo[1]; j <= hi[1]; ++j)
        for (int64_t i = lo[0]; i <= hi[0]; ++i) {
          int covered = 0;
          for (int s = 0; s < 64; ++s) {
            const double di = i + ((s & 3) + 0.5) / 4 - 0.5 - c[0], dj = j + (((s >> 2) & 3) + 0.5) / 4 - 0.5 - c[1],
                         dk = k + ((s >> 4) + 0.5) / 4 - 0.5 - c[2];
            covered += dist(di, dj, dk) <= a.radius_mm;
          }
          if (covered == 0) continue;
          const double f = covered / 64.0;
          const int64_t v = g.linear_index(i, j, k);
          const double lesion = a.hu + a.sphere_noise * gauss(rng);
          out.set_value(v, (1 - f) * out.value(v) + f * lesion);
          if (covered >= 32) {
            truth.set_value(v, 1);
            ++voxels;
          }
        }
    rep["sphere"] = {{"centre_index", {c[0], c[1], c[2]}}, {"radius_mm", a.radius_mm}, {"value", a.hu},
                     {"noise_sd", a.sphere_noise}, {"truth_voxels", voxels}};
  }
  if (a.noise > 0)
    for (int64_t i = 0; i < n; ++i) out.set_value(i, out.value(i) + a.noise * gauss(rng));
  rep["noise_sd"] = a.noise;
  // Back to the scan's own type when it is an integer one (rounded, clamped), so tools see the same kind of data.
  const ve::Volume written = ve::is_float(ct.type()) ? out : out.converted(ct.type());
  ve::write_volume(written, a.output);
  if (!a.truth.empty()) ve::write_volume(truth, a.truth);
  finish(a.report, rep, clock);
}

// --- sweep: iso-surface measures of a field, for the artificial-field chart -------------------------------------

struct SweepArgs {
  std::string field, centre, output;
  bool world = false;
  double from = 0, to = 0, max_radius_mm = 20;
  int steps = 21, directions = 2000;
};

void run_sweep(const SweepArgs& a) {
  check_outputs({a.output}, {a.field});
  if (a.steps < 1 || a.steps > 10000) throw ve::UsageError("--steps must be 1..10000");
  if (a.directions < 10 || a.directions > 1000000) throw ve::UsageError("--directions must be 10..1000000");
  const ve::Volume f = ve::read_volume(a.field);
  const auto p = parse_triple(a.centre, "--centre");
  // Index coordinates are those of the field's own grid unless --world.
  const ve::Vec3 c = a.world ? ve::Vec3{p[0], p[1], p[2]} : f.grid().index_to_world({p[0], p[1], p[2]});
  std::vector<double> t;
  for (int s = 0; s < a.steps; ++s) t.push_back(a.steps == 1 ? a.from : a.from + (a.to - a.from) * s / (a.steps - 1));
  const auto m = ve::measure_iso_surfaces(f, c, a.max_radius_mm, t, a.directions);
  std::ostringstream out;
  out << "# threshold\tvolume_ml\tmean_radius_mm\tnormal_dev_mean_deg\tnormal_dev_p95_deg\tescaped_rays\n";
  for (const auto& r : m)
    out << r.threshold << "\t" << r.volume_ml << "\t" << r.mean_radius_mm << "\t" << r.normal_deviation_mean_deg
        << "\t" << r.normal_deviation_p95_deg << "\t" << r.escaped << "\n";
  if (a.output.empty() || a.output == "-")
    std::cout << out.str();
  else
    ve::write_file_atomically(a.output, out.str());
}

// --- dice -------------------------------------------------------------------------------------------------------

void run_dice(const std::string& a_arg, const std::string& b_arg, bool best) {
  const ve::MergeSource a = ve::parse_merge_source(a_arg), b = ve::parse_merge_source(b_arg);
  const ve::Volume va = ve::read_volume(a.path), vb = ve::read_volume(b.path);
  if (!va.grid().same_geometry(vb.grid()))
    throw ve::InputError(b.path, "lies on another grid (" + vb.grid().describe() + ") than " + a.path);
  const int64_t n = va.grid().voxel_count();
  if (best) {
    // The single label of A that best matches B: e.g. whether any watershed basin is the aorta.
    if (a.label != 0) throw ve::UsageError("--best takes A without a label");
    std::vector<int64_t> size, overlap;
    int64_t nb = 0;
    for (int64_t i = 0; i < n; ++i) {
      const auto x = static_cast<int64_t>(va.value(i)), y = static_cast<int64_t>(vb.value(i));
      if (x < 0) continue;
      if (static_cast<std::size_t>(x) >= size.size()) {
        size.resize(static_cast<std::size_t>(x) + 1, 0);
        overlap.resize(size.size(), 0);
      }
      const bool in_b = b.label ? y == b.label : y != 0;
      ++size[static_cast<std::size_t>(x)];
      overlap[static_cast<std::size_t>(x)] += in_b;
      nb += in_b;
    }
    double d = 0;
    std::size_t which = 0;
    for (std::size_t l = 1; l < size.size(); ++l)
      if (size[l] > 0 && 2.0 * overlap[l] / static_cast<double>(size[l] + nb) > d) {
        d = 2.0 * overlap[l] / static_cast<double>(size[l] + nb);
        which = l;
      }
    std::cout << json{{"dice", d}, {"best_label", which}, {"labels", size.empty() ? 0 : size.size() - 1}}.dump()
              << "\n";
    return;
  }
  int64_t na = 0, nb = 0, both = 0;
  for (int64_t i = 0; i < n; ++i) {
    const auto x = static_cast<int64_t>(va.value(i)), y = static_cast<int64_t>(vb.value(i));
    const bool in_a = a.label ? x == a.label : x != 0, in_b = b.label ? y == b.label : y != 0;
    na += in_a;
    nb += in_b;
    both += in_a && in_b;
  }
  const double d = na + nb > 0 ? 2.0 * static_cast<double>(both) / static_cast<double>(na + nb) : 1.0;
  std::cout << json{{"dice", d}, {"a_voxels", na}, {"b_voxels", nb}, {"overlap_voxels", both}}.dump() << "\n";
}

struct DiceArgs {
  std::string a, b;
  bool best = false;
};

}  // namespace

std::function<void()> add_evaluation_commands(CLI::App& app) {
  auto s = std::make_shared<SynthArgs>();
  auto w = std::make_shared<SweepArgs>();
  auto d = std::make_shared<DiceArgs>();
  auto* sy = app.add_subcommand("synth", "Evaluation: a copy of a scan with a synthetic spherical lesion and/or noise");
  sy->add_option("--input", s->input, "CT volume")->required();
  sy->add_option("--sphere", s->sphere, "lesion centre i,j,k (voxel indices; --world for LPS mm)");
  sy->add_flag("--world", s->world, "--sphere is in world LPS mm");
  number(sy, "--radius-mm", s->radius_mm, "lesion radius")->capture_default_str();
  number(sy, "--hu", s->hu, "lesion value")->capture_default_str();
  number(sy, "--sphere-noise-hu", s->sphere_noise, "Gaussian noise SD inside the lesion")->capture_default_str();
  number(sy, "--noise-hu", s->noise, "Gaussian noise SD added everywhere")->capture_default_str();
  sy->add_option("--seed", s->seed, "random seed")->capture_default_str();
  sy->add_option("--output", s->output, "modified scan")->required();
  sy->add_option("--truth", s->truth, "uint8 mask of the lesion (voxels at least half covered)");
  sy->add_option("--report", s->report, "JSON report");

  auto* sw = app.add_subcommand("sweep", "Evaluation: enclosed volume and normal deviation of a field's iso-surfaces "
                                         "seen from a centre, over a range of thresholds (tab-separated table)");
  sw->add_option("--field", w->field, "field volume")->required();
  sw->add_option("--centre", w->centre, "centre i,j,k in the field's own voxel indices (--world: LPS mm)")
      ->required();
  sw->add_flag("--world", w->world, "--centre is in world LPS mm");
  number(sw, "--from", w->from, "first threshold")->required();
  number(sw, "--to", w->to, "last threshold")->required();
  sw->add_option("--steps", w->steps, "number of thresholds")->capture_default_str();
  number(sw, "--max-radius-mm", w->max_radius_mm, "rays stop here")->capture_default_str();
  sw->add_option("--directions", w->directions, "number of rays")->capture_default_str();
  sw->add_option("--output", w->output, "table file (default: stdout)");

  auto* dc = app.add_subcommand("dice", "Evaluation: Dice overlap of two labels, printed as JSON");
  dc->add_option("a", d->a, "labels.nrrd:k (or labels.nrrd: every non-zero voxel)")->required();
  dc->add_option("b", d->b, "reference.nii.gz:k")->required();
  dc->add_flag("--best", d->best, "the best-matching single label of A (A given without :k)");

  return [=] {
    if (sy->parsed()) run_synth(*s);
    if (sw->parsed()) run_sweep(*w);
    if (dc->parsed()) run_dice(d->a, d->b, d->best);
  };
}

}  // namespace vesegment
