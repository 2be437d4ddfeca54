// Reading JSON inputs with bounded size and nesting, and typed field access whose errors name the file.
#pragma once
#include <nlohmann/json.hpp>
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
// An array of exactly 3 finite numbers.
std::array<double, 3> json_vec3(const nlohmann::json& obj, const char* key, const std::string& path,
                                const std::string& where);

}  // namespace ve
