// Reading JSON inputs with bounded size and nesting, and typed field access whose errors name the file.
#pragma once
#include <nlohmann/json.hpp>
#include <initializer_list>
#include <string>

namespace ve {

constexpr std::size_t kMaxJsonBytes = 64u << 20;
constexpr int kMaxJsonDepth = 64;

// Parses a file; throws InputError(path, ...) when missing, too large, too deeply nested or malformed.
nlohmann::json read_json_file(const std::string& path);
nlohmann::json parse_json_text(const std::string& text, const std::string& path);

const nlohmann::json& json_require(const nlohmann::json& obj, const char* key, const std::string& path,
                                   const std::string& where = "");
// A finite number (NaN and infinities are refused).
double json_number(const nlohmann::json& obj, const char* key, const std::string& path, const std::string& where);
std::string json_string(const nlohmann::json& obj, const char* key, const std::string& path, const std::string& where);
// Refuses a key of object `obj` outside `known`: a misspelt "colour" or "radius" would otherwise be ignored and its
// default used without a word. "description" is always allowed, for a file's own notes.
void json_reject_unknown_keys(const nlohmann::json& obj, std::initializer_list<const char*> known,
                              const std::string& path, const std::string& where);
// An array of exactly 3 finite numbers.
std::array<double, 3> json_vec3(const nlohmann::json& obj, const char* key, const std::string& path,
                                const std::string& where);

}  // namespace ve
