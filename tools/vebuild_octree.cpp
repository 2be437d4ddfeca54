// vebuild-octree: the min-max octree of macro-cells that verender traverses (paper section 5).
#include <sys/resource.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/parallel.h"
#include "io/atomic_file.h"
#include "octree/object_field.h"
#include "octree/octree.h"
#include "io/scene_data.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{"Builds the min-max octree of macro-cells for cell-based first-hit ray casting (paper section 5).\n"
               "The octree is threshold-independent: rebuild only when the scan, the labels or a field changes.",
               "vebuild-octree"};
  ve::add_version(app);
  std::string volume_path, labels_path, fields_path, output_path, report_path;
  int macro_cell = 4, threads = 0;
  app.add_option("--volume", volume_path, "The scan (NIfTI, NRRD, MetaImage or a DICOM folder)")->required();
  app.add_option("--labels", labels_path, "Label volume on the scan's grid; every label becomes an object");
  app.add_option("--fields", fields_path, "Object fields JSON (masked, lifted or volume field per label)");
  app.add_option("--macro-cell", macro_cell, "Macro-cell size N in data cells per axis (2..16)")
      ->check(CLI::Range(ve::Octree::kMinMacroCell, ve::Octree::kMaxMacroCell));
  app.add_option("--output", output_path, "Output octree file (.veoct)")->required();
  app.add_option("--report", report_path, "Write a JSON report: build time, node counts, sizes");
  app.add_option("--threads", threads, "Threads (0: all cores); the octree does not depend on it")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  return ve::run_tool(app, argc, argv, [&] {
    ve::refuse_overwriting_inputs(output_path, {volume_path, labels_path, fields_path});
    if (!report_path.empty()) ve::refuse_overwriting_inputs(report_path, {volume_path, labels_path, fields_path, output_path});
    const ve::Volume scan = ve::load_scan(volume_path);
    ve::Volume labels;
    if (!labels_path.empty()) labels = ve::load_labels(labels_path, scan.grid());
    std::vector<ve::ObjectField> fields;
    if (!fields_path.empty()) fields = ve::read_object_fields(fields_path, scan.grid());
    for (const auto& f : fields)
      if (f.kind != ve::FieldKind::Volume && labels_path.empty())
        throw ve::UsageError(fields_path + ": object " + std::to_string(f.label) + " needs --labels");
    ve::OctreeBuildStats stats;
    const ve::Octree octree =
        ve::Octree::build(scan, labels_path.empty() ? nullptr : &labels, std::move(fields), macro_cell, &stats,
                          ve::resolve_threads(threads));
    const std::string bytes = octree.serialize();
    ve::write_file_atomically(output_path, bytes);
    if (!report_path.empty()) {
      nlohmann::json r;
      r["volume"] = volume_path;
      r["grid"] = scan.grid().describe();
      r["macro_cell"] = macro_cell;
      r["build_seconds"] = stats.seconds;
      r["organ_nodes"] = stats.organ_nodes;
      r["object_nodes"] = stats.object_nodes;
      r["levels"] = octree.levels().size();
      r["bytes_on_disk"] = bytes.size();
      r["bytes_in_memory"] = stats.bytes_in_memory;
      r["volume_bytes"] = scan.byte_size();
      r["overhead_percent_in_memory"] = 100.0 * static_cast<double>(stats.bytes_in_memory) / static_cast<double>(scan.byte_size());
      r["overhead_percent_on_disk"] = 100.0 * static_cast<double>(bytes.size()) / static_cast<double>(scan.byte_size());
      auto& objs = r["objects"] = nlohmann::json::array();
      for (const auto& o : octree.objects())
        objs.push_back({{"label", o.field.label}, {"name", o.field.name}, {"field", ve::field_kind_name(o.field.kind)},
                        {"floor", o.field.floor}, {"nodes", o.nodes.size()}});
      struct rusage ru {};
      getrusage(RUSAGE_SELF, &ru);
      r["peak_memory_mib"] = static_cast<double>(ru.ru_maxrss) / 1024.0;
      ve::write_file_atomically(report_path, r.dump(2) + "\n");
    }
    std::fprintf(stderr, "vebuild-octree: %s: %lld nodes + %lld object nodes, %.1f KiB (%.2f%% of the volume), %.3f s\n",
                 output_path.c_str(), static_cast<long long>(stats.organ_nodes), static_cast<long long>(stats.object_nodes),
                 static_cast<double>(bytes.size()) / 1024.0,
                 100.0 * static_cast<double>(bytes.size()) / static_cast<double>(scan.byte_size()), stats.seconds);
  });
}
