// JsonWriter: the one small JSON writer of felt's exporters (after gltfpack's json.cpp): compact,
// keys in the order written, numbers that round-trip exactly. Each call puts the separator its value
// needs, so no caller writes a comma. Used by gltf.cpp, shells.cpp and report.cpp; the report, which
// people read, is Spaced (", " and ": ") and breaks lines where it asks (line()), so its layout is the
// caller's one choice and its punctuation still the writer's.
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
    enum Layout { Compact, Spaced };
    explicit JsonWriter(Layout layout = Compact) : spaced_(layout == Spaced) {}
    JsonWriter& beginObject() { separate(); s_ += '{'; return *this; }
    JsonWriter& endObject() { breakLine(); s_ += '}'; return *this; }
    JsonWriter& beginArray() { separate(); s_ += '['; return *this; }
    JsonWriter& endArray() { breakLine(); s_ += ']'; return *this; }
    JsonWriter& key(const char* k) { separate(); s_ += '"'; s_ += k; s_ += "\":"; afterKey_ = spaced_; return *this; }
    // The next value, key or closing bracket starts a new line indented by indent spaces.
    JsonWriter& line(int indent) { line_ = indent; return *this; }
    // A number as printf's fmt writes it (the report's fixed precisions), or a literal already JSON.
    JsonWriter& format(const char* fmt, double v) {
        separate();
        char b[400];  // %.0f of the largest double: 309 digits
        std::snprintf(b, sizeof b, fmt, v);
        s_ += b;
        return *this;
    }
    JsonWriter& raw(const std::string& json) { separate(); s_ += json; return *this; }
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
    // Spaced: a space after a key's colon and after a comma that does not end a line.
    void separate() {
        if (afterKey_) {
            s_ += ' ';
            afterKey_ = false;
            return;
        }
        const char c = s_.empty() ? 0 : s_.back();
        const bool comma = c && c != '[' && c != '{' && c != ':';
        if (comma) s_ += ',';
        if (!breakLine() && comma && spaced_) s_ += ' ';
    }
    bool breakLine() {
        if (line_ < 0) return false;
        s_ += '\n';
        s_.append(size_t(line_), ' ');
        line_ = -1;
        return true;
    }
    std::string s_;
    bool spaced_ = false, afterKey_ = false;
    int line_ = -1;  // a line break asked for, and its indent
};

}  // namespace felt
