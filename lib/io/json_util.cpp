#include "io/json_util.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace ve {

nlohmann::json parse_json_text(const std::string& text, const std::string& path) {
  if (text.size() > kMaxJsonBytes) throw InputError(path, "JSON file larger than 64 MiB");
  int depth = 0;
  bool too_deep = false;
  auto limit = [&](int d, nlohmann::json::parse_event_t event, nlohmann::json&) {
    depth = d;
    if ((event == nlohmann::json::parse_event_t::object_start || event == nlohmann::json::parse_event_t::array_start) &&
        d >= kMaxJsonDepth)
      too_deep = true;
    return !too_deep;
  };
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text, limit);
  } catch (const nlohmann::json::exception& e) {
    if (too_deep) throw InputError(path, "JSON nested deeper than 64 levels");
    std::string msg = e.what();
    for (auto& c : msg)
      if (c == '\n') c = ' ';
    throw InputError(path, "malformed JSON: " + msg);
  }
  (void)depth;
  if (too_deep || doc.is_discarded()) throw InputError(path, "JSON nested deeper than 64 levels");
  return doc;
}

nlohmann::json read_json_file(const std::string& path) {
  // Checked before opening: opening a FIFO blocks until a writer comes, and a folder opens but has no size.
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw InputError(path, "not a regular file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, "cannot open");
  f.seekg(0, std::ios::end);
  const auto size = f.tellg();
  if (size < 0) throw InputError(path, "cannot read");
  if (static_cast<std::size_t>(size) > kMaxJsonBytes) throw InputError(path, "JSON file larger than 64 MiB");
  f.seekg(0);
  std::string text(static_cast<std::size_t>(size), '\0');
  f.read(text.data(), size);
  if (!f) throw InputError(path, "cannot read");
  return parse_json_text(text, path);
}

static std::string at(const std::string& where, const char* key) {
  return where.empty() ? std::string(key) : where + "." + key;
}

const nlohmann::json& json_require(const nlohmann::json& obj, const char* key, const std::string& path,
                                   const std::string& where) {
  if (!obj.is_object() || !obj.contains(key)) throw InputError(path, "missing \"" + at(where, key) + "\"");
  return obj.at(key);
}

double json_number(const nlohmann::json& obj, const char* key, const std::string& path, const std::string& where) {
  const auto& v = json_require(obj, key, path, where);
  if (!v.is_number()) throw InputError(path, at(where, key) + " must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw InputError(path, at(where, key) + " must be finite");
  return d;
}

void json_reject_unknown_keys(const nlohmann::json& obj, std::initializer_list<const char*> known,
                              const std::string& path, const std::string& where) {
  if (!obj.is_object()) return;
  for (const auto& item : obj.items()) {
    const std::string& key = item.key();
    bool ok = key == "description";
    for (const char* k : known) ok = ok || key == k;
    if (ok) continue;
    std::string list;
    for (const char* k : known) list += (list.empty() ? "" : ", ") + std::string(k);
    // The key is the file's text: keep the message one short line whatever it holds.
    std::string shown = key.substr(0, 40);
    for (char& c : shown)
      if (static_cast<unsigned char>(c) < 0x20) c = '?';
    throw InputError(path, (where.empty() ? std::string("top level") : where) + ": unknown key \"" + shown +
                               (key.size() > 40 ? "...\"" : "\"") + " (known: " + list + ", description)");
  }
}

std::string json_string(const nlohmann::json& obj, const char* key, const std::string& path, const std::string& where) {
  const auto& v = json_require(obj, key, path, where);
  if (!v.is_string()) throw InputError(path, at(where, key) + " must be a string");
  return v.get<std::string>();
}

std::array<double, 3> json_vec3(const nlohmann::json& obj, const char* key, const std::string& path,
                                const std::string& where) {
  const auto& v = json_require(obj, key, path, where);
  if (!v.is_array() || v.size() != 3) throw InputError(path, at(where, key) + " must be an array of 3 numbers");
  std::array<double, 3> out{};
  for (std::size_t i = 0; i < 3; ++i) {
    if (!v[i].is_number()) throw InputError(path, at(where, key) + " must be an array of 3 numbers");
    out[i] = v[i].get<double>();
    if (!std::isfinite(out[i])) throw InputError(path, at(where, key) + " must be finite");
  }
  return out;
}

}  // namespace ve
