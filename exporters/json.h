// JsonWriter: the one small JSON writer of felt's glTF exporters (after gltfpack's json.cpp): compact,
// keys in the order written, numbers that round-trip exactly. Each call puts the separator its value
// needs, so no caller writes a comma. Used by gltf.cpp and shells.cpp.
#pragma once

#include "util.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <type_traits>

namespace felt {

class JsonWriter {
public:
    JsonWriter& beginObject() { separate(); s_ += '{'; return *this; }
    JsonWriter& endObject() { s_ += '}'; return *this; }
    JsonWriter& beginArray() { separate(); s_ += '['; return *this; }
    JsonWriter& endArray() { s_ += ']'; return *this; }
    JsonWriter& key(const char* k) { separate(); s_ += '"'; s_ += k; s_ += "\":"; return *this; }
    JsonWriter& string(const std::string& v) { separate(); s_ += jsonQuote(v); return *this; }
    JsonWriter& boolean(bool v) { separate(); s_ += v ? "true" : "false"; return *this; }
    JsonWriter& number(size_t v) { separate(); s_ += std::to_string(v); return *this; }
    JsonWriter& number(int v) { separate(); s_ += std::to_string(v); return *this; }
    JsonWriter& number(double v) {
        separate();
        char b[32];
        if (v == std::floor(v) && std::fabs(v) < 1e15) std::snprintf(b, sizeof b, "%.0f", v);
        else std::snprintf(b, sizeof b, "%.17g", v);
        s_ += b;
        return *this;
    }
    // A float in the fewest digits that read back as the same float (0.1f as 0.1, not 0.100000001).
    JsonWriter& shortest(float v) {
        separate();
        char b[32];
        for (int digits = 6; digits <= 9; ++digits) {
            std::snprintf(b, sizeof b, "%.*g", digits, double(v));
            if (std::strtof(b, nullptr) == v) break;
        }
        s_ += b;
        return *this;
    }
    JsonWriter& vec3(const double* v) { beginArray(); for (int k = 0; k < 3; ++k) number(v[k]); return endArray(); }
    // key: value in one call, for the common case.
    template <class T> JsonWriter& field(const char* k, const T& v) {
        key(k);
        if constexpr (std::is_same_v<T, bool>) return boolean(v);
        else if constexpr (std::is_convertible_v<T, std::string>) return string(v);
        else return number(v);
    }
    const std::string& str() const { return s_; }

private:
    // A value or key after another one needs a comma; after an opening bracket or a key it does not.
    void separate() {
        const char c = s_.empty() ? 0 : s_.back();
        if (c && c != '[' && c != '{' && c != ':') s_ += ',';
    }
    std::string s_;
};

}  // namespace felt
