// vephantom: seeded synthetic CT phantoms with known truth (lib/core/chest_phantom.h): a chest with its airway
// tree, arteries, aorta, bone and a nodule, or an abdomen, a pelvis or a head that hold gas but no airway.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/chest_phantom.h"
#include "core/interrupt.h"
#include "io/atomic_file.h"
#include "io/segmentation_io.h"
#include "io/volume_io.h"
#include "segment/label_merge.h"
// tool_main.h catches CLI::Success before its subclass CallForHelp; harmless (both exit 0) but g++ 12 warns.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wexceptions"
#include "tool_main.h"
#pragma GCC diagnostic pop

namespace {

using nlohmann::json;

constexpr const char* kDescription = R"(Writes a seeded synthetic CT phantom with known truth, on a grid centred on 0 in
world LPS mm. chest: DIR/ct.nrrd (the scan), DIR/airway-lumen.nrrd (1 inside the true airway lumen),
DIR/objects.seg.nrrd (3D Slicer's segmentation: lung vessels, nodule, aorta, bone) and DIR/truth.json (the
airway's branches, the arteries, the aorta, the nodule and the carina). abdomen, pelvis, head: DIR/ct.nrrd, a scan
with gas but no airway. The same seed gives the same bytes. Exit codes: 0 done, 1 an output could not be written,
2 wrong command line, 130 interrupted (finished files are complete, none is half-written).)";

struct Args {
  std::string output, size, storage = "hounsfield";
  ve::ChestPhantomOptions o;
  bool no_nodule = false;
};

void add_common(CLI::App* sub, Args& a) {
  sub->add_option("--output", a.output, "output folder (made if missing)")->required();
  sub->add_option("--seed", a.o.seed, "seed of every random choice")->capture_default_str();
  sub->add_option("--spacing", a.o.spacing_mm, "isotropic voxel size in mm")
      ->check(ve::finite_number())
      ->check(CLI::Range(0.1, 10.0))
      ->capture_default_str();
  sub->add_option("--size", a.size, "field of view X,Y,Z in mm (default 220,180,240)");
  sub->add_option("--noise", a.o.noise_hu, "Gaussian noise sigma in HU")
      ->check(ve::finite_number())
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  sub->add_flag("--contrast", a.o.contrast, "contrast-enhanced blood (aorta ~350 HU, arteries ~300 HU)");
  sub->add_option("--storage", a.storage,
                  "hounsfield (int16 HU), stored (uint16 HU+1024, no rescale) or windowed (uint8 display window)")
      ->check(CLI::IsMember({"hounsfield", "stored", "windowed"}))
      ->capture_default_str();
  sub->add_option("--threads", a.o.threads, "threads (0: all cores); the result does not depend on it")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
}

void finish_options(Args& a) {
  using Storage = ve::ChestPhantomOptions::Storage;
  if (!a.size.empty()) a.o.size_mm = ve::parse_triple("--size", a.size);
  a.o.storage = a.storage == "stored"     ? Storage::StoredWithoutRescale
                : a.storage == "windowed" ? Storage::DisplayWindowed
                                          : Storage::Hounsfield;
  a.o.nodule = !a.no_nodule;
  ve::phantom_grid(a.o);  // refuses impossible sizes before any work
  std::error_code error;
  std::filesystem::create_directories(a.output, error);
  if (!std::filesystem::is_directory(a.output)) throw ve::InputError(a.output, "cannot make the output folder");
}

json vec(const ve::Vec3& v) { return json::array({v[0], v[1], v[2]}); }

json truth_json(const ve::ChestPhantom& p, const Args& a) {
  const ve::Grid& g = p.ct.grid();
  json branches = json::array();
  for (const auto& b : p.branches)
    branches.push_back({{"id", b.id},
                        {"parent", b.parent},
                        {"generation", b.generation},
                        {"from", vec(b.from)},
                        {"to", vec(b.to)},
                        {"lumen_radius_mm", b.lumen_radius_mm},
                        {"wall_mm", b.wall_mm},
                        {"lung", b.lung == 1   ? "right"
                                 : b.lung == 2 ? "left"
                                               : "none"}});
  json vessels = json::array();
  for (const auto& v : p.vessels) {
    json points = json::array();
    for (const auto& q : v.points) points.push_back(vec(q));
    vessels.push_back({{"branch", v.branch}, {"radius_mm", v.radius_mm}, {"points", points}});
  }
  json aorta = json::array();
  for (const auto& q : p.aorta_centre_line) aorta.push_back(vec(q));
  json nodule = nullptr;
  if (p.nodule_radius_mm > 0)
    nodule = {{"centre", vec(p.nodule_centre)},
              {"radius_mm", p.nodule_radius_mm},
              {"branch", p.nodule_branch},
              {"wall_gap_mm", p.nodule_wall_gap_mm}};
  json labels = json::array();
  for (int l = ve::kChestLungVessels; l <= ve::kChestBone; ++l)
    labels.push_back({{"label", l}, {"name", ve::chest_label_name(l)}});
  return {{"generator", "vephantom chest"},
          {"version", VE_VERSION},
          {"coordinates", "world LPS mm"},
          {"seed", a.o.seed},
          {"contrast", a.o.contrast},
          {"storage", a.storage},
          {"noise_hu", a.o.noise_hu},
          {"grid", {{"size", g.size}, {"spacing_mm", g.spacing}, {"origin_mm", g.origin}}},
          {"carina", vec(p.carina)},
          {"branches", branches},
          {"vessels", vessels},
          {"aorta", {{"radius_mm", p.aorta_radius_mm}, {"centre_line", aorta}}},
          {"nodule", nodule},
          {"labels", labels}};
}

// The labels as Slicer's segmentation, with names and colours as `vesegment merge` gives them.
ve::Segmentation objects(const ve::ChestPhantom& p) {
  ve::MergeResult r;
  r.labels = p.labels;
  for (uint32_t l = ve::kChestLungVessels; l <= ve::kChestBone; ++l) {
    if (l == ve::kChestNodule && p.nodule_radius_mm <= 0) continue;
    ve::MergedLabel e;
    e.label = l;
    e.name = ve::chest_label_name(static_cast<int>(l));
    r.entries.push_back(e);
  }
  return ve::merged_segmentation(r, true);
}

void run_chest(Args& a) {
  finish_options(a);
  const ve::ChestPhantom p = ve::make_chest_phantom(a.o);
  ve::check_interrupted();
  const std::filesystem::path dir(a.output);
  ve::write_volume(p.ct, (dir / "ct.nrrd").string());
  ve::check_interrupted();
  ve::write_volume(p.airway_lumen, (dir / "airway-lumen.nrrd").string());
  ve::check_interrupted();
  ve::write_slicer_segmentation(objects(p), (dir / "objects.seg.nrrd").string());
  ve::write_file_atomically((dir / "truth.json").string(), truth_json(p, a).dump(1) + "\n");
  int deepest = 0;
  for (const auto& b : p.branches) deepest = std::max(deepest, b.generation);
  std::fprintf(stderr, "vephantom: %s: %s, %zu airway branches to generation %d%s\n", a.output.c_str(),
               p.ct.grid().describe().c_str(), p.branches.size(), deepest, p.nodule_radius_mm > 0 ? ", a nodule" : "");
}

void run_gas(ve::BodyPart part, Args& a) {
  finish_options(a);
  const ve::Volume ct = ve::make_gas_phantom(part, a.o);
  ve::check_interrupted();
  ve::write_volume(ct, (std::filesystem::path(a.output) / "ct.nrrd").string());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{kDescription, "vephantom"};
  ve::add_version(app);
  app.require_subcommand(1);
  Args chest_args;
  auto* chest = app.add_subcommand("chest", "A chest CT with its airway tree, arteries, aorta, bone and a nodule");
  add_common(chest, chest_args);
  chest->add_option("--generations", chest_args.o.generations, "deepest airway generation (trachea 0)")
      ->check(CLI::Range(0, 20))
      ->capture_default_str();
  chest->add_flag("--no-nodule", chest_args.no_nodule, "no nodule");
  chest->add_option("--nodule-diameter", chest_args.o.nodule_diameter_mm, "nodule diameter in mm")
      ->check(ve::finite_number())
      ->check(CLI::Range(1.0, 40.0))
      ->capture_default_str();
  struct Gas {
    const char* name;
    const char* help;
    ve::BodyPart part;
    Args args;
    CLI::App* sub = nullptr;
  };
  std::vector<Gas> gas{
      {"abdomen", "An abdomen with colon, stomach and bowel gas, no airway", ve::BodyPart::Abdomen, {}},
      {"pelvis", "A pelvis with rectal and sigmoid gas and a bone ring, no airway", ve::BodyPart::Pelvis, {}},
      {"head", "A head with air sinuses and a skull, no airway", ve::BodyPart::Head, {}}};
  for (auto& g : gas) {
    g.sub = app.add_subcommand(g.name, g.help);
    add_common(g.sub, g.args);
  }
  return ve::run_tool(app, argc, argv, [&] {
    if (chest->parsed()) run_chest(chest_args);
    for (auto& g : gas)
      if (g.sub->parsed()) run_gas(g.part, g.args);
  });
}
